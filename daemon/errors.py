"""Named errors that reach the user as one line, never as a traceback."""

import tomllib
from pathlib import Path

from pydantic import ValidationError


class HelideckError(Exception):
    """Base of every error the command line reports as ``helideck: error: <message>``."""


class ConfigError(HelideckError):
    """The configuration file is missing, unreadable or has a bad value (the message names the key)."""


class CommandError(HelideckError):
    """A command was given bad input (a file that does not exist, a malformed argument)."""


def read_toml(path: Path, error: type[HelideckError], what: str, hint: str = "") -> dict:
    """A TOML file's tables, or ``error`` in one line: ``cannot read <what> PATH: why<hint>`` / ``PATH: not valid TOML: ...``."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as problem:
        raise error(f"cannot read {what} {path}: {problem.strerror or problem}{hint}") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as problem:
        raise error(f"{path}: not valid TOML: {problem}") from None


def format_validation_error(error: ValidationError, source: str) -> str:
    """One line per problem, ``source: key 'a.b': message``, so a bad value names its key."""
    problems = []
    for item in error.errors():
        key = ".".join(str(part) for part in item["loc"]) or "<root>"
        problems.append(f"{source}: key {key!r}: {item['msg']}")
    return "; ".join(problems)
