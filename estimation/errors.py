"""The base of every named error, where every layer may import it.

``estimation`` is the lowest layer (``drivers``, ``daemon`` and ``web`` build
on it, it imports none of them), so the base class and the formatter of
pydantic validation errors live here: a driver or the simulator can raise an
error the command line prints as one line without importing ``daemon``.
"""

from __future__ import annotations

import tomllib
from collections.abc import Callable
from pathlib import Path

from pydantic import ValidationError

Location = tuple[str | int, ...]


class HelideckError(Exception):
    """Base of every error the command line reports as ``helideck: error: <message>``."""


def format_validation_error(error: ValidationError, source: str | Callable[[Location], str]) -> str:
    """``source: key 'a.b': message`` per problem, so a bad value names its key.

    ``source`` is the file the data came from, or a function of the problem's
    location when the data was merged from several (each key's own origin).
    """
    problems = []
    for item in error.errors():
        location = tuple(item["loc"])
        key = ".".join(str(part) for part in location) or "<root>"
        origin = source(location) if callable(source) else source
        problems.append(f"{origin}: key {key!r}: {item['msg']}")
    return "; ".join(problems)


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
