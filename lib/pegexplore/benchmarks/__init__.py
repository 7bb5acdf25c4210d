"""Benchmark suites of ``pegexplore bench``: each module has ``run(cfg) -> dict``."""
