"""The fused path's numbers are frozen bit for bit: short exploration runs (v0 and v1, ours
and qnet, literal and selected learner) and fused learner steps under every option give the
SHA-256 digests recorded from the code before its speed-ups (``fused_digests.json``,
``fused_digests.py``). Digests are identical only within one CPU family and numerics mode
(docs/reproducibility.md): on a machine with no recorded entry the test skips, naming the
command that prints this machine's digests (record them from the reference code)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from fused_digests import RUNS, STEP_OPTIONS, learner_steps, machine_key, run_digests

REFERENCE = json.loads((Path(__file__).with_name("fused_digests.json")).read_text())


@pytest.fixture(scope="module")
def reference() -> dict:
    key = machine_key()
    if key not in REFERENCE:
        pytest.skip(f"no reference digests for {key!r} (recorded: {sorted(REFERENCE)}); "
                    "print them with `python tests/learner/fused_digests.py` on the "
                    "reference code")
    return REFERENCE[key]


@pytest.mark.parametrize("name", sorted(RUNS))
def test_run_is_bit_identical(name: str, reference: dict) -> None:
    assert run_digests(name) == reference["runs"][name]


@pytest.mark.parametrize("name", sorted(STEP_OPTIONS))
def test_fused_steps_are_bit_identical(name: str, reference: dict) -> None:
    assert learner_steps(STEP_OPTIONS[name]) == reference["steps"][name]


def test_every_case_has_a_reference() -> None:
    for entry in REFERENCE.values():
        assert set(entry["runs"]) == set(RUNS) and set(entry["steps"]) == set(STEP_OPTIONS)
