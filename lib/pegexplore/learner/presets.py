"""Learner presets: the paper's literal equations, or each method's configuration
selected by the pre-registered screening study (``docs/learner-health.md``).

The selection lives in ONE committed place, :data:`SELECTION_FILE`
(``lib/pegexplore/selected.toml``, package data), written by
:func:`pegexplore.experiments.screening.write_selection` from the screening's table and
nowhere typed by hand. Per method it holds the selection's label (``healthy`` or
"no healthy configuration"), its mean successes, and ``overrides``: learner fields (without
the ``learner.`` prefix) -> value, empty when the selection is the literal configuration;
``[provenance]`` names the table (and its SHA-256), the profile and the commit it came from.

:func:`resolve_preset` applies a method's overrides to the learner fields left at
:class:`~pegexplore.learner.config.LearnerConfig`'s defaults (a field set explicitly to its default
value cannot be told apart and is overridden too); when nothing changes (no overrides, or every
overridden field set explicitly) the preset resolves to ``literal``, so the config's hash is
the literal one.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import os
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..config import ConfigError
from ..io import atomic_write_text

__all__ = ["SELECTION_FILE", "load_selection", "resolve_preset", "selected_overrides",
           "selection_label", "write_selection_file"]

SELECTION_FILE = Path(__file__).resolve().parent.parent / "selected.toml"
"""The committed selection (package data: ``lib/pegexplore/selected.toml``)."""
SELECTION_ENV = "PEGEXPLORE_SELECTION"
"""Environment variable naming another selection file (read at each load, so sweep worker
processes and subprocesses see the same selection as the process that started them; the tests
point it at an empty one)."""

LITERAL, SELECTED = "literal", "selected"


@functools.lru_cache(maxsize=8)
def _read_selection(path: str, mtime_ns: int) -> dict[str, Any]:
    try:
        data = tomllib.loads(Path(path).read_text())
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"selection file {path} is not valid TOML: {e}") from None
    methods = data.get("methods", {})
    if not isinstance(methods, dict) or not all(
            isinstance(m, dict) and isinstance(m.get("overrides", {}), dict)
            for m in methods.values()):
        raise ConfigError(f"selection file {path}: [methods.<name>] tables with an "
                          "'overrides' table expected")
    return data


def load_selection(path: Path | None = None) -> dict[str, Any]:
    """The selection file's content (``provenance``, ``methods``); ``{}`` when it is absent.
    Read again whenever the file changes. ``$PEGEXPLORE_SELECTION`` overrides the default
    file."""
    p = Path(path) if path is not None else Path(os.environ.get(SELECTION_ENV, SELECTION_FILE))
    if not p.is_file():
        return {}
    return _read_selection(str(p), p.stat().st_mtime_ns)


def selected_overrides(method: str) -> dict[str, Any]:
    """Learner field -> value of ``method``'s selected configuration ({}: the literal one)."""
    return dict(load_selection().get("methods", {}).get(method, {}).get("overrides", {}))


def selection_label(method: str) -> str:
    """``healthy``, "no healthy configuration", or "" when the screening did not cover
    ``method`` (or has not been written)."""
    return str(load_selection().get("methods", {}).get(method, {}).get("selection", ""))


def resolve_preset(method: str, learner: Any, preset: str) -> tuple[Any, str]:
    """``(learner, preset)`` with ``method``'s overrides applied to the fields of ``learner``
    (a LearnerConfig) at their defaults when ``preset == "selected"``; the preset resolves to
    ``"literal"`` when no override is in effect (none, or every overridden field set
    explicitly to another value)."""
    if preset != SELECTED:
        return learner, preset
    overrides = selected_overrides(method)
    names = {f.name: f for f in dataclasses.fields(learner)}
    unknown = sorted(set(overrides) - set(names))
    if unknown:
        raise ConfigError(f"selection file {SELECTION_FILE}: unknown learner field(s) "
                          f"{', '.join(unknown)} for method {method!r}")
    defaults = type(learner)()
    changes = {k: v for k, v in overrides.items()
               if getattr(learner, k) == getattr(defaults, k) and getattr(learner, k) != v}
    out = learner.replace(**changes) if changes else learner
    # "selected" while some override is in effect (also when it was applied before: a
    # config read back from its config.json resolves to itself)
    in_effect = any(getattr(out, k) == v != getattr(defaults, k) for k, v in overrides.items())
    return out, SELECTED if in_effect else LITERAL


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            return "nan"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    raise TypeError(f"cannot write {v!r} to the selection file")


def _table(name: str, values: Mapping[str, Any]) -> str:
    lines = [f"[{name}]"]
    lines += [f"{json.dumps(k)} = {_toml_value(v)}" for k, v in values.items()]
    return "\n".join(lines) + "\n"


def write_selection_file(provenance: Mapping[str, Any],
                         methods: Mapping[str, Mapping[str, Any]],
                         path: Path | None = None, header: str = "") -> Path:
    """Write the selection file atomically: ``[provenance]``, then per method its scalar
    entries under ``[methods.<name>]`` and its ``overrides`` under
    ``[methods.<name>.overrides]``. Read back and checked before it replaces the old one."""
    p = Path(path) if path is not None else SELECTION_FILE
    parts = [header, _table("provenance", provenance)]
    for m, entry in methods.items():
        scalars = {k: v for k, v in entry.items() if k != "overrides"}
        parts.append(_table(f"methods.{json.dumps(m)}", scalars))
        parts.append(_table(f"methods.{json.dumps(m)}.overrides", entry.get("overrides", {})))
    text = "\n".join(s for s in parts if s)
    tomllib.loads(text)  # what is written must read back
    atomic_write_text(p, text)
    return p
