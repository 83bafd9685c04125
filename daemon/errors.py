"""Named errors that reach the user as one line, never as a traceback."""

from pydantic import ValidationError


class HelideckError(Exception):
    """Base of every error the command line reports as ``helideck: error: <message>``."""


class ConfigError(HelideckError):
    """The configuration file is missing, unreadable or has a bad value (the message names the key)."""


class CommandError(HelideckError):
    """A command was given bad input (a file that does not exist, a malformed argument)."""


def format_validation_error(error: ValidationError, source: str) -> str:
    """One line per problem, ``source: key 'a.b': message``, so a bad value names its key."""
    problems = []
    for item in error.errors():
        key = ".".join(str(part) for part in item["loc"]) or "<root>"
        problems.append(f"{source}: key {key!r}: {item['msg']}")
    return "; ".join(problems)
