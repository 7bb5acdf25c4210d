"""SHA-256 digests of everything short exploration runs and fused learner steps produce, for
the bit-identity test of the fused path (``test_fused_bit_identity.py``); run as a script it
prints them as JSON (``PYTHONPATH=lib python tests/learner/fused_digests.py``).

A run's digest covers every array of ``transitions.npz`` and ``waypoints.npz`` (dtype, shape,
bytes), ``episodes.csv`` and ``health.csv`` (bytes), and the learner after the run: online
and target parameter vectors, Adam's moments, step counts and every generator's state.
``timings.csv`` and the run's wall times are left out (they are measured, not computed).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import sys
import tempfile
from collections.abc import Iterator
from typing import Any

import numpy as np
import torch

from pegexplore import numerics
from pegexplore.exploration import runner
from pegexplore.exploration.config import ExplorationConfig
from pegexplore.io import load_npz
from pegexplore.learner.agent import Learner
from pegexplore.learner.config import LearnerConfig

SELECTED = dict(advantage_output="neg_softplus", tau=0.01, batch_size=2)
"""The selected learner of ``ours`` (``lib/pegexplore/selected.toml``), spelled out so the
digests do not depend on the committed selection."""

RUNS: dict[str, dict[str, Any]] = {
    f"{version}-{method}-{preset}": dict(
        task="A", method=method, env_version=version, episodes=12, episode_steps=25,
        random_episodes=1, health_every=4, learner_preset="literal",
        learner=dict(update_impl="fused", **(SELECTED if preset == "selected" else {})))
    for version in ("v0", "v1") for method in ("ours", "qnet")
    for preset in ("literal", "selected")
}
"""Short runs: both simulators, both networks, the literal and the selected learner; 12
episodes, so every memory of the 10 heads holds data by the last ones (v0's
``all_memories`` steps only then; v1 resolves ``update_start`` to ``per_head``: the masked
step first, the full one at the end)."""

STEP_OPTIONS: dict[str, dict[str, Any]] = {
    "default": {}, "q": dict(network="q"), "softplus": dict(advantage_output="neg_softplus"),
    "leaky": dict(advantage_output="neg_leaky_relu", advantage_bias_init=0.0),
    "greedy": dict(value_target="greedy"), "huber": dict(loss="huber", huber_delta=0.2),
    "q-huber": dict(network="q", loss="huber", huber_delta=0.2), "sgd": dict(optimiser="sgd"),
    "no-target": dict(target_network="none"), "batch8": dict(batch_size=8),
    "same-bhat": dict(bhat="same"), "per-head": dict(update_start="per_head"),
}
"""Learner options of the fused step, each through :func:`learner_steps`."""


def _sha(*parts: bytes) -> str:
    h = hashlib.sha256()
    for p in parts:
        h.update(len(p).to_bytes(8, "little"))
        h.update(p)
    return h.hexdigest()


def array_digest(a: np.ndarray) -> str:
    """Dtype, shape and bytes of ``a``."""
    a = np.ascontiguousarray(a)
    return _sha(str(a.dtype).encode(), str(a.shape).encode(), a.tobytes())


def learner_digest(learner: Learner) -> str:
    """Parameters, target, optimiser state, step counts and generator states of ``learner``."""
    parts = [array_digest(t.detach().numpy()) for t in (
        learner.flat, learner.target_flat, learner.optim.exp_avg, learner.optim.exp_avg_sq)]
    parts += [array_digest(learner.head_updates), array_digest(learner.optim.group_steps),
              str(learner.n_updates), str(learner.optim.steps)]
    parts += [json.dumps(g.bit_generator.state, sort_keys=True, default=str)
              for g in (learner.batch_rng, learner.memory_rng)]
    parts += [array_digest(g.get_state().numpy())
              for g in (learner.target_gen, learner.act_gen, learner.plan_gen)]
    return _sha(*(p.encode() for p in parts))


@contextlib.contextmanager
def _recording(made: list[Any]) -> Iterator[None]:
    """``runner.Explorer`` replaced by a subclass that keeps each instance in ``made``."""
    original = runner.Explorer

    class Recording(original):  # type: ignore[misc, valid-type]
        def __init__(self, cfg: ExplorationConfig):
            super().__init__(cfg)
            made.append(self)

    runner.Explorer = Recording  # type: ignore[misc]
    try:
        yield
    finally:
        runner.Explorer = original  # type: ignore[misc]


def run_digests(name: str) -> dict[str, str]:
    """Per-file digests of run ``RUNS[name]`` (module docstring), and ``learner``."""
    cfg = ExplorationConfig(**{k: v for k, v in RUNS[name].items() if k != "learner"},
                            learner=LearnerConfig(**RUNS[name]["learner"]))
    made: list[Any] = []
    with tempfile.TemporaryDirectory() as tmp, _recording(made):
        result = runner.run_exploration(cfg, tmp)
        assert result.path is not None
        out = {f: _sha(*(array_digest(v).encode() for _, v in sorted(load_npz(
            result.path / f).items()))) for f in ("transitions.npz", "waypoints.npz")}
        for f in ("episodes.csv", "health.csv"):
            out[f] = _sha((result.path / f).read_bytes())
    out["learner"] = learner_digest(made[0].learner)
    return out


def learner_steps(options: dict[str, Any], steps: int = 120) -> str:
    """The learner's digest after ``steps`` fused updates on random transitions (with an
    ``act`` and a ``max_ucb`` on a fixed candidate set after each) with ``options``; the
    actions and scores enter the digest."""
    with _one_thread():
        return _learner_steps(LearnerConfig(update_impl="fused", **options), steps)


@contextlib.contextmanager
def _one_thread() -> Iterator[None]:
    """One torch thread, as runs use (restored afterwards)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(threads)


def _learner_steps(cfg: LearnerConfig, steps: int) -> str:
    learner = Learner(cfg, 3, 3, 0)
    rng = np.random.default_rng(1)
    cands = rng.uniform(-1, 1, (50, 3))
    seen: list[str] = []
    for _ in range(cfg.n_heads + 2):
        learner.begin_episode()
        for t in range(steps // (cfg.n_heads + 2) + 3):
            learner.observe(rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3),
                            float(rng.uniform(-2, 1)), rng.uniform(-1, 1, 3), t % 5 == 4)
            stats = learner.update()
            if stats:
                seen.append(json.dumps(stats, sort_keys=True))
                seen.append(array_digest(learner.act(rng.uniform(-1, 1, 3))))
                seen.append(array_digest(learner.max_ucb(rng.uniform(-1, 1, (5, 3)), cands)))
    return _sha(learner_digest(learner).encode(), *(s.encode() for s in seen))


def machine_key() -> str:
    """Which reference digests apply here: numerics mode, torch's CPU capability, CPU model
    (digests are identical only within one CPU family, docs/reproducibility.md)."""
    p = numerics.provenance()
    return f"{p['numerics']}/{p['torch_cpu_capability']}/{p['cpu_model']}"


def all_digests() -> dict[str, Any]:
    """Every run's and every option's digests."""
    return {"runs": {name: run_digests(name) for name in RUNS},
            "steps": {name: learner_steps(opt) for name, opt in STEP_OPTIONS.items()}}


if __name__ == "__main__":
    json.dump({machine_key(): all_digests()}, sys.stdout, indent=1, sort_keys=True)
    print()
