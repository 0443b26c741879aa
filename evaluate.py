"""Evaluate a checkpoint on its test split, or plan grasps on one image.

    python evaluate.py ckpt_path=outputs/.../checkpoints/last.ckpt
    python evaluate.py ckpt_path=CKPT data_path=data/cornell336.h5 split=object
    python evaluate.py +experiment=plan ckpt_path=CKPT image=RGB.png depth=D.tiff
    python evaluate.py +experiment=force_control ckpt_path=CKPT      (FQ / FRR on the bench)
"""

import json
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from tvgd.pipelines.cli import clear_errors


@hydra.main(version_base="1.3", config_path="conf", config_name="evaluate")
@clear_errors
def main(cfg: DictConfig) -> None:
    out_dir = Path(HydraConfig.get().runtime.output_dir)
    if cfg.mode == "plan":
        from tvgd.pipelines.evaluate import plan_image
        if not cfg.image or not cfg.depth:
            raise SystemExit("error: planning needs image=RGB.png and depth=D.tiff")
        grasps = plan_image(cfg.ckpt_path, cfg.image, cfg.depth, out_dir / "plan.png", cfg.n_grasps, cfg.precision)
        for g in grasps:
            print(json.dumps({"center_px": g.center, "angle_deg": round(float(g.angle) * 57.29578, 2),
                              "opening_px": round(g.opening, 1), "quality": round(g.quality, 3),
                              "force_n": g.force}))
        print(f"drawing: {out_dir / 'plan.png'}")
        return
    if cfg.mode == "force_control":
        from tvgd.pipelines.force_control import run_force_control
        r = run_force_control(cfg, out_dir)
        print(r["table"])
        print(f"metrics: {out_dir / 'metrics.json'}")
        return
    from tvgd.pipelines.evaluate import evaluate_checkpoint
    m = evaluate_checkpoint(cfg.ckpt_path, out_dir, cfg.data_path, cfg.split, cfg.n_figures, cfg.precision,
                            accelerator=cfg.accelerator, devices=cfg.devices, batch_size=cfg.batch_size)
    print(m["table"])
    print(f"metrics: {out_dir / 'metrics.json'}\npredictions: {out_dir / 'predictions.png'}")


if __name__ == "__main__":
    main()
