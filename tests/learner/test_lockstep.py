"""Seeds in lockstep (:mod:`pegexplore.learner.lockstep`): the stacked learners' step is the
fused step per run, and a run's numbers do not depend on which runs share its stack."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
import torch
from test_fused_update import filled as fused_filled

from pegexplore.benchmarks.lockstep_profile import figures_config
from pegexplore.learner.agent import Learner
from pegexplore.learner.config import LearnerConfig
from pegexplore.learner.lockstep import MIN_STACK, StackedLearners

S = A = 3
SMALL: dict[str, Any] = dict(n_heads=4, hidden=16, batch_size=2, n_samples=20, act_samples=20,
             update_impl="fused")


@pytest.fixture(autouse=True)
def one_thread():
    torch.set_num_threads(1)


def filled(cfg: LearnerConfig, seed: int) -> Learner:
    """A learner whose memories each got an episode of random transitions of its own."""
    return fused_filled(cfg, seed, data_seed=seed + 1, steps=20)


def flat(module: torch.nn.Module) -> torch.Tensor:
    return torch.cat([p.detach().reshape(-1) for p in module.parameters()]).clone()


def run_stack(cfg: LearnerConfig, seeds: list[int], steps: int = 12):
    """Seed ``seeds[0]``'s weights, target and actions after ``steps`` lockstep ticks; it
    idles for the first 3 ticks, the companions on every 4th tick (runs start at different
    ticks in an exploration run)."""
    stk = StackedLearners([filled(cfg, s) for s in seeds])
    states = np.random.default_rng(9).uniform(-1, 1, (steps, S)).astype(np.float32)
    acts = []
    for t in range(steps):
        stk.update(np.array([t >= 3] + [t % 4 != 1] * (len(seeds) - 1)))
        acts.append(stk.act(np.repeat(states[t:t + 1], len(seeds), 0),
                            np.ones(len(seeds), bool))[0])
    ln = stk.learners[0]
    return flat(ln.net), flat(ln.target), np.array(acts), ln.n_updates


@pytest.mark.parametrize("shapes", ["small", "figures"])
def test_a_run_does_not_depend_on_its_companions(shapes: str) -> None:
    cfg = LearnerConfig(**SMALL) if shapes == "small" else figures_config()
    alone = run_stack(cfg, [0])
    for seeds in ([0, 1, 2], [0, 3]):
        other = run_stack(cfg, seeds)
        assert torch.equal(alone[0], other[0]), seeds
        assert torch.equal(alone[1], other[1]), seeds
        assert np.array_equal(alone[2], other[2]), seeds
        assert alone[3] == other[3] == 9


@pytest.mark.parametrize("change", [{}, dict(network="q"), dict(optimiser="sgd"),
                                    dict(target_network="none"), dict(loss="huber"),
                                    dict(value_target="greedy"),
                                    dict(advantage_output="neg_softplus")])
def test_stacked_step_is_the_fused_step_per_run(change: dict) -> None:
    cfg = LearnerConfig(**{**SMALL, **change})
    seeds = [0, 1, 2]
    separate = [filled(cfg, s) for s in seeds]
    stk = StackedLearners([filled(cfg, s) for s in seeds])
    states = np.random.default_rng(4).uniform(-1, 1, (len(seeds), S)).astype(np.float32)
    first = stk.act(states, np.ones(len(seeds), bool))
    for r, ln in enumerate(separate):  # same generators, same weights: the same argmax
        np.testing.assert_array_equal(first[r], ln.act(states[r]))
    start = [(flat(ln.net), flat(ln.target)) for ln in separate]
    for _ in range(8):
        for ln in separate:
            ln.update()
        stk.update(np.ones(len(seeds), bool))
    for ln, st, (p0, t0) in zip(separate, stk.learners, start, strict=False):
        assert st.n_updates == ln.n_updates == 8
        assert st.batch_rng.bit_generator.state == ln.batch_rng.bit_generator.state
        for mine, ref, x0 in ((st.net, ln.net, p0), (st.target, ln.target, t0)):
            bound = update_rounding_bound(flat(ref), steps=8)
            moved = float((flat(ref) - x0).abs().max())
            assert moved > 100 * bound  # a wrong step (a run's batch, lr, tau) is caught
            err = float((flat(mine) - flat(ref)).abs().max())
            assert err <= bound, (change, err, bound)


def update_rounding_bound(params: torch.Tensor, steps: int, k: float = 2.0) -> float:
    """How far two float32 computations of the same ``steps`` optimiser steps may leave the
    weights apart: ``k * steps * eps32 * max|w|``.

    Derivation: each step writes ``w + delta`` (and the Polyak target ``(1 - tau) t + tau w``)
    rounded to float32, an error of at most ``eps32 / 2 * max|w|`` per path, so the two paths
    (the stacked runs' batched matmuls, each run's own) part by at most ``eps32 * max|w|``
    per step from the writes alone, ``steps * eps32 * max|w|`` after ``steps`` (the
    differences add; Adam's step size does not depend on the gradient's scale, so it does not
    amplify them in a few steps). ``delta`` itself comes from gradients whose reductions are
    summed in another order by each path (and by each CPU family's kernels: AVX2, AVX-512,
    the default path); at lr = 1e-3 that adds about as much again, hence ``k = 2``. Measured
    on an AMD EPYC (AVX2 and ``ATEN_CPU_CAPABILITY=default``): at most 1.6 of the 16 this
    allows. A wrong step moves weights by O(lr) = 1e-3, about 4,000 times the bound."""
    eps = torch.finfo(torch.float32).eps
    return k * steps * eps * float(params.abs().max())


def test_an_idle_run_is_untouched() -> None:
    cfg = LearnerConfig(**SMALL)
    stk = StackedLearners([filled(cfg, s) for s in (0, 1)])
    idle = stk.learners[1]
    before = flat(idle.net), flat(idle.target), idle.batch_rng.bit_generator.state
    for _ in range(3):
        stk.update(np.array([True, False]))
    assert torch.equal(flat(idle.net), before[0]) and torch.equal(flat(idle.target), before[1])
    assert idle.batch_rng.bit_generator.state == before[2] and idle.n_updates == 0
    assert stk.learners[0].n_updates == 3
    assert not torch.equal(flat(stk.learners[0].net), flat(filled(cfg, 0).net))


def test_a_lone_run_gets_a_ghost_companion() -> None:
    stk = StackedLearners([filled(LearnerConfig(**SMALL), 0)])
    assert stk.runs == 1 and stk.k == MIN_STACK
    assert stk.act(np.zeros((1, S), np.float32), np.ones(1, bool)).shape == (1, A)


def test_learners_must_be_fresh_and_alike() -> None:
    a = filled(LearnerConfig(**SMALL), 0)
    with pytest.raises(ValueError, match="one LearnerConfig"):
        StackedLearners([a, filled(LearnerConfig(**{**SMALL, "lr": 1e-2}), 1)])
    a.update()
    with pytest.raises(ValueError, match="fresh"):
        StackedLearners([a])


@pytest.mark.parametrize("args", [["0"], ["x"], ["5", "-1"], ["1", "2", "3"]])
def test_the_profile_rejects_bad_arguments_in_one_line(args, capsys):
    from pegexplore.benchmarks.lockstep_profile import main

    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: expected [repeats] [episodes]")
