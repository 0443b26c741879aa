from pathlib import Path

import numpy as np
import pytest

from tvgd.datasets import write_synthetic_cornell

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
