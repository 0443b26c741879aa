# Two entry points: `make demo` and `make test`. Both create .venv when missing.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
# The CPU build on this machine's disk. A GPU user installs their own torch into
# .venv first (or sets TORCH_SPEC); an installed torch is kept.
TORCH_SPEC ?= torch==2.13.0
STAMP  := $(VENV)/.installed

.PHONY: demo test test-slow test-all bench clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -c "import torch" 2>/dev/null || $(BIN)/python -m pip install -q "$(TORCH_SPEC)"
	$(BIN)/python -m pip install -q -e ".[dev]"
	touch $(STAMP)

demo: $(STAMP)
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python -m tvgd.pipelines.demo

# the suite on every core (pytest-xdist), less the slow end-to-end runs (test-slow; CI runs both);
# `.venv/bin/pytest tests/test_x.py` runs one file in-process
test: $(STAMP)
	$(BIN)/python -m pytest -n auto -m "not slow"

test-slow: $(STAMP)
	$(BIN)/python -m pytest -n auto -m slow

test-all: $(STAMP)
	$(BIN)/python -m pytest -n auto

bench: $(STAMP)
	$(BIN)/python benchmarks/grasp_metric.py
	$(BIN)/python benchmarks/datamodule.py
	$(BIN)/python benchmarks/build.py
	$(BIN)/python benchmarks/metadata_checks.py
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python benchmarks/sim.py
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python benchmarks/stability.py

clean:
	rm -rf outputs multirun .pytest_cache
