"""The project's two exceptions for bad input, which the command-line tools turn into one line:
``DataFormatError`` for a bad file (always naming it) and ``SettingsError`` for a setting or
argument out of range or of the wrong kind. Any other exception is a bug, and keeps its traceback."""

from __future__ import annotations

from pathlib import Path


class DataFormatError(ValueError):
    """A data file is missing, unreadable or not in the expected format."""

    def __init__(self, path, message: str, line: int | None = None):
        self.path = Path(path)
        self.line = line
        self.message = message
        where = f"{self.path}:{line}" if line is not None else str(self.path)
        super().__init__(f"{where}: {message}")

    def __reduce__(self):
        # raised in a worker process, it must pickle back to the parent with its fields
        return self.__class__, (self.path, self.message, self.line)


class SettingsError(ValueError):
    """A setting or argument is out of range or of the wrong kind; the message names it and what
    was expected."""


def first_line(e: BaseException, limit: int | None = None) -> str:
    """The first line of a library's exception message (many span several lines of advice), or
    its type's name when it has none: what a one-line error quotes of it."""
    text = str(e).strip()
    return text.splitlines()[0][:limit] if text else type(e).__name__      # limit: at most that many characters


def check_settings(settings, checks) -> None:
    """Raise ``SettingsError("<name> must be <expected>, got <value>")`` for the first failed check.
    A check is ``(ok, name, expected)`` or ``(ok, name, expected, value)``; without a value, the
    setting's attribute named by ``name`` (up to a space) is shown."""
    for check in checks:
        ok, name, expected = check[:3]
        if not ok:
            value = check[3] if len(check) > 3 else getattr(settings, name.split(" ")[0], None)
            raise SettingsError(f"{name} must be {expected}, got {value!r}")
