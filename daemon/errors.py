"""Named errors that reach the user as one line, never as a traceback.

The base class and the validation-error formatter live in
:mod:`estimation.errors` so that lower layers can use them; they are
re-exported here for the daemon's own code.
"""

from estimation.errors import HelideckError, format_validation_error, read_toml

__all__ = ["CommandError", "ConfigError", "HelideckError", "format_validation_error", "read_toml"]


class ConfigError(HelideckError):
    """The configuration file is missing, unreadable or has a bad value (the message names the key)."""


class CommandError(HelideckError):
    """A command was given bad input (a file that does not exist, a malformed argument)."""
