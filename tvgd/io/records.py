"""The schemas of the metadata records that ride along with files and are read back: one pydantic
model per record, with types, ranges, finiteness and a size limit on every field. A record is
checked when it is loaded, before anything uses it, and a bad field is one line naming the file,
the field, the value and what was expected (``DataFormatError``).

- ``TrainingRecord``: a grasp checkpoint's ``training_data`` (``tvgd.pipelines.provenance``):
  the dataset, its simulation, the training split's label forces and the ``fixed95`` force.
- ``PatchVAEConfig``: the patch VAE's architecture, in a ``.safetensors`` file's metadata and
  inside a height corrector (``.skops``); the network it describes is also bounded in size.
"""

from __future__ import annotations

import reprlib
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from ..errors import DataFormatError
from ..sim.depth_noise import DepthNoise
from ..sim.families import FAMILIES, SEED_STREAMS

MAX_TEXT = 4096                   # characters of a path or a name
MAX_FAMILIES = 64

_short = reprlib.Repr()
_short.maxstring, _short.maxother, _short.maxlist, _short.maxdict = 60, 60, 4, 4


def _number(low: float | None = None, high: float | None = None, *, above: float | None = None):
    """A finite number (an integer passes; a boolean, a string or a list does not) in a range."""
    return Annotated[float, Field(strict=True, allow_inf_nan=False, ge=low, le=high, gt=above)]


Force = _number(high=1e4, above=0.0)                     # N
Family = Literal[tuple(sorted(FAMILIES))]
Text = Annotated[str, Field(strict=True, max_length=MAX_TEXT)]
Count = Annotated[int, Field(strict=True, ge=0, le=10**9)]


class _Record(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


class DepthNoiseRecord(_Record):
    """``tvgd.sim.depth_noise.DepthNoise``'s fields as a simulation records them (its defaults
    where a field is not written); its own checks run again when the camera is built from it."""

    sigma: _number(0.0, 1.0) = DepthNoise.sigma                         # m
    sigma_quadratic: _number(0.0, 10.0) = DepthNoise.sigma_quadratic     # 1 / m
    baseline: _number(0.0, 10.0) = DepthNoise.baseline                   # m
    disparity_step: _number(0.0, 100.0) = DepthNoise.disparity_step     # pixels
    edge_dropout: _number(0.0, 1.0) = DepthNoise.edge_dropout
    edge_jump: _number(0.0, 10.0) = DepthNoise.edge_jump                 # m
    dark_dropout: _number(0.0, 1.0) = DepthNoise.dark_dropout
    transparent_dropout: _number(0.0, 1.0) = DepthNoise.transparent_dropout
    transparent_seen: _number(0.0, 1.0) = DepthNoise.transparent_seen
    inpaint: bool = DepthNoise.inpaint


class SimulationRecord(_Record):
    """The simulated source's settings that matter downstream (``simulation_record``)."""

    stream: Literal[tuple(SEED_STREAMS)] = "train"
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
        got = _short.repr(err.get("input")) if err["type"] != "missing" else "nothing"
        msg = err["msg"].rstrip(".")
        raise DataFormatError(path, f"{key}: {msg[:1].lower() + msg[1:]}, got {got}") from None


def checked_training_record(record, path) -> dict | None:
    """A checkpoint's ``training_data`` checked (None where a checkpoint has none), as plain data."""
    if record is None:
        return None
    return checked_record(TrainingRecord, record, path, "training_data").model_dump(exclude_unset=True)
