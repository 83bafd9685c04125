"""Merge the configuration's layers, each over the one below, remembering where every value came from.

The layers, lowest first: the shipped defaults (the only complete one), the
user's file, ``HELIDECK_*`` environment variables, then the command line.
Every layer above the defaults holds only the keys it changes; tables merge
key by key, so a file with one key is a whole configuration and a new key
in a release reaches users who never copied it. A key the schema does not
know is refused here, before validation, as one line naming it and the
nearest valid key: validating a partial file would bury it under "Field
required" errors for everything the file does not repeat.

Nothing here knows the schema's content: the root model is a parameter.
"""

from __future__ import annotations

import difflib
import tomllib
import types
import typing
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

from pydantic import BaseModel

from daemon.errors import ConfigError
from estimation.errors import Location

Key = tuple[str, ...]

DEFAULT_SOURCE = "default"
COMMAND_LINE_SOURCE = "command line"
ENV_PREFIX = "HELIDECK_"
ENV_SEPARATOR = "__"


@dataclass(frozen=True, slots=True)
class Layer:
    """Nested TOML-shaped data and the name of where it came from (a path, a variable, ``command line``)."""

    source: str
    data: Mapping[str, Any]


@dataclass(frozen=True, slots=True)
class Merged:
    """The merged data and, for every leaf value, the source of the layer that set it."""

    data: dict[str, Any]
    sources: dict[Key, str]
    order: tuple[str, ...]  # every layer's source, lowest first

    def source_of(self, location: Location) -> str:
        """Where the value at a validation error's location came from.

        A leaf (or an element of a leaf array) has one source. A table that a
        model validator rejects, or that lacks a key, takes the highest layer
        that set a key in it (for a missing key, in the nearest table that
        has any): that layer's edit is what broke it.
        """
        key = tuple(str(part) for part in location)
        for length in range(len(key), 0, -1):
            table = key[:length]
            if table in self.sources:
                return self.sources[table]
            inside = {source for leaf, source in self.sources.items() if leaf[:length] == table}
            if inside:
                return max(inside, key=self.order.index)
        return DEFAULT_SOURCE


# ---- the schema's shape ---------------------------------------------------------------------------------------------


def _model(annotation: Any) -> type[BaseModel] | None:
    return annotation if isinstance(annotation, type) and issubclass(annotation, BaseModel) else None


def _entry_model(annotation: Any) -> type[BaseModel] | None:
    """The value model of ``dict[str, Model]``: a table of named entries (camera or colour profiles)."""
    if typing.get_origin(annotation) is dict:
        return _model(typing.get_args(annotation)[1])
    return None


def _wants_text(annotation: Any) -> bool:
    """True for ``str`` and ``Literal["a", "b"]`` fields (their environment values are taken as written)."""
    if annotation is str:
        return True
    if typing.get_origin(annotation) is Literal:
        return all(isinstance(arg, str) for arg in typing.get_args(annotation))
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        return any(_wants_text(arg) for arg in typing.get_args(annotation))
    return False


def _leaf_annotation(model: type[BaseModel], key: Key) -> Any:
    """The annotation of the field at ``key`` (entry names of named tables skipped), or None if unknown."""
    annotation: Any = model
    rest = list(key)
    while rest:
        if (sub := _model(annotation)) is not None:
            field = sub.model_fields.get(rest.pop(0))
            if field is None:
                return None
            annotation = field.annotation
        elif (entries := _entry_model(annotation)) is not None:
            rest.pop(0)
            annotation = entries
        else:
            return None
    return annotation


def schema_keys(model: type[BaseModel], prefix: Key = ()) -> Iterator[Key]:
    """Every leaf key of the schema; the entries of a named table appear as ``*``."""
    for name, field in model.model_fields.items():
        key = prefix + (name,)
        if (sub := _model(field.annotation)) is not None:
            yield from schema_keys(sub, key)
        elif (entries := _entry_model(field.annotation)) is not None:
            yield from schema_keys(entries, key + ("*",))
        else:
            yield key


def schema_models(model: type[BaseModel]) -> Iterator[type[BaseModel]]:
    """The root model and every model nested in it, each once."""
    seen: set[type[BaseModel]] = set()
    pending = [model]
    while pending:
        current = pending.pop()
        if current in seen:
            continue
        seen.add(current)
        yield current
        for field in current.model_fields.values():
            nested = _model(field.annotation) or _entry_model(field.annotation)
            if nested is not None:
                pending.append(nested)


def dotted(key: Sequence[str]) -> str:
    return ".".join(key)


def _nearest(name: str, table: Key, model: type[BaseModel], root: type[BaseModel]) -> str:
    """``did you mean 'x'?`` for a close sibling or the same name in another table; else the table's keys."""
    siblings = list(model.model_fields)
    close = difflib.get_close_matches(name, siblings, n=1, cutoff=0.6)
    if close:
        return f"did you mean {dotted(table + (close[0],))!r}?"
    elsewhere = [key for key in schema_keys(root) if key[-1] == name]
    if elsewhere:
        return f"did you mean {dotted(elsewhere[0])!r}?"
    where = f"[{dotted(table)}]" if table else "the top level"
    return f"{where} has: {', '.join(siblings)}"


def unknown_keys(data: Mapping[str, Any], root: type[BaseModel]) -> list[tuple[Key, str]]:
    """``(key, hint)`` for every key in ``data`` the schema does not have (new entries of named tables are fine)."""
    found: list[tuple[Key, str]] = []

    def walk(table: Mapping[str, Any], model: type[BaseModel], prefix: Key) -> None:
        for name, value in table.items():
            field = model.model_fields.get(name)
            if field is None:
                found.append((prefix + (name,), _nearest(name, prefix, model, root)))
                continue
            if not isinstance(value, Mapping):
                continue  # a wrong type is the validator's to report
            if (sub := _model(field.annotation)) is not None:
                walk(value, sub, prefix + (name,))
            elif (entries := _entry_model(field.annotation)) is not None:
                for entry, content in value.items():
                    if isinstance(content, Mapping):
                        walk(content, entries, prefix + (name, entry))

    walk(data, root, ())
    return found


def check_known(layer: Layer, root: type[BaseModel]) -> None:
    """Raise one ConfigError line per unknown key of ``layer``."""
    problems = unknown_keys(layer.data, root)
    if problems:
        raise ConfigError("\n".join(f"{layer.source}: key {dotted(key)!r}: unknown key; {hint}" for key, hint in problems))


# ---- layers from text, the environment and the command line ------------------------------------------------------------


def parse_toml(text: str, source: str) -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"{source}: not valid TOML: {error}") from None


def parse_value(text: str, annotation: Any) -> Any:
    """A TOML value (``40``, ``true``, ``[1, 2]``, ``"x"``); text fields and what is not TOML stay as written."""
    try:
        value = tomllib.loads(f"value = {text}")["value"]
    except tomllib.TOMLDecodeError:
        return text
    return text if _wants_text(annotation) and not isinstance(value, str) else value


def _nest(key: Key, value: Any) -> dict[str, Any]:
    for part in reversed(key[1:]):
        value = {part: value}
    return {key[0]: value}


def _override(source: str, key: Key, text: str, root: type[BaseModel]) -> Layer:
    if not key or any(not part for part in key):
        raise ConfigError(f"{source}: {dotted(key)!r} is not a key: give section and key names, e.g. control.rate_hz")
    return Layer(source, _nest(key, parse_value(text, _leaf_annotation(root, key))))


def environment_layers(environ: Mapping[str, str], root: type[BaseModel]) -> list[Layer]:
    """``HELIDECK_CONTROL__RATE_HZ=40`` → ``control.rate_hz = 40``: ``__`` between levels, names lower-cased.

    Variables without ``__`` (such as ``HELIDECK_CONFIG``) are not settings.
    Sorted by name, so a variable setting a whole table comes before one
    setting a key inside it.
    """
    layers = []
    for name in sorted(environ):
        if name.startswith(ENV_PREFIX) and ENV_SEPARATOR in name:
            key = tuple(part.lower() for part in name[len(ENV_PREFIX):].split(ENV_SEPARATOR))
            layers.append(_override(name, key, environ[name], root))
    return layers


def command_line_layers(assignments: Sequence[str], root: type[BaseModel]) -> list[Layer]:
    """``--set control.rate_hz=40`` assignments, in the order given (a later one wins)."""
    layers = []
    for assignment in assignments:
        name, equals, text = assignment.partition("=")
        if not equals:
            raise ConfigError(f"{COMMAND_LINE_SOURCE}: --set {assignment!r}: write KEY=VALUE, e.g. --set control.rate_hz=40")
        layers.append(_override(COMMAND_LINE_SOURCE, tuple(name.strip().split(".")), text.strip(), root))
    return layers


# ---- merging ------------------------------------------------------------------------------------------------------------


def _record(value: Any, key: Key, source: str, sources: dict[Key, str]) -> Any:
    """A copy of ``value`` (tables copied, so no layer is changed by a later merge) with its leaves recorded."""
    if isinstance(value, Mapping):
        return {name: _record(item, key + (name,), source, sources) for name, item in value.items()}
    sources[key] = source
    return value


def _merge_into(target: dict[str, Any], data: Mapping[str, Any], source: str, prefix: Key, sources: dict[Key, str]) -> None:
    for name, value in data.items():
        key = prefix + (name,)
        if isinstance(value, Mapping) and isinstance(target.get(name), dict):
            _merge_into(target[name], value, source, key, sources)
            continue
        for replaced in [leaf for leaf in sources if leaf[: len(key)] == key]:
            del sources[replaced]
        target[name] = _record(value, key, source, sources)


def merge(layers: Sequence[Layer]) -> Merged:
    """Deep-merge tables, lowest layer first; a non-table value replaces whatever was below it."""
    data: dict[str, Any] = {}
    sources: dict[Key, str] = {}
    for layer in layers:
        _merge_into(data, layer.data, layer.source, (), sources)
    return Merged(data, sources, tuple(layer.source for layer in layers))
