"""Dataclass configs: field docstrings, validation, TOML files, ``--set`` overrides, hashing.

Every experiment in the workbook is described by a frozen dataclass deriving from
:class:`Config`. A field is documented by the string literal right below it (the CleanRL
``Args`` style); :func:`field_docs` reads those strings so ``--help`` can list them.

Values are type-checked when the config is built (:meth:`Config.__post_init__`), and each
subclass adds its range checks in :meth:`Config.check` via :func:`require`, so a bad value fails
at once with a message that names the field and the valid range.
"""

from __future__ import annotations

import ast
import dataclasses
import hashlib
import inspect
import itertools
import json
import math
import textwrap
import tomllib
import types
import typing
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, ClassVar, Literal, TypeVar, get_args, get_origin

__all__ = [
    "Config",
    "ConfigError",
    "config_hash",
    "field_docs",
    "from_mapping",
    "hash_payload",
    "legacy_field",
    "load_toml",
    "parse_overrides",
    "require",
    "resolve",
]

C = TypeVar("C", bound="Config")


class ConfigError(ValueError):
    """A config value, file or override is invalid; the message names the field."""


def require(ok: bool, field: str, valid: str, value: Any = None) -> None:
    """Raise :class:`ConfigError` naming ``field`` and its valid range unless ``ok``."""
    if not ok:
        raise ConfigError(f"{field}={value!r} is invalid: must be {valid}")


def _type_name(tp: Any) -> str:
    if get_origin(tp) is Literal:
        return "one of " + ", ".join(repr(a) for a in get_args(tp))
    return getattr(tp, "__name__", str(tp).replace("typing.", ""))


def _coerce(name: str, value: Any, tp: Any) -> Any:
    """Check ``value`` against annotation ``tp`` (int -> float allowed); return the value."""
    origin = get_origin(tp)
    if tp is Any:
        return value
    if origin is Literal:
        if value not in get_args(tp):
            raise ConfigError(f"{name}={value!r} is invalid: must be {_type_name(tp)}")
        return value
    if origin in (typing.Union, types.UnionType):
        errors = []
        for arg in get_args(tp):
            if arg is type(None):
                if value is None:
                    return None
                continue
            try:
                return _coerce(name, value, arg)
            except ConfigError as e:
                errors.append(str(e))
        raise ConfigError(f"{name}={value!r} has the wrong type: expected {tp}")
    if origin is dict:
        if not isinstance(value, Mapping):
            raise ConfigError(f"{name}={value!r} has the wrong type: expected a table")
        args = get_args(tp)
        val_tp = args[1] if len(args) == 2 else Any
        return {str(k): _coerce(f"{name}.{k}", v, val_tp) for k, v in value.items()}
    if origin in (list, tuple):
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{name}={value!r} has the wrong type: expected a list")
        args = get_args(tp)
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(args) != len(value):
                raise ConfigError(f"{name}={value!r} must have {len(args)} elements")
            items = [_coerce(f"{name}[{i}]", v, a)
                     for i, (v, a) in enumerate(zip(value, args, strict=True))]
        else:
            item_tp = args[0] if args else Any
            items = [_coerce(f"{name}[{i}]", v, item_tp) for i, v in enumerate(value)]
        return tuple(items) if origin is tuple else items
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{name}={value!r} has the wrong type: expected true or false")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{name}={value!r} has the wrong type: expected an integer")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{name}={value!r} has the wrong type: expected a number")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{name}={value!r} has the wrong type: expected a string")
        return value
    if isinstance(tp, type) and issubclass(tp, Config) and isinstance(value, Mapping):
        return from_mapping(tp, value, prefix=f"{name}.")
    if isinstance(tp, type) and not isinstance(value, tp):
        raise ConfigError(f"{name}={value!r} has the wrong type: expected {_type_name(tp)}")
    return value


@dataclasses.dataclass(frozen=True)
class Config:
    """Base class of every config: type checks on construction, then :meth:`check`."""

    _hash_exclude: ClassVar[tuple[str, ...]] = ()
    """Fields left out of :func:`config_hash` (e.g. worker counts that do not change results)."""

    def __post_init__(self) -> None:
        hints = typing.get_type_hints(type(self))
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            coerced = _coerce(f.name, value, hints[f.name])
            if isinstance(coerced, float) and not math.isfinite(coerced):
                if not getattr(self, "_allow_nonfinite", False):
                    raise ConfigError(f"{f.name}={value!r} is invalid: must be a finite number")
            if coerced is not value:
                object.__setattr__(self, f.name, coerced)
        self.check()

    def check(self) -> None:
        """Range checks of the subclass; raise via :func:`require`."""

    def replace(self: C, **changes: Any) -> C:
        """A copy with ``changes`` applied (validated again)."""
        unknown = set(changes) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise ConfigError(_unknown_message(type(self), sorted(unknown)))
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able dict of the fields (tuples become lists)."""
        return json.loads(json.dumps(dataclasses.asdict(self)))

    def hash(self) -> str:
        """Short stable hash of the resolved config (see :func:`config_hash`)."""
        return config_hash(self)


def _unknown_message(cls: type, names: Iterable[str]) -> str:
    valid = ", ".join(f.name for f in dataclasses.fields(cls))
    return f"unknown field(s) {', '.join(names)} for {cls.__name__}; valid fields: {valid}"


def field_docs(cls: type) -> dict[str, str]:
    """The docstring under each dataclass field, read from the source (inherited ones too)."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if klass is object or not dataclasses.is_dataclass(klass):
            continue
        try:
            source = textwrap.dedent(inspect.getsource(klass))
        except (OSError, TypeError):
            continue
        node = ast.parse(source).body[0]
        assert isinstance(node, ast.ClassDef)  # the source of a class (decorators included)
        body = node.body
        for prev, node in itertools.pairwise(body):
            if (
                isinstance(prev, ast.AnnAssign)
                and isinstance(prev.target, ast.Name)
                and isinstance(node, ast.Expr)
                and isinstance(node.value, ast.Constant)
                and isinstance(node.value.value, str)
            ):
                docs[prev.target.id] = " ".join(node.value.value.split())
    return docs


def describe_fields(cls: type, prefix: str = "") -> str:
    """Help text: one block per field with type, default and docstring (nested configs
    listed with dotted names)."""
    docs = field_docs(cls)
    hints = typing.get_type_hints(cls)
    lines = [] if prefix else [
        f"{cls.__name__} fields (set with --set FIELD=VALUE or in --config FILE.toml):"
    ]
    for f in dataclasses.fields(cls):
        tp = hints[f.name]
        if isinstance(tp, type) and issubclass(tp, Config):
            lines.append(f"  {prefix}{f.name}.* ({tp.__name__}): {docs.get(f.name, '')}")
            lines.append(describe_fields(tp, prefix=f"{prefix}{f.name}."))
            continue
        if f.default is not dataclasses.MISSING:
            default = f.default
        elif f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        else:
            default = "(required)"
        lines.append(f"  {prefix}{f.name} ({_type_name(tp)}, default {default!r})")
        if f.name in docs:
            lines.extend("      " + t for t in textwrap.wrap(docs[f.name], 80))
    return "\n".join(lines)


def from_mapping(cls: type[C], values: Mapping[str, Any], prefix: str = "") -> C:
    """Build ``cls`` from a mapping, rejecting unknown keys with the list of valid ones.

    A field whose type is itself a :class:`Config` takes a nested mapping (a TOML table, or
    dotted ``--set learner.hidden=64`` keys); its missing keys keep their defaults.
    """
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - names)
    if unknown:
        raise ConfigError(_unknown_message(cls, [prefix + u for u in unknown]))
    try:
        return cls(**values)
    except ConfigError as e:
        msg = str(e)
        raise ConfigError(msg if msg.startswith(prefix) else prefix + msg) from None
    except TypeError as e:  # missing required field
        raise ConfigError(f"{cls.__name__}: {e}") from None


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML file; a missing or malformed file is a :class:`ConfigError`."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"config file {p} does not exist")
    try:
        return tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"config file {p} is not valid TOML: {e}") from None


def parse_value(text: str) -> Any:
    """Parse an override value as a TOML value (``3``, ``0.5``, ``true``, ``[64, 64]``,
    ``"x"``); anything that is not valid TOML is taken as a bare string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def parse_overrides(items: Iterable[str]) -> dict[str, Any]:
    """``["a=1", "b.c=x"]`` -> ``{"a": 1, "b": {"c": "x"}}``; a malformed item is a
    ConfigError. Dotted keys address fields of nested configs."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ConfigError(f"override {item!r} is not of the form field=value")
        set_dotted(out, key, parse_value(text.strip()))
    return out


def set_dotted(d: dict[str, Any], key: str, value: Any) -> None:
    """``d["a.b"] = v`` as ``d["a"]["b"] = v`` (creating tables)."""
    *parents, last = key.split(".")
    for p in parents:
        nxt = d.setdefault(p, {})
        if not isinstance(nxt, dict):
            raise ConfigError(f"{key}: {p} is not a table of fields")
        d = nxt
    d[last] = value


def merge(base: Mapping[str, Any], update: Mapping[str, Any]) -> dict[str, Any]:
    """Recursive dict merge: tables merge key by key, other values replace."""
    out = dict(base)
    for k, v in update.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = merge(out[k], v)
        else:
            out[k] = v
    return out


def resolve(
    cls: type[C],
    config_file: str | Path | None = None,
    overrides: Iterable[str] = (),
    base: Mapping[str, Any] | None = None,
) -> C:
    """``base`` < TOML file < ``--set`` overrides, validated into ``cls``."""
    values: dict[str, Any] = dict(base or {})
    if config_file is not None:
        values = merge(values, load_toml(config_file))
    values = merge(values, parse_overrides(overrides))
    return from_mapping(cls, values)


LEGACY = "hash_omit_if"
"""Field-metadata key of :func:`legacy_field`."""


def legacy_field(default: Any, *, legacy: Any) -> Any:
    """A config field added after runs were cached: left out of :func:`config_hash` while its
    value is ``legacy`` (the value that reproduces the behaviour from before the field
    existed), so every committed table keeps matching its configs whatever ``default`` is."""
    return dataclasses.field(default=default, metadata={LEGACY: legacy})


def hash_payload(cfg: Config) -> dict[str, Any]:
    """The fields :func:`config_hash` hashes: all of them, nested configs recursively, except
    ``_hash_exclude`` and :func:`legacy_field` fields at their legacy value."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(cfg):
        if f.name in cfg._hash_exclude:
            continue
        value = getattr(cfg, f.name)
        if LEGACY in f.metadata and value == f.metadata[LEGACY]:
            continue
        out[f.name] = hash_payload(value) if isinstance(value, Config) else value
    return json.loads(json.dumps(out, default=_jsonable))


def _jsonable(value: Any) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return dataclasses.asdict(value)
    raise TypeError(f"{type(value).__name__} is not JSON-serialisable")


def config_hash(cfg: Config, length: int = 12) -> str:
    """SHA-256 of the canonical JSON of the config (class name included), ``length`` hex chars.

    Runs are cached by this hash, so it must not depend on dict order or on fields that do not
    change results (``Config._hash_exclude``), and fields added later must not change the
    hashes of configs that leave them at their legacy value (:func:`legacy_field`).
    """
    blob = json.dumps({"class": type(cfg).__name__, "fields": hash_payload(cfg)},
                      sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:length]
