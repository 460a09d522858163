"""The declarative parameter tables (no ROS): types, ranges, sizes, help and docs text."""

from __future__ import annotations

import math

import pytest

from crawler_ros import dialect, timebase
from crawler_ros.nodes.launcher import early_exit
from crawler_ros.parameters import MAX_ARRAY, ConfigError, Kind, Param, ParamTable
from crawler_ros.tables import TABLES

RATE = Param("rate", Kind.DOUBLE, 100.0, "tick rate", low=1e-3, high=1e6)
EVERY = Param("every", Kind.INTEGER, 1, "k", low=1)
MODE = Param("mode", Kind.STRING, "wall", "clock", choices=("wall", "sim"))
FLAG = Param("flag", Kind.BOOL, False, "a switch")
K = Param("k", Kind.DOUBLE_ARRAY, [1.0], "stiffness", low=0.0, low_open=True)
NAMES = Param("names", Kind.STRING_ARRAY, ["a"], "topics")


@pytest.mark.parametrize("table", TABLES.values(), ids=list(TABLES))
def test_every_default_passes_its_own_table(table: ParamTable) -> None:
    checked = table.check({})
    assert set(checked) == set(table.names())
    text = table.help()
    for p in table:
        assert p.name in text and p.description[:20] in text
        assert f"`{p.name}`" in table.markdown()


@pytest.mark.parametrize(("param", "value", "expected"), [
    (RATE, 100, 100.0),  # ROS users type rate:=100
    (RATE, 2.5, 2.5),
    (EVERY, 3, 3),
    (MODE, "sim", "sim"),
    (FLAG, True, True),
    (K, [1, 2.5], [1.0, 2.5]),
    (K, None, []),  # an empty list in a params file arrives as "not set"
    (NAMES, ("x", "y"), ["x", "y"]),
])
def test_accepted_values(param: Param, value: object, expected: object) -> None:
    got = param.check(value)
    assert got == expected and type(got) is type(expected)


@pytest.mark.parametrize(("param", "value", "words"), [
    (RATE, "abc", ["'rate'", "double", "'abc'", "string"]),
    (RATE, True, ["'rate'", "double", "bool"]),
    (RATE, math.nan, ["'rate'", "finite"]),
    (RATE, 0.0, ["'rate'", ">= 0.001", "got 0"]),
    (RATE, 1e7, ["'rate'", "<= 1e+06"]),
    (EVERY, 2.5, ["'every'", "integer", "2.5", "double"]),
    (EVERY, 0, ["'every'", ">= 1"]),
    (MODE, "lockstep", ["'mode'", "wall, sim", "'lockstep'"]),
    (FLAG, 1, ["'flag'", "bool", "integer"]),
    (K, [1.0, "a"], ["'k[1]'", "number", "'a'"]),
    (K, [1.0, 0.0], ["'k[1]'", "> 0"]),
    (K, 3.0, ["'k'", "list of numbers"]),
    (NAMES, ["a", 3], ["'names'", "list of strings"]),
])
def test_refused_values_say_why_in_one_line(param: Param, value: object,
                                            words: list[str]) -> None:
    with pytest.raises(ConfigError) as e:
        param.check(value)
    text = str(e.value)
    assert "\n" not in text
    for w in words:
        assert w in text, text


def test_sizes_are_bounded_before_anything_is_built() -> None:
    with pytest.raises(ConfigError, match="more than"):
        K.check([1.0] * (MAX_ARRAY + 1))
    with pytest.raises(ConfigError, match="longer than"):
        MODE.check("w" * 10_000)


def test_a_table_refuses_a_name_defined_twice() -> None:
    with pytest.raises(ValueError, match="twice"):
        ParamTable("n", "s", (RATE, RATE))


def test_help_and_stray_arguments(capsys: pytest.CaptureFixture[str]) -> None:
    table = TABLES["crawler_sim"]
    assert early_exit(table, ["--help"]) == 0
    assert "usage: crawler_sim" in capsys.readouterr().out
    assert early_exit(table, ["-h", "--ros-args", "-p", "rate:=5"]) == 0
    capsys.readouterr()
    assert early_exit(table, ["--ros-args", "-p", "x:=--help"]) is None
    assert early_exit(table, ["oops"]) == 2
    err = capsys.readouterr().err
    assert "'oops'" in err and err.count("\n") == 1


@pytest.mark.parametrize("text", [
    "NaN", "[1, 2]", '{"stamp": Infinity, "leg": 1, "from": "0", "to": "+"}',
    '{"stamp": 1.0, "leg": 0, "from": "0", "to": "+"}',
    '{"stamp": 1.0, "leg": 1, "from": "x", "to": "+"}', "{" * 50_000,
    "x" * (dialect.MAX_TEXT + 1),
])
def test_the_dialect_refuses_malformed_events(text: str) -> None:
    with pytest.raises(dialect.DialectError):
        dialect.parse_event(text)


def test_the_dialect_round_trips() -> None:
    e = dialect.parse_event(dialect.event_text(1_500_000_001, 0, "0", "+"))
    assert (e.stamp_ns, e.leg, e.before, e.after, e.reset) == (1_500_000_001, 1, "0", "+",
                                                               False)
    old = dialect.parse_event('{"stamp": 1.5, "leg": 2, "from": "+", "to": "0"}')
    assert old.stamp_ns == 1_500_000_000 and old.leg == 2
    assert dialect.parse_event(dialect.reset_text(7)).reset
    r = dialect.parse_regime(dialect.regime_text("-++", ["leg_1-", "leg_2+"], unique=False))
    assert (r.code, r.faces, r.unique) == ("-++", ("leg_1-", "leg_2+"), False)
    with pytest.raises(dialect.DialectError):
        dialect.parse_regime("=cmd|x")
    assert timebase.split_ns(3_000_000_007) == (3, 7)


def test_the_node_reference_is_generated_from_the_tables() -> None:
    from pathlib import Path

    from crawler_ros.tables import reference_markdown

    doc = Path(__file__).resolve().parents[1] / "docs" / "nodes.md"
    assert doc.read_text(encoding="utf-8") == reference_markdown(), (
        "docs/nodes.md is stale: python -m crawler_ros.tables > docs/nodes.md")
    assert "wall \\| sim \\| lockstep" in reference_markdown()  # cells escaped
