"""The base of every named error, where every layer may import it.

``estimation`` is the lowest layer (``drivers``, ``daemon`` and ``web`` build
on it, it imports none of them), so the base class and the formatter of
pydantic validation errors live here: a driver or the simulator can raise an
error the command line prints as one line without importing ``daemon``.
"""

from __future__ import annotations

from collections.abc import Callable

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
