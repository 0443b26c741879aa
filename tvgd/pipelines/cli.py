"""Helpers shared by the command-line tools."""

from __future__ import annotations

import functools
import logging
import sys

from ..io import DataFormatError

log = logging.getLogger("tvgd")


def clear_errors(fn):
    """Bad input ends the program with one line naming the file and the problem, not a traceback."""
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except (DataFormatError, FileNotFoundError) as e:
            log.error("%s", e)
            sys.exit(2)
    return wrapper
