"""Saving into config.toml edits text: comments survive, bad results never reach the file."""

from __future__ import annotations

import shutil
import tomllib

import pytest

from daemon.errors import ConfigError
from daemon.field.config_edit import set_table, write_table
from daemon.settings import load_settings
from tests.conftest import REPO

SAMPLE = """# top comment
[a]
x = 1        # keep me
y = "s # not a comment"

[a.b]
z = 2

[c]
w = 3
"""


def test_replaces_keys_in_place_and_keeps_comments():
    out = set_table(SAMPLE, ("a",), {"x": 5, "new": [1.5, 2.0]})
    data = tomllib.loads(out)
    assert data["a"]["x"] == 5 and data["a"]["new"] == [1.5, 2.0] and data["a"]["y"] == "s # not a comment"
    assert "x = 5  # keep me" in out and out.startswith("# top comment")
    assert data["a"]["b"]["z"] == 2 and data["c"]["w"] == 3


def test_appends_a_new_table_after_its_siblings():
    out = set_table(SAMPLE, ("a", "q-1"), {"k": True}, comment="made here")
    data = tomllib.loads(out)
    assert data["a"]["q-1"]["k"] is True
    assert out.index("[a.q-1]") < out.index("[c]"), "new sub-table goes next to the other [a.*] tables"
    assert "# made here" in out


def test_quotes_names_that_are_not_bare_keys():
    out = set_table(SAMPLE, ("a", "my cam"), {"k": 1})
    assert tomllib.loads(out)["a"]["my cam"]["k"] == 1


def test_invalid_result_is_refused_and_the_file_is_untouched(tmp_path):
    path = tmp_path / "config.toml"
    shutil.copy(REPO / "config.toml", path)
    before = path.read_text()
    with pytest.raises(ConfigError, match="cameras.sim.fx"):
        write_table(path, ("cameras", "sim"), {"fx": -1.0})
    assert path.read_text() == before
    write_table(path, ("cameras", "sim"), {"fx": 400.0})
    assert load_settings(path).camera("sim").fx == 400.0


from hypothesis import assume, given, settings as hsettings, strategies as st  # noqa: E402

toml_scalars = st.one_of(
    st.integers(min_value=-2**62, max_value=2**62),
    st.floats(allow_nan=False, allow_infinity=False, width=64),
    st.booleans(),
    st.text(alphabet=st.characters(blacklist_categories=("Cs", "Cc")), max_size=20),
)
toml_values = st.one_of(toml_scalars, st.lists(st.floats(allow_nan=False, allow_infinity=False), max_size=6),
                        st.dictionaries(st.from_regex(r"[a-z][a-z0-9_]{0,8}", fullmatch=True), toml_scalars, max_size=3))
keys = st.from_regex(r"[a-z][a-z0-9_-]{0,10}", fullmatch=True)


@hsettings(max_examples=150, deadline=None)
@given(name=st.from_regex(r"[A-Za-z0-9_ -]{1,12}", fullmatch=True), values=st.dictionaries(keys, toml_values, min_size=1, max_size=5))
def test_any_values_round_trip_and_leave_the_rest_alone(name, values):
    assume(name not in ("x", "y"))  # [a.x] cannot exist beside the value a.x; TOML itself forbids it
    out = set_table(SAMPLE, ("a", name), values)
    data = tomllib.loads(out)
    assert {k: data["a"][name][k] for k in values} == values  # an existing table ([a.b]) keeps its other keys
    assert data["a"]["x"] == 1 and data["c"]["w"] == 3
    assert data["a"]["b"]["z"] == values.get("z", 2) if name == "b" else data["a"]["b"]["z"] == 2
    again = set_table(out, ("a", name), values)  # editing an existing table in place is idempotent
    assert tomllib.loads(again) == data
