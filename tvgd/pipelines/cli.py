"""Helpers shared by the command-line tools."""

from __future__ import annotations

import functools
import logging
import re
import sys
from pathlib import Path

from omegaconf import DictConfig, ListConfig, OmegaConf
from omegaconf.errors import MissingMandatoryValue, OmegaConfBaseException

from ..errors import DataFormatError, SettingsError

log = logging.getLogger("tvgd")


def clear_errors(fn):
    """Bad input ends the program with one line naming the file, field or value and what was
    expected (exit status 2), not a traceback: the project's own ``DataFormatError`` (a bad file)
    and ``SettingsError`` (a bad setting), a missing file or a missing mandatory setting. Anything
    else is a bug, not the user's mistake: it keeps its traceback, with a line saying so."""
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            if args and isinstance(args[0], DictConfig):
                check_booleans(args[0])          # before anything runs
                check_at_the_door(args[0])
            return fn(*args, **kwargs)
        except (DataFormatError, FileNotFoundError) as e:
            log.error("%s", e)
            sys.exit(2)
        except MissingMandatoryValue as e:
            key = getattr(e, "full_key", None) or "a required setting"
            log.error("missing setting: %s must be given on the command line (%s=...)", key, key)
            sys.exit(2)
        except SettingsError as e:
            log.error("bad setting: %s", e)
            sys.exit(2)
        except Exception as e:
            # hydra.utils.instantiate wraps what a component's constructor raised (a DataModule
            # refusing data.test_fraction=1.5) in an InstantiationException: the user's mistake still
            cause = e.__cause__
            while cause is not None and not isinstance(cause, (DataFormatError, SettingsError)):
                cause = cause.__cause__
            if cause is not None:
                log.error("%s%s", "bad setting: " if isinstance(cause, SettingsError) else "", cause)
                sys.exit(2)
            log.error("an unexpected error, which is a bug in tvgd: please report it with the traceback below")
            raise
    return wrapper


CONF = Path(__file__).resolve().parents[2] / "conf"


def check_command_line(config_name: str | None = None, argv: list[str] | None = None,
                       conf: Path | None = None) -> None:
    """Before Hydra composes anything: ``--help`` prints the settings the chosen pipeline reads
    (``tvgd.pipelines.help``) and exits; an override that sets a config group to null
    (``logger=null``) is refused in one line, where Hydra would end with a traceback of its own
    (a group is switched off with Hydra's delete, ``~logger``)."""
    conf = conf or CONF
    if config_name:
        from .help import print_help_if_asked
        print_help_if_asked(config_name, argv, conf)
    groups = {".".join(d.relative_to(conf).parts) for d in conf.rglob("*") if d.is_dir()}
    for arg in sys.argv[1:] if argv is None else argv:
        key, eq, value = arg.partition("=")
        key = key.lstrip("+")
        if eq and key in groups and value.strip().lower() in ("null", "none", "~", ""):
            options = ", ".join(sorted(f.stem for f in (conf / key.replace(".", "/")).glob("*.yaml")))
            print(f"bad setting: {arg}: a config group is switched off with ~{key} (Hydra's delete), not "
                  f"{key}={value}; its options are {options}", file=sys.stderr)   # Hydra's logging is not set up yet
            sys.exit(2)
# settings that are booleans in conf/ and also take an integer where their tool defines one
INT_OR_BOOL = frozenset({"trainer.fast_dev_run"})      # Lightning: true, or that many batches


def _packages(conf: Path) -> dict[str, set[str]]:
    """Where each config group's options land besides their own package: ``group@package`` in a
    primary config's defaults list (``_here_`` is the primary config's root)."""
    import yaml
    moved: dict[str, set[str]] = {}
    for f in conf.glob("*.yaml"):
        for entry in (yaml.safe_load(f.read_text()) or {}).get("defaults") or []:
            for key in entry if isinstance(entry, dict) else ():
                group, _, package = key.lstrip("+").partition("@")
                if package:
                    moved.setdefault(group, set()).add("" if package == "_here_" else package)
    return moved


def declared_package(text: str, group: str) -> str | None:
    """The package a config file's ``# @package`` header puts its keys under (dotted; "" for
    ``_global_``), or None without a header."""
    header = re.search(r"^# @package (\S+)", text, re.M)
    if not header:
        return None
    return {"_global_": "", "_group_": group}.get(header.group(1), header.group(1))


@functools.cache
def boolean_settings(conf: Path = CONF) -> frozenset[str]:
    """Every setting of the project's configs (dotted, as on the command line) that is a boolean
    wherever it is written in ``conf/``: a group option's keys sit under its package (the group,
    ``# @package``, or where a defaults list puts it)."""
    import yaml
    moved = _packages(conf)
    kinds: dict[str, set[type]] = {}
    for f in sorted(conf.rglob("*.yaml")):
        text = f.read_text()
        group = ".".join(f.parent.relative_to(conf).parts)
        declared = declared_package(text, group)
        bases = {group} | moved.get(group, set()) if declared is None else {declared}

        def walk(node, path):
            if isinstance(node, dict):
                for key, value in node.items():
                    if not path and key in ("defaults", "hydra"):
                        continue
                    walk(value, f"{path}.{key}" if path else str(key))
            elif not isinstance(node, list):
                for base in bases:
                    kinds.setdefault(f"{base}.{path}" if base else path, set()).add(type(node))
        walk(yaml.safe_load(text) or {}, "")
    return frozenset(path for path, k in kinds.items() if k == {bool})


def check_booleans(cfg: DictConfig) -> None:
    """Every boolean setting is ``true`` or ``false`` (Hydra's booleans): ``appearance.enabled=no``
    is the string "no", which ``bool()`` would read as True. Refused in one line."""
    for path in sorted(boolean_settings()):
        try:
            value = OmegaConf.select(cfg, path, default=None, throw_on_missing=False)
        except OmegaConfBaseException:       # an interpolation another check reports
            continue
        if value is None or isinstance(value, (bool, DictConfig, ListConfig)):   # unset, or another tool's section
            continue
        if path in INT_OR_BOOL and isinstance(value, int):
            continue
        raise SettingsError(f"{path} must be true or false, got {value!r}")


# settings every pipeline reads alike, checked before any work wherever they sit in a config:
# counts of things where 0 would mean nothing to do, and rates
SEED_KEYS = {"seed", "calibration_seed"}
COUNT_KEYS = {"n_scenes", "trials_per_object", "calibration_trials_per_object", "attempts", "runs", "batch_size",
              "candidates_per_object", "views_per_set", "n_images"}
POSITIVE_KEYS = {"lr", "learning_rate"}


def _leaves(node, prefix=""):
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _leaves(v, f"{prefix}{k}.")
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _leaves(v, f"{prefix}{i}.")
    else:
        yield prefix[:-1], node


def check_at_the_door(cfg: DictConfig) -> None:
    """The settings that, wrong, failed only after work had started (in a build's workers, after
    a dataset was written, inside numpy or torch), refused before anything runs, in one line:
    seeds are whole numbers 0 or more; ``workers`` a positive number or null; ``preview`` 0 or
    more (a count of images for the grasp builder; a yes / no elsewhere passes); counts of things
    at least 1; learning rates above 0; and every number finite."""
    import math
    try:
        tree = OmegaConf.to_container(cfg, resolve=True, throw_on_missing=False)
    except OmegaConfBaseException:            # an interpolation the pipeline reports in its own words
        return
    for path, value in _leaves(tree):
        if value is None or isinstance(value, str) or path.startswith("hydra."):
            continue
        key = path.rsplit(".", 1)[-1]
        number = isinstance(value, (int, float)) and not isinstance(value, bool)
        if isinstance(value, float) and not math.isfinite(value):
            raise SettingsError(f"{path} must be a finite number, got {value!r}")
        if key in SEED_KEYS and not (number and isinstance(value, int) and value >= 0):
            raise SettingsError(f"{path} must be a whole number, 0 or more, got {value!r}")
        if key == "workers" and not (number and isinstance(value, int) and value >= 1):
            raise SettingsError(f"{path} must be a positive number of processes, or null for all cores; got {value!r}")
        if key == "preview" and not isinstance(value, bool) and not (number and isinstance(value, int) and value >= 0):
            raise SettingsError(f"{path} must be a whole number of images, 0 or more, got {value!r}")
        if key in COUNT_KEYS and number and not (isinstance(value, int) and value >= 1):
            raise SettingsError(f"{path} must be a whole number, at least 1, got {value!r}")
        if key in POSITIVE_KEYS and number and not value > 0:
            raise SettingsError(f"{path} must be above 0, got {value!r}")


def flag(cfg, key: str) -> bool:
    """``cfg.<key>`` (dotted) as a boolean: only true or false, or a SettingsError naming the key."""
    value = OmegaConf.select(cfg, key) if isinstance(cfg, DictConfig) else cfg[key]
    if not isinstance(value, bool):
        raise SettingsError(f"{key} must be true or false, got {value!r}")
    return value


def route_lightning_logs() -> None:
    """Lightning's loggers come with a console handler of their own, so where the root logger has
    handlers (Hydra's, which also write the run's log file) every Lightning message was printed
    twice and missed the file. Hand them to the root logger then, as Lightning does itself when it
    is imported after the root logger is set up. Called before a Trainer is made."""
    if not logging.getLogger().hasHandlers():
        return
    for name in ("lightning", "lightning.pytorch", "lightning.fabric"):
        logger = logging.getLogger(name)
        logger.handlers.clear()
        logger.propagate = True


def setting(cfg, key: str, kind: type):
    """``cfg.<key>`` (dotted) converted to ``kind`` (int, float, or a tuple of them as
    ``(tuple, int)``), or a ValueError that names the key."""
    value = cfg
    for part in key.split("."):
        value = value[part]
    element = kind[1] if isinstance(kind, tuple) else kind
    try:
        if isinstance(kind, tuple):
            return tuple(element(v) for v in value)
        if element is int and isinstance(value, float) and not value.is_integer():
            raise ValueError
        return element(value)
    except (TypeError, ValueError):
        noun = {int: "integer", float: "number"}.get(element, element.__name__)
        what = f"a list of {noun}s" if isinstance(kind, tuple) else f"an {noun}" if noun[0] in "aeiou" else f"a {noun}"
        raise SettingsError(f"{key} must be {what}, got {value!r}") from None
