"""Shared set-up. One hypothesis profile for every property test (deterministic, no example
database, no deadline: the shared 2-core machine makes timings noisy). Every test runs
against an empty learner selection (no overrides, so ``learner_preset="selected"`` resolves
to the literal learner) unless it plants its own with ``plant_selection``; the committed
``lib/pegexplore/selected.toml`` changes when the screening is written, and the tests must
not depend on it."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, settings

from pegexplore.learner import presets

settings.register_profile("pegexplore", max_examples=25, deadline=None, derandomize=True,
                          database=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("pegexplore")


@pytest.fixture(autouse=True, scope="session")
def _empty_selection(tmp_path_factory: pytest.TempPathFactory):
    """Session-wide (module- and session-scoped fixtures that run sweeps see it too), and in
    the environment (sweep workers and subprocesses read ``$PEGEXPLORE_SELECTION``)."""
    path = tmp_path_factory.mktemp("selection") / "selected.toml"
    presets.write_selection_file({"table": ""}, {}, path)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(presets, "SELECTION_FILE", path)
        mp.setenv(presets.SELECTION_ENV, str(path))
        yield path


@pytest.fixture
def plant_selection(tmp_path: Path, monkeypatch: pytest.MonkeyPatch
                    ) -> Callable[[dict[str, dict[str, Any]]], Path]:
    """``plant_selection({"ours": {"advantage_output": "neg_softplus", ...}})`` makes these
    the selected overrides (label ``healthy``) for the rest of the test."""

    def plant(overrides: dict[str, dict[str, Any]],
              labels: dict[str, str] | None = None) -> Path:
        entries = {m: {"selection": (labels or {}).get(m, "healthy"), "overrides": o}
                   for m, o in overrides.items()}
        path = presets.write_selection_file({"table": "planted"}, entries,
                                            tmp_path / "planted_selected.toml")
        monkeypatch.setattr(presets, "SELECTION_FILE", path)
        monkeypatch.setenv(presets.SELECTION_ENV, str(path))
        return path

    return plant


@pytest.fixture(autouse=True)
def _close_figures():
    """Close the figures a test drew (pyplot keeps every figure open until closed; a long
    run of plotting tests otherwise warns about more than 20 open figures)."""
    yield
    import matplotlib.pyplot as plt

    plt.close("all")
