"""The schemas of the metadata records that ride along with files and are read back: one pydantic
model per record, with types, ranges, finiteness and a size limit on every field. A record is
checked when it is loaded, before anything uses it, and a bad field is one line naming the file,
the field, the value and what was expected (``DataFormatError``).

- ``TrainingRecord``: a grasp checkpoint's ``training_data`` (``tvgd.pipelines.provenance``):
  the dataset, its simulation, the training split's label forces and the ``fixed95`` force.
- ``PatchVAEConfig``: the patch VAE's architecture, in a ``.safetensors`` file's metadata and
  inside a height corrector (``.skops``); the network it describes is also bounded in size.
- ``DataSettingsRecord``: a grasp checkpoint's (or exported config's) ``data_settings``, the
  pre-processing the planner repeats: sizes bounded before any image is resized to them.
- ``DataModuleRecord``: a checkpoint's ``datamodule_hyper_parameters``, which ``evaluate.py``
  rebuilds the test split from: fractions in [0, 1) that leave images to train on, no unknown key.
"""

from __future__ import annotations

import reprlib
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from ..errors import DataFormatError

MAX_TEXT = 4096                   # characters of a path or a name
MAX_FAMILIES = 64

_short = reprlib.Repr()
_short.maxstring, _short.maxother, _short.maxlist, _short.maxdict = 60, 60, 4, 4


def _number(low: float | None = None, high: float | None = None, *, above: float | None = None):
    """A finite number (an integer passes; a boolean, a string or a list does not) in a range."""
    return Annotated[float, Field(strict=True, allow_inf_nan=False, ge=low, le=high, gt=above)]


Force = _number(high=1e4, above=0.0)                     # N
# a material family's or a seed stream's name; which names exist is the bench's (tvgd.sim.families,
# a layer above this one): the force experiment checks them against it (known_names)
Name = Annotated[str, Field(strict=True, pattern=r"^[a-z][a-z0-9_]{0,39}$")]
Family = Name
Text = Annotated[str, Field(strict=True, max_length=MAX_TEXT)]
Count = Annotated[int, Field(strict=True, ge=0, le=10**9)]


class _Record(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


class DepthNoiseRecord(_Record):
    """``tvgd.sim.depth_noise.DepthNoise``'s fields as a simulation records them (a field not
    written keeps DepthNoise's default); its own checks run again when a camera is built from it."""

    sigma: _number(0.0, 1.0) | None = None                    # m
    sigma_quadratic: _number(0.0, 10.0) | None = None         # 1 / m
    baseline: _number(0.0, 10.0) | None = None                # m
    disparity_step: _number(0.0, 100.0) | None = None         # pixels
    edge_dropout: _number(0.0, 1.0) | None = None
    edge_jump: _number(0.0, 10.0) | None = None               # m
    dark_dropout: _number(0.0, 1.0) | None = None
    transparent_dropout: _number(0.0, 1.0) | None = None
    transparent_seen: _number(0.0, 1.0) | None = None
    inpaint: bool | None = None


class SimulationRecord(_Record):
    """The simulated source's settings that matter downstream (``simulation_record``)."""

    stream: Name = "train"
    seed: Count | None = None
    n_scenes: Count | None = None
    families: Annotated[list[Family], Field(max_length=MAX_FAMILIES)]
    exclude_families: Annotated[list[Family], Field(max_length=MAX_FAMILIES)] = []
    safety_factor: _number(1.0, 4.0) | None = None
    appearance_enabled: bool = False
    dataset_version: Count | None = None
    depth_noise: DepthNoiseRecord | None = None


class LabelForceRecord(_Record):
    grasps: Count
    median: Force | None = None
    median_by_family: Annotated[dict[Family, Force], Field(max_length=MAX_FAMILIES)] | None = None
    learnability_r2: _number(-1e9, 1.0) | None = None          # a cross-validated R^2: any negative value


class TrainingRecord(_Record):
    """A grasp checkpoint's record of its training data."""

    data: Text
    simulation: SimulationRecord | None = None
    train_images: Count
    label_force_n: LabelForceRecord
    fixed95_force_n: Force | None = None


class PatchVAEConfig(_Record):
    """``tvgd.models.patch_vae.PatchVAE``'s constructor arguments."""

    channels: Annotated[int, Field(strict=True, ge=1, le=64)]
    size: Annotated[int, Field(strict=True, ge=8, le=512, multiple_of=8)]      # pixels
    latent: Annotated[int, Field(strict=True, ge=1, le=4096)]
    width: Annotated[int, Field(strict=True, ge=1, le=4096)]


Pixels = Annotated[int, Field(strict=True, ge=16, le=2048)]          # a network input's side
Fraction = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0.0, lt=1.0)]
Flag = Annotated[bool, Field(strict=True)]


class DataSettingsRecord(_Record):
    """The pre-processing a grasp checkpoint was trained with (``data_settings``)."""

    source: Annotated[str, Field(strict=True, max_length=64)] | None = None
    output_size: Pixels | None = None                            # None: the planner's default
    crop_size: _number(high=8192, above=0.0) | None = None        # pixels of the source image
    width_scale: _number(high=1e5, above=0.0) | None = None
    depth_input: Literal["range", "height"] | None = None


class DataModuleRecord(_Record):
    """``tvgd.datasets.GraspDataModule``'s arguments, as a checkpoint keeps them."""

    path: Text
    batch_size: Annotated[int, Field(strict=True, ge=1, le=4096)] = 8
    split: Literal["image", "object"] = "image"
    test_fraction: Fraction = 0.1
    val_fraction: Fraction = 0.1
    folds: Annotated[int, Field(strict=True, ge=2, le=1000)] | None = None
    fold: Annotated[int, Field(strict=True, ge=0, le=999)] = 0
    seed: Count = 0
    online_augment: Flag = False
    use_stored_copies: Flag = True
    rotations_deg: tuple[_number(-360.0, 360.0), ...] | list[_number(-360.0, 360.0)] = Field(default=(0.0,), max_length=64)
    zoom_range: tuple[_number(above=0.0, high=4.0), _number(above=0.0, high=4.0)] | \
        Annotated[list[_number(above=0.0, high=4.0)], Field(min_length=2, max_length=2)] = (0.5, 1.0)
    num_workers: Annotated[int, Field(strict=True, ge=0, le=1024)] = 0
    pin_memory: Flag | None = None
    persistent_workers: Flag = True

    @model_validator(mode="after")
    def _consistent(self):
        if self.test_fraction + self.val_fraction >= 1:
            raise ValueError(f"test_fraction + val_fraction must leave images to train on (sum below 1), got "
                             f"{self.test_fraction} + {self.val_fraction}")
        if self.folds is not None and self.fold >= self.folds:
            raise ValueError(f"fold must be below folds ({self.folds}), got {self.fold}")
        return self


def _where(loc) -> str:
    return ".".join(str(part) for part in loc)


def checked_record(schema: type[BaseModel], record, path, field: str):
    """``record`` (plain data read from ``path``, under ``field``) validated against ``schema``,
    or a ``DataFormatError``: ``<path>: <field>.<key>: <what was expected>, got <value>``."""
    try:
        return schema.model_validate(record)
    except ValidationError as e:
        err = e.errors(include_url=False)[0]
        key = _where((field, *err["loc"]))
        msg = err["msg"].rstrip(".")
        if err["type"] == "value_error":          # a check across fields: its message names the values
            raise DataFormatError(path, f"{key}: {msg.removeprefix('Value error, ')}") from None
        got = _short.repr(err.get("input")) if err["type"] != "missing" else "nothing"
        raise DataFormatError(path, f"{key}: {msg[:1].lower() + msg[1:]}, got {got}") from None


def checked_training_record(record, path) -> dict | None:
    """A checkpoint's ``training_data`` checked (None where a checkpoint has none), as plain data."""
    if record is None:
        return None
    return checked_record(TrainingRecord, record, path, "training_data").model_dump(exclude_unset=True)


def checked_data_settings(record, path) -> dict | None:
    """A checkpoint's ``data_settings`` checked (None where it has none), as plain data."""
    if record is None:
        return None
    return checked_record(DataSettingsRecord, record, path, "data_settings").model_dump(exclude_unset=True)


def checked_datamodule_record(record, path) -> dict | None:
    """A checkpoint's ``datamodule_hyper_parameters`` checked (None where it has none), as plain data."""
    if record is None:
        return None
    return checked_record(DataModuleRecord, dict(record), path, "datamodule_hyper_parameters").model_dump(
        exclude_unset=True)
