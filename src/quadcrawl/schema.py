"""Schemas written once: frozen dataclasses whose fields carry their unit, bounds, choices and doc string.

A schema class derives from :class:`Schema` and declares every key with :func:`param`::

    @dataclass(frozen=True)
    class Slip(Schema, path="controller.slip"):
        speed_mps: float = param(0.25, unit="m/s", gt=0.0, doc="a stance foot faster than this is slipping")

From those declarations alone come

- the checks of every instance, in ``__post_init__`` (types, finiteness, bounds, choices), so an instance
  built in code is checked like one read from a file; cross-field rules stay small explicit code in the
  class's own ``__post_init__`` (after ``super().__post_init__()``), failing through :meth:`Schema.fail`;
- :func:`from_table`: a TOML table parsed into the class, nested classes as nested tables, lists of tables
  tagged by ``type`` for a union of classes with a ``TYPE`` class attribute;
- :func:`to_dict`: the plain table back (for logs, metrics and round trips);
- :func:`describe`: the rows (key, type, default, unit, bounds, doc) that documentation is generated from.

Every problem is one line naming the full dotted path, what is allowed and the value, e.g.
``controller.slip.speed_mps: must be > 0, got -1``, raised through an *error factory*: an exception class
(``ConfigError`` by default) or any callable that turns that line into an exception (the scenario adds its
source to it).
"""

from __future__ import annotations

import contextvars
import dataclasses
import difflib
import math
import numbers
import types
import typing
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, NoReturn

from quadcrawl.errors import ConfigError

__all__ = [
    "REQUIRED",
    "ErrorFactory",
    "Row",
    "Schema",
    "Spec",
    "describe",
    "describe_value",
    "format_number",
    "from_table",
    "join_path",
    "markdown_table",
    "param",
    "same_as",
    "to_dict",
]

ErrorFactory = Callable[[str], Exception]
"""Turns a one-line message into the exception to raise: an error class, or a callable adding context."""

_META = "quadcrawl.schema"


class _Required:
    def __repr__(self) -> str:
        return "REQUIRED"


REQUIRED: Any = _Required()
"""The default of a key that must be given."""


# --------------------------------------------------------------------------------------------------------
# Declaring fields
# --------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Spec:
    """What a field allows, beyond its type. Bounds apply to each number of a vector or array.

    ``broadcast``: a single number stands for a vector of equal entries; ``ordered``: a pair is a
    ``[min, max]`` range (the bounds apply to its min); ``layout``: what a vector's entries are, for
    messages and docs (``"[t, vx, vy, yaw_rate]"``); ``parse``: a parser ``(value, path, error) -> value``
    that replaces the type's own (for a table another schema validates).
    """

    unit: str | None = None
    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    lt: float | None = None
    choices: tuple[str, ...] | None = None
    doc: str = ""
    broadcast: bool = False
    ordered: bool = False
    layout: str = ""
    parse: Callable[[Any, str, ErrorFactory], Any] | None = None

    def bound_problem(self, value: float) -> str | None:
        """Why ``value`` breaks the bounds, or None."""
        for bound, ok, op in (
            (self.gt, lambda b: value > b, ">"),
            (self.ge, lambda b: value >= b, ">="),
            (self.lt, lambda b: value < b, "<"),
            (self.le, lambda b: value <= b, "<="),
        ):
            if bound is not None and not ok(bound):
                return f"must be {op} {format_number(bound)}, got {format_number(value)}"
        return None

    def bounds_text(self) -> str:
        """The bounds as documentation: ``> 0``, ``[0, 1)``, ``one of: a, b``; empty when there are none."""
        if self.choices is not None:
            return "one of: " + ", ".join(self.choices)
        if self.ordered:
            return f"[min, max] with {self.range_rule()}"
        low = ("[", self.ge) if self.ge is not None else ("(", self.gt) if self.gt is not None else None
        high = ("]", self.le) if self.le is not None else (")", self.lt) if self.lt is not None else None
        if low and high:
            return f"{low[0]}{format_number(low[1])}, {format_number(high[1])}{high[0]}"
        if low:
            return f"{'>=' if low[0] == '[' else '>'} {format_number(low[1])}"
        if high:
            return f"{'<=' if high[0] == ']' else '<'} {format_number(high[1])}"
        return ""

    def range_rule(self) -> str:
        if self.gt is not None:
            return f"{format_number(self.gt)} < min <= max"
        if self.ge is not None:
            return f"{format_number(self.ge)} <= min <= max"
        return "min <= max"


def param(
    default: Any = REQUIRED,
    *,
    unit: str | None = None,
    ge: float | None = None,
    gt: float | None = None,
    le: float | None = None,
    lt: float | None = None,
    choices: Sequence[str] | None = None,
    doc: str = "",
    broadcast: bool = False,
    ordered: bool = False,
    layout: str = "",
    parse: Callable[[Any, str, ErrorFactory], Any] | None = None,
) -> Any:
    """A schema field: ``default`` (:data:`REQUIRED` for none), its unit, bounds (``ge``/``gt`` below,
    ``le``/``lt`` above), allowed ``choices`` of a string, a one-line ``doc``; see :class:`Spec`."""
    allowed = tuple(choices) if choices is not None else None
    spec = Spec(unit, ge, gt, le, lt, allowed, doc, broadcast, ordered, layout, parse)
    return _field(default, spec)


def same_as(cls: type, name: str, **changes: Any) -> Any:
    """A field declared like ``cls``'s field ``name`` (same default, unit, bounds, doc), with ``changes``
    (``default`` or any :class:`Spec` attribute)."""
    f = _schema_fields(cls)[name]
    default = changes.pop("default", f.default)
    return _field(default, dataclasses.replace(f.spec, **changes))


def _field(default: Any, spec: Spec) -> Any:
    metadata = {_META: spec}
    if default is REQUIRED:
        return dataclasses.field(metadata=metadata)
    if getattr(type(default), "__hash__", None) is None:  # an immutable mapping: shared by every instance
        return dataclasses.field(default_factory=lambda: default, metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


# --------------------------------------------------------------------------------------------------------
# The checked base class
# --------------------------------------------------------------------------------------------------------
# While from_table builds an instance, the path and error factory its messages use: (class, path, error).
_WHERE: contextvars.ContextVar[tuple[type, str, ErrorFactory] | None] = contextvars.ContextVar(
    "quadcrawl_schema_where", default=None
)


class Schema:
    """Base of a frozen dataclass declared with :func:`param`: instances check themselves when built.

    Class keywords: ``path``, the dotted path messages name for an instance built in code (default: the
    class name), and ``error``, the error factory (default :class:`~quadcrawl.errors.ConfigError`). An
    instance built by :func:`from_table` names the path and raises the error that call was given.
    """

    _schema_path: ClassVar[str] = ""
    _schema_error: ClassVar[ErrorFactory] = ConfigError

    def __init_subclass__(cls, *, path: str | None = None, error: ErrorFactory | None = None, **kwargs: Any):
        super().__init_subclass__(**kwargs)
        cls._schema_path = cls.__name__ if path is None else path
        if error is not None:
            cls._schema_error = error

    def __post_init__(self) -> None:
        for f in _schema_fields(type(self)).values():
            f.kind.check(getattr(self, f.name), f.name, f.spec, self.fail)

    def fail(self, key: str, problem: str) -> NoReturn:
        """Raise the schema's error for the field ``key`` (relative, e.g. ``x`` or ``size[1]``)."""
        where = _WHERE.get()
        if where is not None and where[0] is type(self):
            _, path, error = where
        else:
            path, error = type(self)._schema_path, type(self)._schema_error
        raise error(f"{join_path(path, key)}: {problem}")


# --------------------------------------------------------------------------------------------------------
# Messages
# --------------------------------------------------------------------------------------------------------
def join_path(path: str, key: str) -> str:
    """``terrain[2]`` + ``x`` -> ``terrain[2].x``; ``x`` + ``[1]`` -> ``x[1]``; an empty path adds nothing."""
    if not path:
        return key
    return f"{path}{key}" if key.startswith("[") else f"{path}.{key}"


def format_number(value: float) -> str:
    """A number as messages and docs show it: ``0``, ``1.5``, ``2e+08``."""
    return f"{value:g}"


def describe_value(value: Any) -> str:
    """What a value is, for messages: ``a boolean (true)``, ``an integer (3)``, ``a table``."""
    if isinstance(value, bool):
        return f"a boolean ({str(value).lower()})"
    if isinstance(value, int):
        return f"an integer ({value})"
    if isinstance(value, float):
        return f"a number ({value!r})"
    if isinstance(value, str):
        return f"a string ({value!r})"
    if isinstance(value, list | tuple):
        return "an array"
    if isinstance(value, Mapping):
        return "a table"
    if value is None:
        return "nothing (None)"
    return f"a {type(value).__name__}"


def _raise(error: ErrorFactory, path: str, problem: str) -> NoReturn:
    raise error(f"{path or '(top level)'}: {problem}")


# --------------------------------------------------------------------------------------------------------
# Kinds of values: parse (from TOML, coercing), check (any instance), describe (docs)
# --------------------------------------------------------------------------------------------------------
Fail = Callable[[str, str], NoReturn]


class _Kind:
    plural = "values"

    def parse(self, value: Any, path: str, spec: Spec, error: ErrorFactory, default: Any) -> Any:
        raise NotImplementedError

    def check(self, value: Any, key: str, spec: Spec, fail: Fail) -> None:
        raise NotImplementedError

    def text(self, spec: Spec) -> str:
        raise NotImplementedError


class _Bool(_Kind):
    plural = "booleans"

    def parse(self, value, path, spec, error, default):
        if not isinstance(value, bool):
            _raise(error, path, f"must be true or false, got {describe_value(value)}")
        return value

    def check(self, value, key, spec, fail):
        if not isinstance(value, bool):
            fail(key, f"must be true or false, got {describe_value(value)}")

    def text(self, spec):
        return "bool"


class _Str(_Kind):
    plural = "strings"

    def parse(self, value, path, spec, error, default):
        if not isinstance(value, str):
            _raise(error, path, f"must be a string, got {describe_value(value)}")
        return value

    def check(self, value, key, spec, fail):
        if not isinstance(value, str):
            fail(key, f"must be a string, got {describe_value(value)}")
        if spec.choices is not None and value not in spec.choices:
            fail(key, f"unknown value {value!r} (allowed: {', '.join(repr(c) for c in spec.choices)})")

    def text(self, spec):
        return "string"


class _Number(_Kind):
    """A float (an integer accepted and made a float) or, with ``integer``, an integer."""

    def __init__(self, integer: bool) -> None:
        self.integer = integer
        self.plural = "integers" if integer else "numbers"
        self.noun = "an integer" if integer else "a number"

    def _type_ok(self, value: Any) -> bool:
        wanted = numbers.Integral if self.integer else numbers.Real
        return isinstance(value, wanted) and not isinstance(value, bool)

    def parse(self, value, path, spec, error, default):
        if not self._type_ok(value):
            _raise(error, path, f"must be {self.noun}, got {describe_value(value)}")
        return int(value) if self.integer else float(value)

    def check(self, value, key, spec, fail):
        if not self._type_ok(value):
            fail(key, f"must be {self.noun}, got {describe_value(value)}")
        if not math.isfinite(value):
            fail(key, f"must be a finite number, got {value!r}")
        problem = spec.bound_problem(value)
        if problem is not None:
            fail(key, problem)

    def text(self, spec):
        return "int" if self.integer else "float"


class _Vector(_Kind):
    """A fixed-length tuple of numbers."""

    def __init__(self, item: _Number, n: int) -> None:
        self.item = item
        self.n = n
        self.plural = f"arrays of {n} {item.plural}"

    def _shape_problem(self, value: Any, spec: Spec) -> str | None:
        if isinstance(value, list | tuple) and len(value) == self.n:
            return None
        got = f"{len(value)} elements" if isinstance(value, list | tuple) else describe_value(value)
        either = f"{self.item.noun} or " if spec.broadcast else ""
        layout = f" {spec.layout}" if spec.layout else ""
        return f"must be {either}an array of {self.n} {self.item.plural}{layout}, got {got}"

    def parse(self, value, path, spec, error, default):
        if spec.broadcast and self.item._type_ok(value):
            return (self.item.parse(value, path, spec, error, None),) * self.n
        problem = self._shape_problem(value, spec)
        if problem is not None:
            _raise(error, path, problem)
        return tuple(self.item.parse(v, f"{path}[{i}]", spec, error, None) for i, v in enumerate(value))

    def check(self, value, key, spec, fail):
        problem = self._shape_problem(value, spec)
        if problem is not None:
            fail(key, problem)
        if not spec.ordered:
            for i, v in enumerate(value):
                self.item.check(v, f"{key}[{i}]", spec, fail)
            return
        unbounded = dataclasses.replace(spec, ge=None, gt=None, le=None, lt=None)
        for i, v in enumerate(value):
            self.item.check(v, f"{key}[{i}]", unbounded, fail)
        lo, hi = value
        shown = f"range [{format_number(lo)}, {format_number(hi)}]"
        if hi < lo:
            fail(key, f"{shown} is upside down (must be [min, max] with {spec.range_rule()})")
        if spec.bound_problem(lo) is not None:
            fail(key, f"{shown} must be [min, max] with {spec.range_rule()}")

    def text(self, spec):
        one = self.item.text(spec)
        if spec.layout:
            return spec.layout
        return f"{one} or [{self.n} x {one}]" if spec.broadcast else f"[{self.n} x {one}]"


class _Optional(_Kind):
    def __init__(self, inner: _Kind) -> None:
        self.inner = inner
        self.plural = inner.plural

    def parse(self, value, path, spec, error, default):
        return None if value is None else self.inner.parse(value, path, spec, error, default)

    def check(self, value, key, spec, fail):
        if value is not None:
            self.inner.check(value, key, spec, fail)

    def text(self, spec):
        return self.inner.text(spec)


class _StrOrTable(_Kind):
    """A string (a name, checked against ``choices``) or a table of a schema class (``str | Cls``)."""

    def __init__(self, table: _Table) -> None:
        self.str, self.table = _Str(), table

    def parse(self, value, path, spec, error, default):
        if isinstance(value, str):
            return value
        if isinstance(value, self.table.cls):
            return value
        if not isinstance(value, Mapping):
            _raise(error, path, f"must be a string or a table, got {describe_value(value)}")
        return self.table.parse(value, path, spec, error, None)

    def check(self, value, key, spec, fail):
        if isinstance(value, str):
            self.str.check(value, key, spec, fail)
        elif not isinstance(value, self.table.cls):
            fail(key, f"must be a string or a {self.table.cls.__name__}, got {describe_value(value)}")

    def text(self, spec):
        return "string or table"


class _Array(_Kind):
    """A tuple of any length, read from a TOML array."""

    def __init__(self, item: _Kind) -> None:
        self.item = item
        self.plural = f"arrays of {item.plural}"

    def parse(self, value, path, spec, error, default):
        if not isinstance(value, list | tuple):
            _raise(error, path, f"must be an array of {self.item.plural}, got {describe_value(value)}")
        return tuple(self.item.parse(v, f"{path}[{i}]", spec, error, None) for i, v in enumerate(value))

    def check(self, value, key, spec, fail):
        if not isinstance(value, list | tuple):
            fail(key, f"must be an array of {self.item.plural}, got {describe_value(value)}")
        for i, v in enumerate(value):
            self.item.check(v, f"{key}[{i}]", spec, fail)

    def text(self, spec):
        return f"array of {self.item.text(spec)}"


class _Table(_Kind):
    """A nested schema class, read from a table; keys it does not give keep the field's default."""

    plural = "tables"

    def __init__(self, cls: type) -> None:
        self.cls = cls

    def parse(self, value, path, spec, error, default):
        return _parse_table(self.cls, value, path, error, default if isinstance(default, self.cls) else None)

    def check(self, value, key, spec, fail):
        if not isinstance(value, self.cls):
            fail(key, f"must be a {self.cls.__name__}, got {describe_value(value)}")

    def text(self, spec):
        return "table"


class _Tagged(_Kind):
    """One of several schema classes, chosen by the table's ``type`` key (each class's ``TYPE``)."""

    plural = "tables"

    def __init__(self, classes: Sequence[type]) -> None:
        self.by_type: dict[str, type] = {c.TYPE: c for c in classes}

    def parse(self, value, path, spec, error, default):
        if not isinstance(value, Mapping):
            _raise(error, path, f"must be a table, got {describe_value(value)}")
        allowed = ", ".join(self.by_type)
        if "type" not in value:
            _raise(error, f"{path}.type", f"required key is missing (one of: {allowed})")
        tag = value["type"]
        if not isinstance(tag, str) or tag not in self.by_type:
            shown = repr(tag) if isinstance(tag, str) else describe_value(tag)
            _raise(error, f"{path}.type", f"unknown type {shown} (allowed: {allowed})")
        return _parse_table(self.by_type[tag], value, path, error, None, tag_key="type")

    def check(self, value, key, spec, fail):
        if not isinstance(value, tuple(self.by_type.values())):
            fail(key, f"must be one of {', '.join(c.__name__ for c in self.by_type.values())}")

    def text(self, spec):
        return "table (by type)"


class _Mapping(_Kind):
    """A free table (``Mapping[str, Any]``), checked by the field's ``parse`` where it has one."""

    plural = "tables"

    def parse(self, value, path, spec, error, default):
        if spec.parse is not None:
            return spec.parse(value, path, error)
        if not isinstance(value, Mapping):
            _raise(error, path, f"must be a table, got {describe_value(value)}")
        return value

    def check(self, value, key, spec, fail):
        if not isinstance(value, Mapping):
            fail(key, f"must be a table, got {describe_value(value)}")

    def text(self, spec):
        return "table"


def _kind_of(hint: Any, owner: type, name: str) -> _Kind:
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if hint is bool:
        return _Bool()
    if hint is str:
        return _Str()
    if hint is int or hint is float:
        return _Number(integer=hint is int)
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return _Array(_kind_of(args[0], owner, name))
        if args and all(a is args[0] for a in args) and args[0] in (int, float):
            return _Vector(_Number(integer=args[0] is int), len(args))
    if origin in (types.UnionType, typing.Union):
        rest = [a for a in args if a is not type(None)]
        if len(rest) == 1:
            return _Optional(_kind_of(rest[0], owner, name))
        if all(
            isinstance(a, type) and issubclass(a, Schema) and isinstance(getattr(a, "TYPE", None), str) for a in rest
        ):
            return _Tagged(rest)
        if len(rest) == 2 and rest[0] is str and isinstance(rest[1], type) and issubclass(rest[1], Schema):
            return _StrOrTable(_Table(rest[1]))
    if isinstance(hint, type) and issubclass(hint, Schema):
        return _Table(hint)
    if origin is Mapping or hint is Mapping:
        return _Mapping()
    raise TypeError(f"{owner.__name__}.{name}: the schema supports no field of type {hint!r}")


@dataclass(frozen=True)
class _Field:
    name: str
    kind: _Kind
    spec: Spec
    default: Any


_FIELDS: dict[type, dict[str, _Field]] = {}


def _schema_fields(cls: type) -> dict[str, _Field]:
    """The keys of a schema class, in declaration order (fields without :func:`param` are not keys)."""
    try:
        return _FIELDS[cls]
    except KeyError:
        pass
    if not (dataclasses.is_dataclass(cls) and issubclass(cls, Schema)):
        raise TypeError(f"{cls!r} is not a schema dataclass")
    hints = typing.get_type_hints(cls)
    out = {}
    for f in dataclasses.fields(cls):
        if _META not in f.metadata:
            continue
        if f.default is not dataclasses.MISSING:
            default = f.default
        elif f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        else:
            default = REQUIRED
        out[f.name] = _Field(f.name, _kind_of(hints[f.name], cls, f.name), f.metadata[_META], default)
    _FIELDS[cls] = out
    return out


# --------------------------------------------------------------------------------------------------------
# Derived functions
# --------------------------------------------------------------------------------------------------------
def from_table(
    cls: type,
    table: Any,
    path: str = "",
    *,
    error: ErrorFactory = ConfigError,
    base: Any = None,
    extra: Mapping[str, Any] | None = None,
) -> Any:
    """Parse ``table`` (as ``tomllib`` reads it) into the schema class ``cls``.

    ``path`` is the table's dotted path in messages (``""`` for a top-level table); ``error`` makes the
    exception; keys the table does not give take ``base``'s values (an instance of ``cls``) or else the
    fields' defaults; ``extra`` passes values of fields that are not keys. Integers are accepted for floats,
    a single number for a vector declared with ``broadcast``, None where the type allows it; unknown keys,
    missing required keys, wrong types and values out of bounds raise.
    """
    return _parse_table(cls, table, path, error, base, extra=extra)


def _parse_table(
    cls: type,
    table: Any,
    path: str,
    error: ErrorFactory,
    base: Any,
    *,
    tag_key: str | None = None,
    extra: Mapping[str, Any] | None = None,
) -> Any:
    if not isinstance(table, Mapping):
        _raise(error, path, f"must be a table, got {describe_value(table)}")
    fields = _schema_fields(cls)
    for key in table:
        if key not in fields and key != tag_key:
            allowed = ([tag_key] if tag_key else []) + list(fields)
            _raise(error, join_path(path, str(key)), _unknown_key(str(key), allowed))
    values: dict[str, Any] = dict(extra or {})
    for f in fields.values():
        where = join_path(path, f.name)
        default = getattr(base, f.name) if base is not None else f.default
        if f.name in table:
            values[f.name] = f.kind.parse(table[f.name], where, f.spec, error, default)
        elif default is REQUIRED:
            _raise(error, where, "required key is missing")
    token = _WHERE.set((cls, path, error))
    try:
        return dataclasses.replace(base, **values) if base is not None else cls(**values)
    finally:
        _WHERE.reset(token)


def _unknown_key(key: str, allowed: Sequence[str]) -> str:
    message = f"unknown key (allowed: {', '.join(allowed)})"
    close = difflib.get_close_matches(key, allowed, n=1)
    return f"{message}; did you mean {close[0]!r}?" if close else message


def to_dict(obj: Any, *, drop_none: bool = False) -> Any:
    """The plain table of a schema instance (nested tables as dicts, tuples as lists, a ``type`` key for
    classes with a ``TYPE``); fields that are not keys are left out, and None values with ``drop_none``."""
    if isinstance(obj, Schema) and dataclasses.is_dataclass(obj):
        out: dict[str, Any] = {}
        tag = getattr(type(obj), "TYPE", None)
        if isinstance(tag, str):
            out["type"] = tag
        for name in _schema_fields(type(obj)):
            value = getattr(obj, name)
            if value is None and drop_none:
                continue
            out[name] = to_dict(value, drop_none=drop_none)
        return out
    if isinstance(obj, Mapping):
        return {k: to_dict(v, drop_none=drop_none) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [to_dict(v, drop_none=drop_none) for v in obj]
    return obj


@dataclass(frozen=True)
class Row:
    """One documented key: dotted ``key``, ``type``, ``default``, ``unit``, ``bounds`` and ``doc`` as text."""

    key: str
    type: str
    default: str
    unit: str
    bounds: str
    doc: str


def _default_text(value: Any) -> str:
    if value is REQUIRED:
        return "required"
    if value is None:
        return "unset"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, int | float):
        return format_number(value)
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_default_text(v) for v in value) + "]"
    if isinstance(value, Mapping):
        return "{}" if not value else "{...}"
    return repr(value)


def describe(cls: type, prefix: str = "", base: Any = None) -> list[Row]:
    """The documentation rows of ``cls``'s keys, nested tables flattened into dotted keys.

    Defaults are ``base``'s values where given (e.g. a nested field's default instance), else the fields'.
    """
    rows = []
    for f in _schema_fields(cls).values():
        key = join_path(prefix, f.name)
        default = getattr(base, f.name) if base is not None else f.default
        if isinstance(f.kind, _Table):
            rows.extend(describe(f.kind.cls, key, default if isinstance(default, f.kind.cls) else None))
            continue
        rows.append(
            Row(key, f.kind.text(f.spec), _default_text(default), f.spec.unit or "", f.spec.bounds_text(), f.spec.doc)
        )
        if isinstance(f.kind, _StrOrTable):  # the table's own keys, as a table's
            rows.extend(describe(f.kind.table.cls, key))
    return rows


def markdown_table(rows: Sequence[Row]) -> str:
    """``rows`` as a Markdown table (key, type, default, unit, allowed, meaning)."""
    lines = ["| key | type | default | unit | allowed | meaning |", "|---|---|---|---|---|---|"]
    for r in rows:
        default = r.default if r.default in ("required", "unset") else f"`{r.default}`"
        cells = (f"`{r.key}`", r.type, default, r.unit, r.bounds, r.doc)
        lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    return "\n".join(lines) + "\n"
