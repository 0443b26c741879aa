"""Parsing of the small whitespace-separated label files used by Cornell and TVGD."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from .errors import DataFormatError

# the largest finite value a reading may hold: models and files keep readings as float32
FLOAT32_MAX = float(np.finfo(np.float32).max)


# what the published text formats write: decimal digits with an optional point and exponent. Python's
# float() also takes digit separators ("2_50" is 250), "infinity" and surrounding spaces, which no
# published format does
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
_NAN = re.compile(r"[+-]?nan", re.IGNORECASE)
_INFINITY = re.compile(r"[+-]?inf(?:inity)?", re.IGNORECASE)


def parse_number(text: str, allow_nan: bool = True, allow_infinity: bool = False) -> float:
    """One number of a text format, exactly as the published formats write it (``12``, ``-0.5``,
    ``1e-3``, and ``NaN`` where ``allow_nan``); anything else is a ``ValueError``. An infinity is
    read only with ``allow_infinity``, for a reader that refuses it with its own message."""
    if _NUMBER.fullmatch(text) or (allow_nan and _NAN.fullmatch(text)) or \
            (allow_infinity and _INFINITY.fullmatch(text)):
        return float(text)
    raise ValueError(f"not a number as text formats write one: {text!r}")


def read_utf8(path) -> str:
    """The text of ``path``, UTF-8 with an optional byte-order mark; other bytes name the line."""
    data = Path(path).read_bytes()
    try:
        return data.decode("utf-8-sig")          # a byte-order mark (Excel's "CSV UTF-8") is not part of the text
    except UnicodeDecodeError as e:
        raise DataFormatError(path, f"byte 0x{data[e.start]:02x} is not UTF-8; save the file as UTF-8 (it looks "
                                    "like another encoding, e.g. Latin-1 or Windows-1252)",
                              line=data[:e.start].count(b"\n") + 1) from None


def read_number_rows(path, columns: int, sep: str | None = None) -> list[tuple[int, list[float]]]:
    """Non-blank lines of ``path`` as (line number, floats); every line must have ``columns`` values.

    ``NaN`` parses (Cornell files contain it); infinities, values beyond float32's range (no pixel
    coordinate or voltage is that large) and anything else unparsable are errors naming the line.
    A UTF-8 byte-order mark and Windows line ends are accepted.
    """
    path = Path(path)
    if not path.is_file():
        raise DataFormatError(path, "label file not found")
    rows = []
    text = read_utf8(path)
    for lineno, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        parts = line.replace(",", " ").split() if sep is None else [p for p in line.strip().split(sep) if p.strip()]
        if len(parts) != columns:
            raise DataFormatError(path, f"expected {columns} numbers, got {len(parts)}: {line.strip()!r}", lineno)
        try:
            values = [parse_number(p.strip(), allow_infinity=True) for p in parts]
        except ValueError:
            raise DataFormatError(path, f"not a number in {line.strip()!r} (decimal digits, a point and an exponent; "
                                        "no digit separators)", lineno) from None
        if any(np.isinf(v) for v in values):
            raise DataFormatError(path, f"infinite value in {line.strip()!r}", lineno)
        if any(abs(v) > FLOAT32_MAX for v in values):
            raise DataFormatError(path, f"value beyond float32's range in {line.strip()!r}", lineno)
        rows.append((lineno, values))
    return rows


def group_rows(path, rows, size: int, what: str):
    """Split rows into groups of ``size``; yield (first line number, array, has_nan)."""
    if len(rows) % size:
        raise DataFormatError(path, f"{len(rows)} lines is not a multiple of {size} ({what})")
    for i in range(0, len(rows), size):
        block = np.array([r[1] for r in rows[i:i + size]], dtype=np.float64)
        yield rows[i][0], block, bool(np.isnan(block).any())
