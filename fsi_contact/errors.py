"""Errors that reach the user as one clear line (the command line prints them, no traceback)."""


class FsiContactError(Exception):
    """Base class: anything the user can fix (bad input, impossible geometry, missing file)."""

    exit_status = 1


class ConfigError(FsiContactError):
    """A case config that cannot be used: unknown key, wrong type, out of range, inconsistent."""

    exit_status = 2


class GeometryError(ConfigError):
    """A geometry the scene cannot build (overlapping bodies, parts that do not fit)."""


class OutputError(FsiContactError):
    """An output folder or file that cannot be written, replaced or continued (not a run's,
    unwritable, in use)."""

    exit_status = 2
