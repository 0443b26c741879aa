import os
from pathlib import Path

# Under pytest-xdist every core already runs a test: a test's torch, BLAS and OpenMP threads (and
# those of the programs it starts, which inherit the environment) would only fight over the cores,
# and spin-waiting threads make an oversubscribed step many times slower. One thread each.
if os.environ.get("PYTEST_XDIST_WORKER"):
    for variable in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ[variable] = "1"
# trainer.compile=auto compiles GG-CNN on a CPU: seconds of compiling for each tiny test run, which
# checks nothing about compiling. torch's own switch turns torch.compile into a no-op here and in
# the programs the tests start; the test of compiling turns it back on.
os.environ["TORCHDYNAMO_DISABLE"] = "1"

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from tvgd.datasets import write_synthetic_cornell  # noqa: E402

if os.environ.get("PYTEST_XDIST_WORKER"):
    import torch
    torch.set_num_threads(1)

SHARED_DATA = Path(__file__).resolve().parents[2] / "shared" / "data"


@pytest.fixture
def cornell_root(tmp_path) -> Path:
    """Six synthetic Cornell-format images (3 boxes x 2 views) with force labels."""
    return write_synthetic_cornell(tmp_path / "cornell", n_images=6, seed=1)


@pytest.fixture
def shared_data() -> Path:
    if not SHARED_DATA.is_dir():
        pytest.skip("../shared/data is not present")
    return SHARED_DATA


@pytest.fixture
def rng():
    return np.random.default_rng(0)
