"""The project's own list of networks. Files name a network by a short key from it, never by an
import path: a checkpoint or exported config can therefore not make the loader import or call
anything else (a ``_target_`` read from a file would reach any importable callable).

A network spec is plain data: ``{"name": "ugnet", "force_channels": 1, ...}``, the key plus
constructor arguments, checked against the constructor's signature and restricted to numbers,
strings, booleans and lists of them.
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping

from torch import nn

from .ggcnn import GGCNN
from .heads import DEPTH_NORMS
from .grconvnet import GRConvNet
from .ugnet import UGNet
from ..errors import SettingsError

NETWORKS: dict[str, type[nn.Module]] = {"ugnet": UGNet, "ggcnn": GGCNN, "grconvnet": GRConvNet}
DISPLAY_NAMES = {"ugnet": "UGNet", "ggcnn": "GGCNN", "grconvnet": "GRConvNet"}
# the input size each network's paper trains at (px)
PAPER_INPUT_SIZES = {"ugnet": 336, "ggcnn": 300, "grconvnet": 224}


def network_name(net: nn.Module) -> str | None:
    """The registry key of a network built from it (``"ggcnn"``), or None for another module."""
    return next((name for name, kind in NETWORKS.items() if type(net) is kind), None)


def _plain(value) -> bool:
    if value is None or isinstance(value, (bool, int, float, str)):
        return True
    return isinstance(value, (list, tuple)) and all(_plain(v) for v in value)


def check_network_spec(spec, source: str = "network config") -> tuple[str, dict]:
    """``(name, constructor arguments)`` of a spec, or a ValueError that names ``source`` and the
    offending entry."""
    if not isinstance(spec, Mapping):
        raise SettingsError(f"{source}: the network config must be a mapping, got {type(spec).__name__}")
    kwargs = dict(spec)
    name = kwargs.pop("name", None)
    if "_target_" in kwargs:
        raise SettingsError(f"{source}: refusing _target_ {kwargs['_target_']!r}: networks are named by a key "
                            f"({', '.join(NETWORKS)}), never by an import path")
    if name not in NETWORKS:
        raise SettingsError(f"{source}: unknown network {name!r}; known: {', '.join(NETWORKS)}")
    params = inspect.signature(NETWORKS[name]).parameters
    for key, value in kwargs.items():
        if key not in params:
            raise SettingsError(f"{source}: network {name!r} takes no argument {key!r} "
                                f"(it takes {', '.join(params)})")
        if not _plain(value):
            raise SettingsError(f"{source}: argument {key!r} of network {name!r} must be a number, string, "
                                f"boolean or list of them, got {type(value).__name__}")
    # a value the constructor would refuse only once the data is built and split
    if "depth_norm" in kwargs and kwargs["depth_norm"] not in DEPTH_NORMS:
        raise SettingsError(f"{source}: depth_norm must be one of {DEPTH_NORMS}, got {kwargs['depth_norm']!r}")
    return name, kwargs


def build_network(spec, source: str = "network config") -> nn.Module:
    """The network a spec describes (see the module docstring)."""
    name, kwargs = check_network_spec(spec, source)
    return NETWORKS[name](**kwargs)


def network_display_name(spec) -> str:
    """``GGCNN+F`` for a GG-CNN with a force head, as in the paper's tables."""
    name, kwargs = check_network_spec(spec)
    return DISPLAY_NAMES[name] + ("+F" if kwargs.get("force_channels") else "")


def _filled(spec) -> dict:
    """A spec with every constructor default filled in (tuples as lists, as a file holds them)."""
    name, kwargs = check_network_spec(spec)
    defaults = {k: p.default for k, p in inspect.signature(NETWORKS[name]).parameters.items()
                if p.default is not inspect.Parameter.empty}
    return {"name": name, **{k: list(v) if isinstance(v, tuple) else v for k, v in {**defaults, **kwargs}.items()}}


def network_differences(a, b) -> dict:
    """``{argument: (a's value, b's value)}`` where two specs build different networks; empty when
    they build the same one (a spec that spells out a default is the one that leaves it out, so
    checkpoints made before an argument existed match today's configs)."""
    fa, fb = _filled(a), _filled(b)
    return {k: (fa.get(k), fb.get(k)) for k in dict.fromkeys([*fa, *fb]) if fa.get(k) != fb.get(k)}


def same_network(a, b) -> bool:
    return not network_differences(a, b)
