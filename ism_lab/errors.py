"""User-facing errors: the CLI prints their message and exits 2, never a traceback."""


class UserError(Exception):
    """Bad input from a user (config, layout, flag, file, GUI action)."""


class ConfigError(UserError):
    """A config or layout file (or an override) that does not validate."""
