"""Helpers shared by the command-line tools."""

from __future__ import annotations

import functools
import logging
import sys

from omegaconf.errors import MissingMandatoryValue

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
        except Exception:
            log.error("an unexpected error, which is a bug in tvgd: please report it with the traceback below")
            raise
    return wrapper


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
