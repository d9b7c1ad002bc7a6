"""The generic schema layer: parsing, checks of instances built in code, tagged unions, to_dict, describe."""

from __future__ import annotations

import types
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import pytest

from quadcrawl.errors import ConfigError, ScenarioError
from quadcrawl.schema import REQUIRED, Schema, describe, from_table, markdown_table, param, same_as, to_dict


@dataclass(frozen=True)
class Inner(Schema, path="outer.inner"):
    gain: float = param(2.0, unit="1/s", gt=0.0, doc="a gain")
    count: int = param(3, ge=1)


@dataclass(frozen=True)
class Dot(Schema):
    TYPE: ClassVar[str] = "dot"
    x: float = param()
    label: str = param("a", choices=("a", "b"))


@dataclass(frozen=True)
class Bar(Schema):
    TYPE: ClassVar[str] = "bar"
    x: float = param()
    span: tuple[float, float] = param((0.1, 0.2), unit="m", gt=0.0, ordered=True)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.x > 10.0:
            self.fail("x", f"must not exceed 10 for a bar, got {self.x:g}")


@dataclass(frozen=True)
class Outer(Schema, path="outer"):
    name: str = param(doc="required")
    rate: float = param(0.5, ge=0.0, lt=1.0)
    vec: tuple[float, float, float] = param((0.0, 0.0, 0.0), broadcast=True, ge=-1.0, le=1.0)
    pair: tuple[float, float] = param((1.0, 2.0))
    maybe: float | None = param(None, gt=0.0)
    flag: bool = param(False)
    inner: Inner = param(Inner(gain=5.0))
    rows: tuple[tuple[float, float], ...] = param(())
    items: tuple[Dot | Bar, ...] = param(())
    free: Mapping[str, Any] = param(types.MappingProxyType({}))
    copy_of_gain: float = same_as(Inner, "gain", default=4.0)


def parse(table: Any, path: str = "outer") -> Outer:
    return from_table(Outer, table, path)


def error_of(table: Any) -> str:
    with pytest.raises(ConfigError) as info:
        parse(table)
    return str(info.value)


def test_parse_coerces_and_nests() -> None:
    o = parse({"name": "n", "rate": 0, "vec": 1, "pair": [3, 4], "maybe": 2, "inner": {"count": 4}})
    assert o.rate == 0.0 and isinstance(o.rate, float)
    assert o.vec == (1.0, 1.0, 1.0) and o.pair == (3.0, 4.0) and o.maybe == 2.0
    assert o.inner == Inner(gain=5.0, count=4)  # keys not given keep the field's default instance's values
    assert parse({"name": "n", "maybe": None}).maybe is None
    assert o.copy_of_gain == 4.0


def test_tagged_items_and_rows() -> None:
    o = parse({"name": "n", "items": [{"type": "dot", "x": 1}, {"type": "bar", "x": 2, "span": [1, 2]}]})
    assert o.items == (Dot(x=1.0), Bar(x=2.0, span=(1.0, 2.0)))
    assert parse({"name": "n", "rows": [[0, 1], [2, 3]]}).rows == ((0.0, 1.0), (2.0, 3.0))


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ([], "outer: must be a table, got an array"),
        ({}, "outer.name: required key is missing"),
        ({"name": "n", "rat": 1}, "outer.rat: unknown key (allowed: name, rate, vec, "),
        ({"name": "n", "rat": 1}, "; did you mean 'rate'?"),
        ({"name": 3}, "outer.name: must be a string, got an integer (3)"),
        ({"name": "n", "rate": True}, "outer.rate: must be a number, got a boolean (true)"),
        ({"name": "n", "rate": 1.0}, "outer.rate: must be < 1, got 1"),
        ({"name": "n", "rate": -0.5}, "outer.rate: must be >= 0, got -0.5"),
        ({"name": "n", "vec": [0, 2, 0]}, "outer.vec[1]: must be <= 1, got 2"),
        ({"name": "n", "vec": [0, 0]}, "outer.vec: must be a number or an array of 3 numbers, got 2 elements"),
        ({"name": "n", "pair": 1}, "outer.pair: must be an array of 2 numbers, got an integer (1)"),
        ({"name": "n", "maybe": 0}, "outer.maybe: must be > 0, got 0"),
        ({"name": "n", "flag": 1}, "outer.flag: must be true or false, got an integer (1)"),
        ({"name": "n", "inner": {"count": 1.0}}, "outer.inner.count: must be an integer, got a number (1.0)"),
        ({"name": "n", "inner": {"gain": 0}}, "outer.inner.gain: must be > 0, got 0"),
        ({"name": "n", "inner": 1}, "outer.inner: must be a table, got an integer (1)"),
        ({"name": "n", "rows": [[0, 1, 2]]}, "outer.rows[0]: must be an array of 2 numbers, got 3 elements"),
        ({"name": "n", "rows": {}}, "outer.rows: must be an array of arrays of 2 numbers, got a table"),
        ({"name": "n", "items": [3]}, "outer.items[0]: must be a table, got an integer (3)"),
        ({"name": "n", "items": [{}]}, "outer.items[0].type: required key is missing (one of: dot, bar)"),
        ({"name": "n", "items": [{"type": "box"}]}, "outer.items[0].type: unknown type 'box' (allowed: dot, bar)"),
        ({"name": "n", "items": [{"type": 1}]}, "outer.items[0].type: unknown type an integer (1) (allowed: "),
        ({"name": "n", "items": [{"type": "dot"}]}, "outer.items[0].x: required key is missing"),
        (
            {"name": "n", "items": [{"type": "dot", "x": 0, "y": 1}]},
            "outer.items[0].y: unknown key (allowed: type, x, label)",
        ),
        (
            {"name": "n", "items": [{"type": "dot", "x": 0, "label": "c"}]},
            "outer.items[0].label: unknown value 'c' (allowed: 'a', 'b')",
        ),
        ({"name": "n", "items": [{"type": "bar", "x": 11}]}, "outer.items[0].x: must not exceed 10 for a bar, got 11"),
        (
            {"name": "n", "items": [{"type": "bar", "x": 0, "span": [2, 1]}]},
            "outer.items[0].span: range [2, 1] is upside down (must be [min, max] with 0 < min <= max)",
        ),
        (
            {"name": "n", "items": [{"type": "bar", "x": 0, "span": [0, 1]}]},
            "outer.items[0].span: range [0, 1] must be [min, max] with 0 < min <= max",
        ),
        ({"name": "n", "free": 1}, "outer.free: must be a table, got an integer (1)"),
        ({"name": "n", "rate": float("inf")}, "outer.rate: must be a finite number, got inf"),
    ],
)
def test_messages_name_the_path_the_rule_and_the_value(table: Any, message: str) -> None:
    assert message in error_of(table)


def test_top_level_path_and_error_factory() -> None:
    with pytest.raises(ScenarioError, match=r"^scenario 'f': \(top level\): must be a table"):
        from_table(Outer, 3, "", error=lambda m: ScenarioError(f"scenario 'f': {m}"))
    with pytest.raises(ScenarioError, match=r"^scenario 'f': items\[0\]\.x: must not exceed 10"):
        from_table(
            Outer,
            {"name": "n", "items": [{"type": "bar", "x": 11}]},
            error=lambda m: ScenarioError(f"scenario 'f': {m}"),
        )


def test_instances_built_in_code_are_checked_with_the_class_path() -> None:
    with pytest.raises(ConfigError, match=r"^outer\.inner\.gain: must be > 0, got -1$"):
        Inner(gain=-1.0)
    with pytest.raises(ConfigError, match=r"^outer\.inner\.count: must be an integer, got a number \(1\.5\)$"):
        Inner(count=1.5)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=r"^Bar\.x: must not exceed 10"):
        Bar(x=11.0)
    with pytest.raises(ConfigError, match=r"^outer\.inner: must be a Inner"):
        Outer(name="n", inner={"gain": 1.0})  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=r"^outer\.items\[0\]: must be one of Dot, Bar"):
        Outer(name="n", items=(Inner(),))  # type: ignore[arg-type]


def test_to_dict_round_trips() -> None:
    o = parse({"name": "n", "items": [{"type": "bar", "x": 2}], "free": {"a": {"b": 1}}, "rows": [[1, 2]]})
    d = to_dict(o, drop_none=True)
    assert d["items"] == [{"type": "bar", "x": 2.0, "span": [0.1, 0.2]}] and "maybe" not in d
    assert d["inner"] == {"gain": 5.0, "count": 3} and d["free"] == {"a": {"b": 1}} and d["rows"] == [[1.0, 2.0]]
    assert parse(d) == o
    assert to_dict(o)["maybe"] is None


def test_describe_flattens_nested_tables_with_their_default_instance() -> None:
    rows = {r.key: r for r in describe(Outer, "outer")}
    assert rows["outer.name"].default == "required"
    assert rows["outer.rate"].bounds == "[0, 1)" and rows["outer.vec"].bounds == "[-1, 1]"
    assert rows["outer.vec"].type == "float or [3 x float]" and rows["outer.pair"].type == "[2 x float]"
    assert rows["outer.maybe"].default == "unset" and rows["outer.maybe"].bounds == "> 0"
    assert rows["outer.inner.gain"].default == "5" and rows["outer.inner.gain"].unit == "1/s"
    assert rows["outer.inner.gain"].doc == "a gain" and rows["outer.inner.count"].bounds == ">= 1"
    assert rows["outer.items"].type == "array of table (by type)"
    assert rows["outer.copy_of_gain"].bounds == "> 0" and rows["outer.copy_of_gain"].default == "4"
    assert describe(Bar)[1].bounds == "[min, max] with 0 < min <= max"
    assert describe(Dot)[1].bounds == "one of: a, b"
    table = markdown_table(describe(Inner))
    assert table.splitlines()[2] == "| `gain` | float | `2` | 1/s | > 0 | a gain |"
    assert REQUIRED is not None


def test_a_field_of_an_unsupported_type_is_a_programming_error() -> None:
    @dataclass(frozen=True)
    class Odd(Schema):
        value: set = param(frozenset())

    with pytest.raises(TypeError, match=r"Odd\.value: the schema supports no field of type"):
        Odd()
