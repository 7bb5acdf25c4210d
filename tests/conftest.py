"""Shared pytest set-up: one hypothesis profile for every property test (deterministic, no
example database, no deadline: the shared 2-core machine makes timings noisy)."""

from __future__ import annotations

from hypothesis import HealthCheck, settings

settings.register_profile("pegexplore", max_examples=25, deadline=None, derandomize=True,
                          database=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("pegexplore")
