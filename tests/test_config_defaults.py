"""One place for each default: the shipped config.toml holds every value, the schemas none.

These fail when a schema field gets a default again (two places for one
fact), when config.toml and the schemas disagree on any key, when a key in
config.toml has no comment, or when an installed package cannot find the
shipped file.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tomllib
import zipfile
from collections.abc import Mapping
from typing import Any

import pytest
from pydantic import BaseModel, Field

from daemon.config_layers import Key, dotted, schema_keys, schema_models, unknown_keys
from daemon.settings import SHIPPED_CONFIG, Settings, shipped_config_text
from tests.conftest import REPO

_KEY_LINE = re.compile(r'^\s*([A-Za-z0-9_-]+|"[^"]*")\s*=')
_HEADER = re.compile(r"^\s*\[")
_STRING = re.compile(r'"(?:[^"\\]|\\.)*"|\'[^\']*\'')


def fields_with_defaults(root: type[BaseModel]) -> list[str]:
    """``Class.field`` for every field of every model under ``root`` that the loader could leave out."""
    return sorted(f"{model.__qualname__}.{name}" for model in schema_models(root)
                  for name, field in model.model_fields.items() if not field.is_required())


def missing_keys(data: Mapping[str, Any], model: type[BaseModel], prefix: Key = ()) -> list[str]:
    """Schema keys that ``data`` lacks (every entry of a named table must hold all of its model's keys)."""
    missing = []
    for name, field in model.model_fields.items():
        key = prefix + (name,)
        if name not in data:
            missing.append(dotted(key))
            continue
        value, annotation = data[name], field.annotation
        if isinstance(annotation, type) and issubclass(annotation, BaseModel):
            missing += missing_keys(value, annotation, key)
        elif getattr(annotation, "__origin__", None) is dict:
            entry_model = annotation.__args__[1]
            if not value:
                missing.append(dotted(key + ("<an entry>",)))
            for entry, content in value.items():
                missing += missing_keys(content, entry_model, key + (entry,))
    return missing


def uncommented_keys(text: str) -> list[str]:
    """``line N: key`` for key lines with neither a trailing comment nor a comment line right above."""
    found = []
    previous = ""
    for number, line in enumerate(text.splitlines(), 1):
        match = _KEY_LINE.match(line)
        if match and not _HEADER.match(line):
            has_trailing = "#" in _STRING.sub("", line)
            if not has_trailing and not previous.lstrip().startswith("#"):
                found.append(f"line {number}: {match.group(1)}")
        if line.strip():
            previous = line
    return found


def test_no_settings_schema_field_has_a_default():
    assert fields_with_defaults(Settings) == [], "defaults belong in config.toml only; remove them from the schema"


def test_the_default_check_finds_a_default_however_deep():
    class Inner(BaseModel):
        rate_hz: float = Field(30.0, gt=0, description="a default that should be in config.toml")
        gain: float = Field(gt=0, description="fine")

    class Outer(BaseModel):
        inner: Inner
        named: dict[str, Inner]
        enabled: bool = True

    assert fields_with_defaults(Outer) == sorted([f"{Outer.__qualname__}.enabled", f"{Inner.__qualname__}.rate_hz"])


def test_every_settings_schema_refuses_unknown_keys():
    lax = [model.__qualname__ for model in schema_models(Settings) if model.model_config.get("extra") != "forbid"]
    assert lax == []


def test_the_shipped_file_and_the_schemas_hold_the_same_keys():
    data = tomllib.loads(shipped_config_text())
    assert missing_keys(data, Settings) == [], "in the schemas but not in config.toml"
    assert [dotted(key) for key, _ in unknown_keys(data, Settings)] == [], "in config.toml but not in the schemas"
    # The walk is not vacuous: it sees nested sections, named tables and the keys inside them.
    keys = {dotted(key) for key in schema_keys(Settings)}
    assert {"control.rate_hz", "control.autonomous.x.kp", "cameras.*.fx", "vision.hsv_profiles.*.green.h", "sim.ports.truth"} <= keys
    assert len(keys) > 300


def test_the_key_checks_find_a_missing_and_an_extra_key():
    data = tomllib.loads(shipped_config_text())
    del data["control"]["autonomous"]["x"]["ki"]
    del data["cameras"]["sim"]["rotation_columns"]
    data["pad"]["disk_radius"] = 0.4
    assert missing_keys(data, Settings) == ["cameras.sim.rotation_columns", "control.autonomous.x.ki"]
    assert [dotted(key) for key, _ in unknown_keys(data, Settings)] == ["pad.disk_radius"]


def test_every_key_in_the_shipped_file_is_commented():
    assert uncommented_keys(shipped_config_text()) == [], "say what each key means and its unit"


def test_the_comment_check_finds_a_bare_key():
    text = '[a]  # section\nx = 1  # ok\n# about y\ny = 2\n\nz = "#not a comment"\n'
    assert uncommented_keys(text) == ["line 6: z"]


def test_the_shipped_defaults_are_the_repository_config():
    assert shipped_config_text() == (REPO / "config.toml").read_text(encoding="utf-8")
    assert SHIPPED_CONFIG.name == "config.toml"


@pytest.mark.slow
def test_an_installed_wheel_finds_its_defaults(tmp_path):
    """Build the wheel from a copy of the tracked files (as a fresh clone has them) and load settings from it."""
    tracked = subprocess.run(["git", "ls-files", "-z"], cwd=REPO, check=True, capture_output=True).stdout.decode().split("\0")
    source = tmp_path / "src"
    for name in filter(None, tracked):
        target = source / name
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(REPO / name, target, follow_symlinks=False)
    wheels = tmp_path / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "-w", str(wheels), str(source)],
                   check=True, capture_output=True, timeout=300)
    (wheel,) = wheels.glob("helideck-*.whl")
    with zipfile.ZipFile(wheel) as archive:
        assert archive.read("daemon/config.toml").decode("utf-8") == (REPO / "config.toml").read_text(encoding="utf-8")
    # Import straight from the wheel (a zip), from a directory without any config.toml.
    probe = ("import daemon, daemon.settings as s; "
             "assert daemon.__file__.startswith(sys.argv[1]), daemon.__file__; "
             "print(s.load_settings().control.rate_hz, s.resolve_settings().layers)")
    env = {key: value for key, value in os.environ.items() if not key.startswith("HELIDECK_")}
    env["PYTHONPATH"] = str(wheel)
    out = subprocess.run([sys.executable, "-c", "import sys; " + probe, str(wheel)], cwd=tmp_path, env=env,
                         check=True, capture_output=True, text=True, timeout=120)
    assert out.stdout.split() == ["30.0", "('default',)"]
