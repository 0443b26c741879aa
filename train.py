"""Train a grasp (+ force) detection network.

    python train.py +experiment=ugnet_force
    python train.py +experiment=ggcnn data.path=data/cornell300.h5 split=object folds=5 fold=0
    python train.py +experiment=grconvnet_force trainer.accelerator=gpu trainer.devices=4 trainer.strategy=ddp
    python train.py +experiment=stability_ensemble
    python train.py +experiment=contact_learner variant=contact
    python train.py +experiment=height_vae
    python train.py +experiment=height_regressor vae_path=outputs/height_vae/<run>/vae.safetensors
    python train.py --help
"""

import hydra
from omegaconf import DictConfig

from tvgd.pipelines.cli import clear_errors
from tvgd.pipelines.train import train


@hydra.main(version_base="1.3", config_path="conf", config_name="train")
@clear_errors
def main(cfg: DictConfig) -> None:
    if cfg.get("pipeline") == "stability":
        from tvgd.pipelines.stability import run_stability
        result = run_stability(cfg)
        print(f"run directory: {result['output_dir']}\nmodel: {result['model']}")
        for key in ("cv_table", "table1", "table2", "closed_loop"):
            if key in result:
                print(result[key])
        return
    if cfg.get("pipeline") == "contact_learning":
        from tvgd.pipelines.contact_learning import run_contact_learning
        result = run_contact_learning(cfg)
        print(f"run directory: {result['output_dir']}")
        print(result["table"])
        return
    if cfg.get("pipeline") == "height_vae":
        from tvgd.pipelines.height import run_height_vae
        result = run_height_vae(cfg)
        print(f"run directory: {result['output_dir']}\nvae: {result['vae']}")
        print(f"tensorboard: tensorboard --logdir {result['output_dir']}/tensorboard")
        return
    if cfg.get("pipeline") == "height_regressor":
        from tvgd.pipelines.height import run_height_regressor
        result = run_height_regressor(cfg)
        print(f"run directory: {result['output_dir']}\nregressor: {result['model']}")
        for key in ("epsilon", "table", "evaluation"):
            if key in result:
                print(result[key])
        return
    result = train(cfg)
    print(f"run directory: {result['output_dir']}")
    for key in ("best_checkpoint", "last_checkpoint"):
        if result.get(key):
            print(f"{key.replace('_', ' ')}: {result[key]}")
    print(f"tensorboard: tensorboard --logdir {result['output_dir']}/tensorboard")
    if result.get("metrics", {}).get("table"):      # written by the first process
        print(result["metrics"]["table"])


if __name__ == "__main__":
    main()
