"""Named errors that reach the user as one line, never as a traceback."""


class HelideckError(Exception):
    """Base of every error the command line reports as ``helideck: error: <message>``."""


class ConfigError(HelideckError):
    """The configuration file is missing, unreadable or has a bad value (the message names the key)."""


class CommandError(HelideckError):
    """A command was given bad input (a file that does not exist, a malformed argument)."""
