"""Learner presets: the paper's literal equations, or each method's configuration
selected by the pre-registered screening study (``docs/learner-health.md``).

The selection lives in ONE committed place, :data:`SELECTION_FILE`
(``lib/pegexplore/selected.toml``, package data), written by
:func:`pegexplore.experiments.screening.write_selection` from the screening's table and
nowhere typed by hand. Per method it holds the selection's label (``healthy`` or
"no healthy configuration"), its mean successes, and ``overrides``: learner fields (without
the ``learner.`` prefix) -> value, empty when the selection is the literal configuration;
``[provenance]`` names the table (and its SHA-256), the profile and the commit it came from.

Per simulator version (``ExplorationConfig.env_version``): the screening on the v1 tasks
writes :data:`SELECTION_V1_FILE` (``selected_v1.toml``); until that file exists, v1 uses the
v0 selection (:func:`selection_path`), so the v1 runs made under it keep their config hashes.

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

__all__ = ["SELECTION_FILE", "SELECTION_V1_FILE", "load_selection", "resolve_preset",
           "selected_overrides", "selection_label", "selection_path", "write_selection_file"]

SELECTION_FILE = Path(__file__).resolve().parent.parent / "selected.toml"
"""The committed selection (package data: ``lib/pegexplore/selected.toml``)."""
SELECTION_ENV = "PEGEXPLORE_SELECTION"
"""Environment variable naming another selection file (read at each load, so sweep worker
processes and subprocesses see the same selection as the process that started them; the tests
point it at an empty one). It names the selection of every simulator version, unless
:data:`SELECTION_V1_ENV` names v1's."""
SELECTION_V1_FILE = SELECTION_FILE.with_name("selected_v1.toml")
"""The selection of the screening on the v1 tasks (``lib/pegexplore/selected_v1.toml``), in
effect for ``env_version="v1"`` once it exists."""
SELECTION_V1_ENV = "PEGEXPLORE_SELECTION_V1"
"""Environment variable naming another v1 selection file (as :data:`SELECTION_ENV`; a name
that is not a file falls back to the v0 selection, as a missing :data:`SELECTION_V1_FILE`)."""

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


def selection_path(version: str = "v0") -> Path:
    """The selection file in effect for the tasks' simulator ``version``: v0 (and any other
    version) reads ``$PEGEXPLORE_SELECTION`` or :data:`SELECTION_FILE`; v1 reads
    ``$PEGEXPLORE_SELECTION_V1``, else (with ``$PEGEXPLORE_SELECTION`` set) v0's, else
    :data:`SELECTION_V1_FILE`, and v0's wherever that file does not exist (the v1 screening
    not written yet). Every process resolves it alike (files and environment only)."""
    v0 = Path(os.environ.get(SELECTION_ENV, SELECTION_FILE))
    if version != "v1":
        return v0
    if SELECTION_V1_ENV in os.environ:
        own = Path(os.environ[SELECTION_V1_ENV])
    elif SELECTION_ENV in os.environ:
        return v0  # an override of every version's selection
    else:
        own = SELECTION_V1_FILE
    return own if own.is_file() else v0


def load_selection(path: Path | None = None, version: str = "v0") -> dict[str, Any]:
    """The selection file's content (``provenance``, ``methods``); ``{}`` when it is absent.
    Read again whenever the file changes. Without ``path``: the file of ``version``
    (:func:`selection_path`)."""
    p = Path(path) if path is not None else selection_path(version)
    if not p.is_file():
        return {}
    return _read_selection(str(p), p.stat().st_mtime_ns)


def selected_overrides(method: str, version: str = "v0") -> dict[str, Any]:
    """Learner field -> value of ``method``'s selected configuration on the ``version`` tasks
    ({}: the literal one)."""
    methods = load_selection(version=version).get("methods", {})
    return dict(methods.get(method, {}).get("overrides", {}))


def selection_label(method: str, version: str = "v0") -> str:
    """``healthy``, "no healthy configuration", or "" when the screening in effect for
    ``version`` did not cover ``method`` (or has not been written)."""
    methods = load_selection(version=version).get("methods", {})
    return str(methods.get(method, {}).get("selection", ""))


def resolve_preset(method: str, learner: Any, preset: str,
                   version: str = "v0") -> tuple[Any, str]:
    """``(learner, preset)`` with ``method``'s overrides on the ``version`` tasks applied to
    the fields of ``learner`` (a LearnerConfig) at their defaults when ``preset ==
    "selected"``; the preset resolves to ``"literal"`` when no override is in effect (none, or
    every overridden field set explicitly to another value)."""
    if preset != SELECTED:
        return learner, preset
    overrides = selected_overrides(method, version)
    names = {f.name: f for f in dataclasses.fields(learner)}
    unknown = sorted(set(overrides) - set(names))
    if unknown:
        raise ConfigError(f"selection file {selection_path(version)}: unknown learner "
                          f"field(s) {', '.join(unknown)} for method {method!r}")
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
