"""What rides along with the files: the modes outputs get, the names results are recorded under,
the yes/no settings, and the provenance a checkpoint carries."""

import os
import stat

import pytest


@pytest.mark.parametrize("umask,mode", [(0o022, 0o644), (0o027, 0o640), (0o002, 0o664)])
def test_outputs_get_the_umasks_mode_not_owner_only(tmp_path, umask, mode):
    from tvgd.io.atomic import atomic_path, write_text_atomic
    old = os.umask(umask)
    try:
        write_text_atomic(tmp_path / "metrics.json", "{}")
        with atomic_path(tmp_path / "table.md") as tmp:          # a writer that makes its own file
            tmp.unlink()
            tmp.write_text("| a |\n")
    finally:
        os.umask(old)
    for name in ("metrics.json", "table.md"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == mode
