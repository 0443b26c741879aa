"""``--help`` of every entry point and experiment: every listed setting is described, every listed
setting is read by the code behind it, and the settings of other pipelines are not listed.

"Read" is checked on the source, nothing runs: a listed key's last part must be read by the
pipeline's glue code (the entry point, the ``tvgd.pipelines`` modules it reaches: an attribute,
a ``get``/``setting``/``flag`` name or a dotted string), or be an argument of the object its node
makes (``_target_``, the network of ``model.net.name``, the settings classes a node is unpacked
into), or be taken up by an interpolation elsewhere in the config.
"""

from __future__ import annotations

import ast
import functools
import importlib
import inspect
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from tvgd.pipelines import help as cli_help
from tvgd.pipelines.registry import PIPELINES

REPO = Path(__file__).resolve().parents[1]
CONF = REPO / "conf"
PIPELINES_DIR = REPO / "tvgd" / "pipelines"


def entries() -> list[tuple[str, list[str]]]:
    """Every entry point's config, train.py / evaluate.py once per experiment, and each of those
    once more per other option of a config group it takes (``data=tactile_table``)."""
    found = [(p.stem, []) for p in sorted(CONF.glob("*.yaml"))]
    for path in sorted((CONF / "experiment").glob("*.yaml")):
        pipeline = re.search(r"^pipeline:\s*(\S+)", path.read_text(), re.M)
        found.append((cli_help.ENTRY_POINT[pipeline.group(1) if pipeline else "grasp_training"],
                      [f"+experiment={path.stem}"]))
    with_options = []
    for config_name, overrides in found:
        composed = cli_help.compose_config(config_name, overrides)
        fixed = cli_help.fixed_groups(composed)
        for group, options in cli_help.READS[cli_help.pipeline_of(composed)].groups.items():
            with_options += [(config_name, [*overrides, f"{group}={o}"]) for o in options
                             if o != composed.choices.get(group) and group not in fixed]
    return found + with_options


@functools.cache
def _compose(config_name: str, overrides: tuple, conf: Path):
    return cli_help.compose_config(config_name, list(overrides), conf)


def compose(config_name: str, overrides: list[str], conf: Path = CONF):
    """Composing takes Hydra a fifth of a second: each entry once for all the tests here."""
    return _compose(config_name, tuple(overrides), conf)


ENTRIES = entries()
IDS = [" ".join([name, *ov]) for name, ov in ENTRIES]


def problems(config_name: str, overrides: list[str], conf: Path = CONF) -> list[str]:
    """What is wrong with one entry's help: a listed key without a description."""
    composed = compose(config_name, overrides, conf)
    described = cli_help.describe(composed, conf)
    return [f"{key}: no description (a YAML comment where it is set)"
            for key in cli_help.listed_settings(composed) if not described.get(key)]


@pytest.mark.parametrize("entry", ENTRIES, ids=IDS)
def test_every_listed_setting_is_described(entry):
    assert problems(*entry) == []


def test_an_undescribed_setting_fails_the_check(tmp_path):
    conf = tmp_path / "conf"
    shutil.copytree(CONF, conf)
    path = conf / "experiment" / "stability_ensemble.yaml"
    path.write_text(path.read_text().replace("study:\n", "study:\n  new_knob: 3\n"))
    assert problems("train", ["+experiment=stability_ensemble"], conf) == [
        "study.new_knob: no description (a YAML comment where it is set)"]


# ---------------------------------------------------------------------------- read by the code

def _tvgd_module_file(module: str) -> Path | None:
    path = REPO / Path(*module.split("."))
    return next((p for p in (path.with_suffix(".py"), path / "__init__.py") if p.is_file()), None)


def _glue_files(start: list[Path]) -> list[Path]:
    """The files given and the ``tvgd.pipelines`` modules they import, transitively."""
    seen, todo = [], list(start)
    while todo:
        path = todo.pop()
        if path in seen:
            continue
        seen.append(path)
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                if node.level and path.parent == PIPELINES_DIR:
                    module = "tvgd.pipelines" + (f".{node.module}" if node.module else "")
                elif node.module:
                    module = node.module
                else:
                    continue
                if module.startswith("tvgd.pipelines"):
                    names = [module] + [f"{module}.{a.name}" for a in node.names]
                    todo += [f for f in map(_tvgd_module_file, names)
                             if f and f.parent == PIPELINES_DIR and f.name != "help.py"]   # help names them all
    return seen


def _names(paths: list[Path], extra_sources: list[str] = ()) -> set[str]:
    """Attribute names, keyword names and the parts of string constants in the sources."""
    names: set[str] = set()
    for source in [p.read_text() for p in paths] + list(extra_sources):
        for node in ast.walk(ast.parse(source)):
            if isinstance(node, ast.Attribute):
                names.add(node.attr)
            elif isinstance(node, ast.keyword) and node.arg:
                names.add(node.arg)
            elif isinstance(node, ast.Constant) and isinstance(node.value, str):
                names.update(node.value.split("."))
    return names


def _parameters(target) -> set[str]:
    obj = target
    if isinstance(target, str):
        module, _, name = target.rpartition(".")
        obj = getattr(importlib.import_module(module), name)
    if inspect.isclass(obj) and hasattr(obj, "__dataclass_fields__"):
        return set(obj.__dataclass_fields__)
    return set(inspect.signature(obj).parameters)


def _unpacked_into(pipeline: str, composed) -> dict[str, set[str]]:
    """Nodes that the code hands whole to an object: the names that object takes."""
    from tvgd.models import NETWORKS
    from tvgd.sim.appearance import AppearanceRandomisation
    from tvgd.sim.depth_noise import DepthNoise
    from tvgd.sim.stereo import StereoDepth
    from tvgd.tactile import ContactArea, FSRModel
    found = {"data.contact_area": _parameters(ContactArea), "contact_area": _parameters(ContactArea),
             "depth_noise": _parameters(DepthNoise), "fsr": _parameters(FSRModel),
             "appearance": _parameters(AppearanceRandomisation), "stereo": _parameters(StereoDepth)}
    net = composed.cfg.get("model", {}) or {}
    if net.get("net", {}).get("name") in NETWORKS:
        found["model.net"] = _parameters(NETWORKS[net["net"]["name"]]) | {"name"}
    return found


def _targets(cfg) -> dict[str, str]:
    """Dotted node -> its ``_target_``."""
    from omegaconf import OmegaConf
    found = {}

    def walk(node, prefix):
        if isinstance(node, dict):
            if "_target_" in node:
                found[prefix] = node["_target_"]
            for k, v in node.items():
                walk(v, f"{prefix}.{k}" if prefix else str(k))
    walk(OmegaConf.to_container(cfg, resolve=False), "")
    return found


def unread(config_name: str, overrides: list[str]) -> list[str]:
    composed = compose(config_name, overrides)
    pipeline = cli_help.pipeline_of(composed)
    if pipeline in PIPELINES:
        fn = PIPELINES[pipeline]
        module = sys.modules[fn.__module__]
        start = [Path(module.__file__), PIPELINES_DIR / "cli.py"]
        inner = [m.group(1) for m in re.finditer(r"from \.(\w+) import", inspect.getsource(fn))]
        names = _names(_glue_files(start[1:] + [PIPELINES_DIR / f"{m}.py" for m in inner]), [inspect.getsource(fn)])
    else:
        script = REPO / ("data_tools" if (REPO / "data_tools" / f"{config_name}.py").is_file() else "") \
            / f"{config_name}.py"
        names = _names(_glue_files([script, PIPELINES_DIR / "cli.py"]))
    targets = _targets(composed.cfg)
    unpacked = _unpacked_into(pipeline, composed)
    raw = repr(OmegaConf.to_container(composed.cfg, resolve=False)) + composed.run_dir   # run_dir: ${task_name}
    missing = []
    for key in cli_help.listed_settings(composed):
        parent, _, leaf = key.rpartition(".")
        if parent in targets and leaf in _parameters(targets[parent]):
            continue
        if parent in unpacked and leaf in unpacked[parent]:
            continue
        if parent not in unpacked and leaf in names:
            continue
        if "${" + key + "}" in raw:
            continue
        missing.append(key)
    return missing


@pytest.mark.parametrize("entry", ENTRIES, ids=IDS)
def test_every_listed_setting_is_read_by_its_pipeline(entry):
    assert unread(*entry) == []


def test_the_read_check_catches_a_setting_nothing_reads(tmp_path, monkeypatch):
    reads = cli_help.READS["stability"]
    monkeypatch.setitem(cli_help.READS, "stability", cli_help.Reads(reads.settings + ("init_from",)))
    assert unread("train", ["+experiment=stability_ensemble"]) == ["init_from"]


# ---------------------------------------------------------------------------- nothing unrelated

def test_stability_lists_none_of_the_training_settings():
    listed = cli_help.listed_settings(cli_help.compose_config("train", ["+experiment=stability_ensemble"]))
    assert not {"input_size", "split", "folds", "fold", "ckpt_path", "init_from", "test"} & set(listed)
    assert not any(k.split(".")[0] in ("model", "trainer", "callbacks", "logger") for k in listed)
    assert {"study.folds", "closed_loop.growth", "data.objects", "final_model", "seed"} <= set(listed)


def test_a_data_tool_lists_its_own_settings_only():
    text = cli_help.help_text("build_grasp_dataset", [])
    assert "experiment" not in text and "trainer." not in text and "model." not in text
    assert "  source: cornell   (options: cornell, jacquard)" in text
    text = cli_help.help_text("train", ["+experiment=ggcnn_force"])
    assert "  model: ggcnn   (set by +experiment=ggcnn_force)" in text
    listed = cli_help.listed_settings(cli_help.compose_config("build_height_dataset", []))
    assert "path" not in listed and "out" in listed           # the builder writes out=, data.path is the pipelines'


EXPERIMENTS = [(e, i) for e, i in zip(ENTRIES, IDS) if e[1] and e[1][0].startswith("+experiment=")]


@pytest.mark.parametrize("entry", [e for e, _ in EXPERIMENTS], ids=[i for _, i in EXPERIMENTS])
def test_every_setting_an_experiment_writes_is_listed(entry):
    """A key the experiment's own file sets is the pipeline's: READS must not forget it."""
    config_name, overrides = entry
    composed = compose(config_name, overrides)
    listed = set(cli_help.listed_settings(composed))
    experiment = cli_help.read_yaml_comments(CONF / "experiment" / f"{overrides[0].split('=')[1]}.yaml").data
    own = {k for k, v in cli_help._leaves(experiment).items()
           if k not in cli_help.DERIVED and not (isinstance(v, str) and v.startswith("${"))}
    assert own - listed == set()


def test_help_from_the_command_line():
    r = subprocess.run([sys.executable, "train.py", "+experiment=stability_ensemble", "--help"], cwd=REPO,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "closed_loop.growth = 1.15\n      force limit x this per control cycle" in r.stdout
    assert "input_size" not in r.stdout
    r = subprocess.run([sys.executable, "train.py", "+experiment=no_such", "--help"], cwd=REPO,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and r.stderr.startswith("bad setting:") and "Traceback" not in r.stderr


def test_help_of_a_sweep_describes_its_first_run():
    from tvgd.pipelines.help import first_of_each_sweep
    assert first_of_each_sweep(["+experiment=ggcnn", "seed=3,4", "model.lr=range(1,3)", "split=image"]) == \
        ["+experiment=ggcnn", "seed=3", "model.lr=1", "split=image"]
