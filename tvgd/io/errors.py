"""The exceptions for bad input (defined in ``tvgd.errors``, below every package that raises them)."""

from ..errors import DataFormatError, SettingsError, check_settings

__all__ = ["DataFormatError", "SettingsError", "check_settings"]
