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


def test_every_boolean_setting_in_conf_takes_only_true_or_false():
    from omegaconf import OmegaConf
    from tvgd.errors import SettingsError
    from tvgd.pipelines.cli import INT_OR_BOOL, boolean_settings, check_booleans
    found = boolean_settings()
    # the scan puts each group's keys under its package, and finds those a defaults list moves
    assert {"appearance.enabled", "depth_noise.inpaint", "trainer.deterministic", "test.novel_materials",
            "data.persistent_workers", "persistent_workers", "model.net.checkpointing", "progress"} <= found
    assert len(found) >= 20
    for path in sorted(found):
        for good in (True, False):
            cfg = OmegaConf.create({})
            OmegaConf.update(cfg, path, good, force_add=True)
            check_booleans(cfg)
        for bad in ("no", "maybe", 0, "0", 1.0):
            if path in INT_OR_BOOL and isinstance(bad, int):
                continue                                    # fast_dev_run=0: Lightning's own integer
            cfg = OmegaConf.create({})
            OmegaConf.update(cfg, path, bad, force_add=True)
            with pytest.raises(SettingsError, match=f"^{path} must be true or false, got {bad!r}$"):
                check_booleans(cfg)


def test_a_yes_no_override_is_refused_at_the_command_line_before_anything_runs(tmp_path):
    import subprocess
    import sys
    from pathlib import Path
    repo = Path(__file__).resolve().parents[1]
    r = subprocess.run([sys.executable, "data_tools/build_sim_grasp_dataset.py", f"out={tmp_path / 'sim'}",
                        "n_scenes=1", "appearance.enabled=no", f"hydra.run.dir={tmp_path / 'run'}"],
                       cwd=repo, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    assert "appearance.enabled must be true or false, got 'no'" in r.stderr + r.stdout
    assert "Traceback" not in r.stderr and not (tmp_path / "sim").exists()
