"""Write a table into ``config.toml`` by editing its text, so comments and layout survive.

Field tools save their results (a calibrated camera profile, a tuned colour
profile) into the configuration a person also edits by hand. Re-serialising
the parsed TOML would drop every comment, so this edits lines: the keys of
the target table are replaced in place (a trailing comment kept), missing
keys are added, and a missing table is appended after its siblings. The new
text is validated by loading it over the shipped defaults, as a user's file
loads, before the file is replaced (atomically), so a save can never leave a
configuration that does not start. A missing file is created holding only
the saved table.
"""

from __future__ import annotations

import os
import re
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path

from daemon.errors import ConfigError
from daemon.settings import Settings, settings_from_text

TomlValue = float | int | bool | str | Sequence["TomlValue"] | Mapping[str, "TomlValue"]
_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")
_HEADER = re.compile(r"^\s*\[\[?\s*([^\]]+?)\s*\]\]?\s*(#.*)?$")


def format_key(part: str) -> str:
    return part if _BARE_KEY.match(part) else '"' + part.replace("\\", "\\\\").replace('"', '\\"') + '"'


def format_value(value: TomlValue) -> str:
    """A TOML literal for numbers, booleans, strings, arrays and inline tables."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        text = repr(float(value))
        return text if ("." in text or "e" in text or "inf" in text or "nan" in text) else text + ".0"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, Mapping):
        return "{ " + ", ".join(f"{format_key(k)} = {format_value(v)}" for k, v in value.items()) + " }"
    return "[" + ", ".join(format_value(v) for v in value) + "]"


def _split_header(name: str) -> tuple[str, ...]:
    """``cameras."my cam"`` / ``cameras.sim`` → ("cameras", "my cam") / ("cameras", "sim").

    Whitespace around dots is insignificant, inside quotes it is part of the key.
    """
    parts: list[str] = []
    current, quoted, escaped = "", False, False
    for ch in name:
        if quoted:
            if escaped:
                current += ch
                escaped = False
            elif ch == "\\":
                escaped = True
            elif ch == '"':
                quoted = False
            else:
                current += ch
        elif ch == '"':
            quoted = True
        elif ch == ".":
            parts.append(current)
            current = ""
        elif not ch.isspace():
            current += ch
    parts.append(current)
    return tuple(parts)


def set_table(text: str, table: Sequence[str], values: Mapping[str, TomlValue], comment: str = "") -> str:
    """Return ``text`` with ``[table]`` holding ``values`` (other keys of that table and the file untouched)."""
    lines = text.splitlines()
    target = tuple(table)
    headers = [(i, _split_header(m.group(1))) for i, line in enumerate(lines) if (m := _HEADER.match(line))]
    start = next((i for i, parts in headers if parts == target), None)
    if start is None:
        # Append after the last table sharing the parent (e.g. after the other [cameras.*]).
        parent = target[:-1]
        siblings = [i for i, parts in headers if parts[: len(parent)] == parent and len(parts) > len(parent)] if parent else []
        if siblings:
            after = siblings[-1]
            end = next((i for i, _ in headers if i > after), len(lines))
            while end > after + 1 and not lines[end - 1].strip():
                end -= 1
        else:
            end = len(lines)
            while end > 0 and not lines[end - 1].strip():
                end -= 1
        header = "[" + ".".join(format_key(p) for p in target) + "]" + (f"  # {comment}" if comment else "")
        block = ["", header] + [f"{format_key(k)} = {format_value(v)}" for k, v in values.items()]
        lines[end:end] = block
        return "\n".join(lines) + "\n"
    end = next((i for i, _ in headers if i > start), len(lines))
    remaining = dict(values)
    last_key_line = start
    for i in range(start + 1, end):
        match = re.match(r"^(\s*)([A-Za-z0-9_\"-]+)\s*=\s*(.*)$", lines[i])
        if not match:
            continue
        last_key_line = i
        key = match.group(2).strip('"')
        if key in remaining:
            tail = ""
            rest = match.group(3)
            if '"' not in rest and "#" in rest:
                tail = "  " + rest[rest.index("#"):]
            lines[i] = f"{match.group(1)}{format_key(key)} = {format_value(remaining.pop(key))}{tail}"
    if remaining:
        lines[last_key_line + 1:last_key_line + 1] = [f"{format_key(k)} = {format_value(v)}" for k, v in remaining.items()]
    if comment:  # the header's comment describes the table's origin: it is replaced, not appended
        header_text = _HEADER.match(lines[start])
        lines[start] = lines[start][: header_text.start(2)].rstrip() if header_text.group(2) else lines[start].rstrip()
        lines[start] += f"  # {comment}"
    return "\n".join(lines) + "\n"


NEW_FILE_HEADER = (
    "# helideck settings: only the keys set here differ from the shipped defaults\n"
    "# (`helideck config defaults` prints those; `helideck config show` the effective values).\n"
)


def write_table(path: Path, table: Sequence[str], values: Mapping[str, TomlValue], comment: str = "") -> Settings:
    """Edit ``path`` in place (validated, atomic; created if missing); returns the settings as they will now load."""
    try:
        original = path.read_text(encoding="utf-8") if path.exists() else NEW_FILE_HEADER
    except OSError as error:
        raise ConfigError(f"cannot read configuration {path}: {error.strerror or error}") from None
    updated = set_table(original, table, values, comment)
    settings = settings_from_text(updated, str(path))  # as it will load over the defaults; a bad edit raises, naming the key
    directory = path.resolve().parent
    try:
        fd, temporary = tempfile.mkstemp(prefix=".config-", suffix=".toml", dir=directory)
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            handle.write(updated)
        if path.exists():
            os.chmod(temporary, path.stat().st_mode & 0o777)  # keep the file's permissions
        os.replace(temporary, path)
    except OSError as error:
        raise ConfigError(f"cannot write configuration {path}: {error.strerror or error}") from None
    return settings
