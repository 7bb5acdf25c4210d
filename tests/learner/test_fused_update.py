"""The fused gradient step (:mod:`pegexplore.learner.fused`) against the autograd one: same
gradients and steps to float tolerance for every learner option, deterministic, same
learning."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
import torch

from float32 import close32
from pegexplore.config import from_mapping
from pegexplore.exploration.config import ExplorationConfig
from pegexplore.exploration.runner import run_exploration
from pegexplore.learner.agent import Learner
from pegexplore.learner.config import LearnerConfig

S = A = 3
SMALL = dict(n_heads=4, hidden=16, batch_size=8, n_samples=20, act_samples=20)
FIGURES: dict[str, Any] = {}  # the figures' shapes: the defaults (10 heads, hidden 32, ...)

OPTIONS: list[dict[str, Any]] = [
    {},
    dict(network="q"),
    dict(advantage_output="neg_softplus"),
    dict(advantage_output="neg_leaky_relu", advantage_bias_init=0.0),
    dict(advantage_bias_init=0.0),  # neg_relu with dead units: the ReLU's zero gradient
    dict(value_target="greedy"),
    dict(loss="huber", huber_delta=0.2),
    dict(network="q", loss="huber", huber_delta=0.2),
    dict(optimiser="sgd"),
    dict(target_network="none"),
    dict(batch_size=1),
    dict(updates_per_step=3),
    dict(leaky_slope=0.0),
    dict(leaky_slope=0.2),
    dict(bhat="same"),
    dict(gamma=0.5),
]
"""Every option of LearnerConfig the gradient step reads (the rest act only at acting time or
in the replay: memory_choice, kappa, spread, act_samples, capacity)."""


@pytest.fixture(autouse=True)
def one_thread():
    torch.set_num_threads(1)


def filled(cfg: LearnerConfig, seed: int = 0, data_seed: int = 1, steps: int = 30) -> Learner:
    """A learner whose memories each got an episode of ``steps`` random transitions (rewards
    spread over [-2, 1], every 5th transition terminal)."""
    learner = Learner(cfg, S, A, seed)
    rng = np.random.default_rng(data_seed)
    for _ in range(cfg.n_heads):
        learner.begin_episode()
        for t in range(steps):
            learner.observe(rng.uniform(-1, 1, S), rng.uniform(-1, 1, A),
                            float(rng.uniform(-2, 1)), rng.uniform(-1, 1, S), t % 5 == 4)
    return learner


HIDDEN_TERMS = 32
"""The widest reduction of the tests' networks (hidden units; the figures' width)."""


def pair(shapes: dict[str, Any], change: dict[str, Any]) -> tuple[Learner, Learner]:
    base = {**shapes, **change}
    return (filled(LearnerConfig(**base)),
            filled(LearnerConfig(**base, update_impl="fused")))


def rel_max(a: torch.Tensor, b: torch.Tensor) -> float:
    return float((a - b).abs().max() / b.abs().max().clamp_min(1e-30))


CASES = [(SMALL, c) for c in OPTIONS] + [(FIGURES, c) for c in OPTIONS[:2] + OPTIONS[4:6]]
"""Every option at small shapes; the main ones at the figures' shapes (10 heads, hidden 32,
2 transitions per head, 100 candidates)."""


def case_id(case: Any) -> str:
    shapes, change = case
    name = ",".join(f"{k}={v}" for k, v in change.items()) or "defaults"
    return f"{name}-{'figures' if shapes is FIGURES else 'small'}"


@pytest.mark.parametrize(("shapes", "change"), CASES, ids=[case_id(c) for c in CASES])
def test_fused_step_equals_autograd(shapes: dict[str, Any], change: dict[str, Any]) -> None:
    """One update: the same losses and gradient (max deviation <= 1e-5 of the largest
    component; measured <= 2e-7) and parameters within 2e-5 (2% of the learning rate: Adam
    divides each component by its own size, so a gradient component of 6e-8 whose rounding
    differs by 1e-9 moves 2e-6 differently; measured <= 3e-6). After 50 more updates on the
    same draws the parameters agree within 5e-3 = 5 x lr: until a near-tie in the targets'
    argmax falls the other way they agree within 1e-6 (measured), after one (leaky_slope=0.2
    at the figures' shapes: step 33) by about lr per step; Adam moves each parameter by up
    to lr per step, so a wrong gradient drifts toward 50 x lr."""
    ref, fused = pair(shapes, change)
    stats_ref, stats_fused = ref.update(), fused.update()
    assert stats_ref.keys() == stats_fused.keys()
    for k, v in stats_ref.items():
        assert stats_fused[k] == pytest.approx(v, rel=1e-5, abs=1e-7), k
    assert ref.flat.grad is not None and fused.flat.grad is not None
    assert float(ref.flat.grad.abs().max()) > 0
    assert rel_max(fused.flat.grad, ref.flat.grad) <= 1e-5
    assert float((fused.flat - ref.flat).detach().abs().max()) <= 2e-5
    if ref.target is not ref.net:
        assert float((fused.target_flat - ref.target_flat).detach().abs().max()) <= 2e-5
    for _ in range(50):
        ref.update()
        fused.update()
    assert fused.n_updates == ref.n_updates
    assert float((fused.flat - ref.flat).detach().abs().max()) <= 5e-3
    # the public read-outs the probes use see the fused learner's weights
    s = torch.zeros(2, S)
    a = torch.zeros(2, A)
    # 50 updates apart by up to 5 x lr in the weights (above), through 3 layers of hidden
    # units: the outputs agree to that drift, not to rounding
    want = ref.net.advantage(s, a)
    assert float((fused.net.advantage(s, a) - want).abs().max()) <= \
        3 * 5e-3 * float(want.abs().max().clamp_min(1.0))


@pytest.mark.parametrize("change", [{}, dict(network="q"), dict(spread="std"),
                                    dict(advantage_output="neg_softplus")],
                         ids=["defaults", "q", "std", "softplus"])
def test_fused_acting_equals_the_networks_best_action(change: dict[str, Any]) -> None:
    """act and max_ucb on the fused path: the same random candidates, the same argmax and
    scores within 1e-5 (measured <= 5e-7), also after updates (the cached fixed candidate
    set's terms follow the weights)."""
    ref, fused = pair(SMALL, change)
    rng = np.random.default_rng(0)
    fixed = rng.uniform(-1, 1, (20, A))
    for _ in range(3):
        states = rng.uniform(-1, 1, (5, S))
        for s in states:
            assert np.array_equal(fused.act(s), ref.act(s))  # the same candidate, bit for bit
            assert np.array_equal(fused.act(s, "mean"), ref.act(s, "mean"))
        for actions in (fixed, fixed, None):
            assert close32(fused.max_ucb(states, actions), ref.max_ucb(states, actions),
                           terms=HIDDEN_TERMS)
        ref.update()
        fused.update()
    with pytest.raises(ValueError, match="criterion"):
        fused.act(states[0], "median")  # type: ignore[arg-type]


def test_the_fused_path_is_deterministic() -> None:
    one, two = (filled(LearnerConfig(**SMALL, update_impl="fused"), seed=3) for _ in range(2))
    for _ in range(20):
        assert one.update() == two.update()
    assert torch.equal(one.flat, two.flat) and torch.equal(one.flat.grad, two.flat.grad)


def test_the_fused_path_survives_a_checkpoint_and_a_copy(tmp_path) -> None:
    """The fused step writes through the learner's flat vectors: a restored or copied learner
    continues exactly as the original does."""
    import copy

    cfg = LearnerConfig(**SMALL, update_impl="fused")
    a = filled(cfg)
    for _ in range(5):
        a.update()
    a.save(tmp_path / "l.pt")
    b = filled(cfg)
    b.load(tmp_path / "l.pt")
    c = copy.deepcopy(a)
    for _ in range(5):
        a.update()
        b.update()
        c.update()
    assert torch.equal(a.flat, b.flat) and torch.equal(a.flat, c.flat)


def test_update_impl_is_hashed_only_when_fused() -> None:
    assert LearnerConfig(update_impl="autograd").hash() == LearnerConfig().hash()
    assert LearnerConfig(update_impl="fused").hash() != LearnerConfig().hash()


def tiny_run(seed: int, impl: str, **changes: Any) -> Any:
    return run_exploration(from_mapping(ExplorationConfig, {
        "task": "A", "method": "ours", "seed": seed, "random_episodes": 2,
        "planner_max_evals": 40,
        "learner": {"n_heads": 4, "hidden": 16, "n_samples": 20, "act_samples": 20,
                    "update_impl": impl}, **changes}))


def closest_approach(res: Any) -> float:
    """Mean over the learner-driven episodes of the episode's closest distance to the goal."""
    return float(np.mean([r["min_goal_distance"] for r in res.episodes
                          if not r["random_episode"]]))


def test_short_runs_on_the_fused_path_lie_within_the_seed_spread() -> None:
    """Four seeds of 8 short episodes on each path (a few seconds each): the fused path's
    mean closest approach to the goal lies within the autograd path's seed range, widened by
    half of it. The runs start identical and drift apart through rounding (argmax ties)."""
    ref = [closest_approach(tiny_run(s, "autograd", episodes=8, episode_steps=60))
           for s in range(4)]
    fused = [closest_approach(tiny_run(s, "fused", episodes=8, episode_steps=60))
             for s in range(4)]
    lo, hi = min(ref), max(ref)
    margin = 0.5 * (hi - lo)
    assert lo - margin <= float(np.mean(fused)) <= hi + margin, (ref, fused)


@pytest.mark.slow
@pytest.mark.timeout(3600)
def test_successes_on_the_fused_path_lie_within_the_seed_spread() -> None:
    """Task A, ``ours`` at the figures' learner, 40 episodes, seeds 0-3 on each path (8 runs:
    about 5 minutes on a quiet core, over 10 under load): the fused path's mean successes lie
    within the autograd path's seed range (Fig. 3's 100-episode runs: 8-28 successes over
    seeds)."""
    def successes(seed: int, impl: str) -> int:
        return run_exploration(from_mapping(ExplorationConfig, {
            "task": "A", "method": "ours", "seed": seed, "episodes": 40,
            "learner": {"update_impl": impl}})).successes

    ref = [successes(s, "autograd") for s in range(4)]
    fused = [successes(s, "fused") for s in range(4)]
    assert max(ref) > 0, ref
    assert min(ref) <= float(np.mean(fused)) <= max(ref), (ref, fused)


def test_work_buffers_made_in_inference_mode_are_not_reused_outside_it() -> None:
    """Acting (``best_action``, under ``torch.inference_mode``) and a gradient step (outside
    it) of the same shapes get their own work buffers: an inference tensor cannot be written
    outside inference mode (it failed when a test acted before stepping at batch size 1)."""
    from pegexplore.learner.fused_ops import work_buffers

    with torch.inference_mode():
        inside = work_buffers(2, 3, 17)
    outside = work_buffers(2, 3, 17)
    assert all(t.is_inference() for t in inside)
    assert not any(t.is_inference() for t in outside)
    outside[0].add_(1.0)  # writable outside inference mode
    with torch.inference_mode():
        assert work_buffers(2, 3, 17)[0] is inside[0]  # reused within the mode


def test_work_buffers_keep_the_newest_shapes() -> None:
    """A full cache drops its oldest shape, so a pair made a moment ago is still there
    (clearing the whole cache made the test above depend on what ran before it)."""
    from pegexplore.learner.fused_ops import MAX_WORK_BUFFERS, work_buffers

    first = [work_buffers(1, 2, rows) for rows in range(1000, 1000 + MAX_WORK_BUFFERS)]
    newest = work_buffers(1, 2, 999)
    assert work_buffers(1, 2, 999)[0] is newest[0]
    assert work_buffers(1, 2, 1000 + MAX_WORK_BUFFERS - 1)[0] is first[-1][0]
    assert work_buffers(1, 2, 1000)[0] is not first[0][0]  # the oldest went
