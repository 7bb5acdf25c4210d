"""The simulator benchmark (``pegexplore bench --set suite=env``) runs and measures what it says:
its bare replay performs exactly the substeps of the measured steps. No timing is asserted."""

from __future__ import annotations

from pegexplore.benchmarks import BenchConfig
from pegexplore.benchmarks import env as env_bench


def test_env_benchmark_reports_every_task_and_replays_exactly():
    out = env_bench.run(BenchConfig(suite="env", quick=True))
    for task in env_bench.TASKS:
        assert out[f"{task}.replay_exact"] is True
        assert out[f"{task}.steps_per_s"] > 0 and out[f"{task}.step_to_space_ratio"] > 0
        assert out[f"{task}.substeps_per_step"] >= 10  # at least two rest-check windows
    assert out["A.ratio_method"] == "replay" and out["robot.ratio_method"] == "timed-substeps"


def test_run_bench_adds_the_commit_and_settings_after_the_suites(monkeypatch):
    """``run_bench`` ends with the metadata (the workbook's commit, ``quick``); a stub suite
    stands in for the measurements."""
    import types

    import pegexplore.benchmarks as bench

    stub = types.SimpleNamespace(run=lambda cfg: {"x": 1})
    monkeypatch.setattr(bench.importlib, "import_module", lambda name: stub)
    out = bench.run_bench(BenchConfig(suite="env", quick=True))
    assert out["env.x"] == 1 and out["meta.quick"] is True
    assert isinstance(out["meta.commit"], str) and out["meta.commit"]
