"""When the learner starts updating (:mod:`pegexplore.learner.update_start`, Sec. IV: each head "is
updated independently with data from its separate replay memory"): the two rules agree once
every memory holds a batch, a head without its batch takes no step (weights, Adam moments and
step count unchanged) on every update path, and on the robot the first gradient step comes in
the first random episode."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pytest
import torch

from pegexplore.config import ConfigError, hash_payload
from pegexplore.exploration.config import ExplorationConfig
from pegexplore.exploration.explorer import Explorer
from pegexplore.exploration.runner import run_exploration, run_first_update_step
from pegexplore.learner.agent import Learner, head_groups
from pegexplore.learner.config import LearnerConfig
from pegexplore.learner.lockstep import StackedLearners
from pegexplore.learner.update_start import (
    first_update_step,
    resolve_update_start,
    update_mask,
)
from pegexplore.optim import FlatOptimiser

S = A = 3
SMALL: dict[str, Any] = dict(n_heads=4, hidden=16, batch_size=4, n_samples=20, act_samples=20)
PATHS = ["autograd", "fused"]
OPTIONS: list[dict[str, Any]] = [{}, dict(network="q"), dict(optimiser="sgd"),
                                 dict(loss="huber", huber_delta=0.2),
                                 dict(target_network="none"), dict(updates_per_step=2)]


@pytest.fixture(autouse=True)
def one_thread():
    torch.set_num_threads(1)


def fill(learner: Learner, counts: list[int], data_seed: int = 1) -> Learner:
    """Episodes of random transitions, ``counts[i]`` of them in the i-th chosen memory
    (rewards in [-2, 1], every 5th transition terminal); returns ``learner``."""
    rng = np.random.default_rng(data_seed)
    for count in counts:
        learner.begin_episode()
        for t in range(count):
            learner.observe(rng.uniform(-1, 1, S), rng.uniform(-1, 1, A),
                            float(rng.uniform(-2, 1)), rng.uniform(-1, 1, S), t % 5 == 4)
    return learner


def make(rule: str, counts: list[int], seed: int = 0, **change: Any) -> Learner:
    cfg = LearnerConfig(**{**SMALL, **change, "update_start": rule})
    return fill(Learner(cfg, S, A, seed), counts)


def snapshot(ln: Learner) -> dict[str, torch.Tensor]:
    out = {"net": ln.flat.detach().clone(), "target": ln.target_flat.detach().clone(),
           "exp_avg": ln.optim.exp_avg.clone(), "exp_avg_sq": ln.optim.exp_avg_sq.clone()}
    out["group_steps"] = torch.from_numpy(ln.optim.group_steps.copy())
    return out


# -- the rule --------------------------------------------------------------------------------
def test_auto_resolves_by_task_version_and_is_not_hashed() -> None:
    assert resolve_update_start("auto", "v0") == "all_memories"
    assert resolve_update_start("auto", "v1") == "per_head"
    for rule in ("all_memories", "per_head"):
        assert resolve_update_start(rule, "v0") == resolve_update_start(rule, "v1") == rule
    with pytest.raises(ValueError, match="env_version"):
        resolve_update_start("auto", "v9")
    base = ExplorationConfig()
    assert base.learner.update_start == "auto"
    assert "update_start" not in hash_payload(base.learner)
    assert hash_payload(LearnerConfig(update_start="per_head"))["update_start"] == "per_head"
    hashes = {ExplorationConfig(learner=LearnerConfig(update_start=r)).hash()
              for r in ("auto", "all_memories", "per_head")}
    assert base.hash() in hashes and len(hashes) == 3
    with pytest.raises(ConfigError, match="update_start"):
        LearnerConfig(update_start="eventually")  # type: ignore[arg-type]
    # a learner built without a task version is a v0 one
    assert Learner(LearnerConfig(**SMALL), S, A, 0).update_rule == "all_memories"


def test_the_readiness_rule_on_memory_sizes() -> None:
    assert update_mask(np.array([4, 4, 3]), 4, "all_memories") is None
    full = update_mask(np.array([4, 5, 9]), 4, "all_memories")
    assert full is not None and full.full
    assert update_mask(np.array([3, 0, 0]), 4, "per_head") is None
    mask = update_mask(np.array([4, 1, 0]), 4, "per_head")
    assert mask is not None and not mask.full
    assert mask.heads.tolist() == [True, False, False]
    assert mask.value.tolist() == [True, True, False]  # the value stream: all data present
    both = update_mask(np.array([4, 5, 9]), 4, "per_head")
    assert both is not None and both.full


# -- (a) the two rules agree once every memory holds a batch -----------------------------------
@pytest.mark.parametrize("impl", PATHS)
@pytest.mark.parametrize("change", OPTIONS, ids=lambda c: ",".join(c) or "defaults")
def test_per_head_equals_all_memories_once_every_memory_is_ready(impl, change) -> None:
    counts = [6, 5, 9, 4]
    a = make("all_memories", counts, update_impl=impl, **change)
    b = make("per_head", counts, update_impl=impl, **change)
    for _ in range(4):
        assert a.update() == b.update()
    for (k, x), y in zip(snapshot(a).items(), snapshot(b).values(), strict=True):
        assert torch.equal(x, y), k
    assert a.n_updates == b.n_updates > 0
    assert a.head_updates.tolist() == b.head_updates.tolist() == [a.n_updates] * 4


# -- (b) a head without its batch takes no step ----------------------------------------------
def _group_slices(ln: Learner, snap: dict[str, torch.Tensor], group: int) -> list[torch.Tensor]:
    sel = head_groups(ln.net) == group
    return [snap[k][sel] for k in ("net", "target", "exp_avg", "exp_avg_sq")]


@pytest.mark.parametrize("impl", PATHS)
@pytest.mark.parametrize("change", OPTIONS, ids=lambda c: ",".join(c) or "defaults")
def test_a_head_without_its_batch_takes_no_step(impl, change) -> None:
    """Memories of 7, 2 (< batch 4) and 0 transitions and one more of 5: the two heads with
    a batch and the value stream step, the other two heads keep weights, target weights,
    Adam moments and step counts exactly; under all_memories nothing steps."""
    counts = [7, 2, 0, 5]
    ln = make("per_head", counts, update_impl=impl, **change)
    sizes = ln.memory.size.copy()
    assert sorted(sizes.tolist()) == [0, 2, 5, 7]
    waiting = np.flatnonzero(sizes < ln.cfg.batch_size)
    ready = np.flatnonzero(sizes >= ln.cfg.batch_size)
    before = snapshot(ln)
    stats: dict[str, float] = {}
    for _ in range(3):
        stats = ln.update()
    after = snapshot(ln)
    assert stats and np.isfinite(list(stats.values())).all()
    steps = 3 * ln.cfg.updates_per_step
    assert ln.n_updates == steps
    assert ln.head_updates[waiting].tolist() == [0, 0]
    assert ln.head_updates[ready].tolist() == [steps, steps]
    groups = ln.optim.group_steps
    assert groups[0] == steps and (groups[1 + waiting] == 0).all()
    grad = ln.flat.grad
    assert grad is not None
    for b in waiting:  # no loss on a waiting head: nothing of it reaches the shared part
        assert not grad[head_groups(ln.net) == 1 + b].any(), b
    for b in waiting:
        for x, y in zip(_group_slices(ln, before, 1 + b), _group_slices(ln, after, 1 + b),
                        strict=True):
            assert torch.equal(x, y), b
    for g in (0, *(1 + ready)):
        assert not torch.equal(_group_slices(ln, before, g)[0], _group_slices(ln, after, g)[0])
    assert make("all_memories", counts, update_impl=impl, **change).update() == {}


@pytest.mark.parametrize("impl", PATHS)
@pytest.mark.parametrize("network", ["advantage", "q"])
def test_an_empty_memorys_rows_do_not_enter_the_step(impl, network) -> None:
    """What an empty memory's slot holds (its rows of the batch) changes nothing."""
    a, b = (make("per_head", [7, 2, 0, 5], update_impl=impl, network=network)
            for _ in range(2))
    empty = int(np.flatnonzero(b.memory.size == 0)[0])
    for field, value in (("obs", 50.0), ("next_obs", -50.0), ("reward", 1e4)):
        getattr(b.memory, field)[empty, 0] = value
    for _ in range(3):
        assert a.update() == b.update()
    for (k, x), y in zip(snapshot(a).items(), snapshot(b).values(), strict=True):
        assert torch.equal(x, y), k


@pytest.mark.parametrize("impl", PATHS)
def test_a_late_heads_first_adam_step_is_a_first_step(impl) -> None:
    """Adam's bias correction counts each head's own steps: a head whose memory fills after
    the others took 5 steps moves each weight by about lr on its first step (m / sqrt(v)
    = g / |g| after one step), not by the 0.52 lr a shared count of 6 would give."""
    ln = make("per_head", [8, 8, 8], update_impl=impl, lr=1e-3)
    for _ in range(5):
        ln.update()
    late = int(np.flatnonzero(ln.memory.size == 0)[0])
    assert ln.head_updates[late] == 0
    fill(ln, [8], data_seed=2)
    assert ln.memory.head == late and ln.update_mask() is not None
    sel = head_groups(ln.net) == 1 + late
    grad_floor = 1e3 * FlatOptimiser.eps  # |g| >> eps: the step is lr * g / (|g| + eps)
    before = ln.flat.detach()[sel].clone()
    ln.update()
    move = (ln.flat.detach()[sel] - before).abs()
    g = ln.flat.grad[sel].abs()
    big = g > grad_floor
    assert big.sum() > 0.5 * sel.sum()
    # float32 rounding of lr * g / |g| at lr's scale (a few ulps of 1e-3 plus the weights')
    tol = 8 * torch.finfo(torch.float32).eps * (1e-3 + before.abs()[big])
    assert ((move[big] - 1e-3).abs() <= 1e-3 * 2e-3 + tol).all()
    assert ln.head_updates[late] == 1


# -- seeds in lockstep -------------------------------------------------------------------------
def flat(module: torch.nn.Module) -> torch.Tensor:
    """A module's parameters as one vector (a stacked learner's own ``flat`` is stale)."""
    return torch.cat([p.detach().reshape(-1) for p in module.parameters()]).clone()


def test_lockstep_steps_only_the_heads_with_a_batch() -> None:
    """Stacked per-head learners: the heads without a batch keep their weights, a run
    without any batch does not step, and a run whose memories are all ready is bit for bit
    the same whether its companion is warming up or ready (the per-group factors)."""
    cfg = LearnerConfig(**SMALL, update_impl="fused", update_start="per_head")
    full = [8, 8, 8, 8]

    def stack(companion: list[int]) -> StackedLearners:
        return StackedLearners([fill(Learner(cfg, S, A, 0), full),
                                fill(Learner(cfg, S, A, 1), companion, data_seed=3),
                                fill(Learner(cfg, S, A, 2), [2], data_seed=4)])

    warm, ready = stack([7, 2, 0, 5]), stack(full)
    companion = warm.learners[1]
    waiting = np.flatnonzero(companion.memory.size < cfg.batch_size)
    before = [p[waiting].clone() for p in (companion.net.head_mlp.layer(0).weight,
                                           companion.net.action_mlp.layer(0).weight)]
    idle = flat(warm.learners[2].net)
    for _ in range(3):
        warm.update(np.ones(3, bool))
        ready.update(np.ones(3, bool))
    after = [p[waiting] for p in (companion.net.head_mlp.layer(0).weight,
                                  companion.net.action_mlp.layer(0).weight)]
    assert all(torch.equal(x, y) for x, y in zip(before, after, strict=True))
    grad, group_of = warm.online.grad, warm.online.group_of
    assert grad is not None
    for b in waiting:  # no loss on a waiting head: nothing of it reaches the shared part
        assert not grad[group_of == (1 + cfg.n_heads) + 1 + b].any(), b
    assert companion.n_updates == 3 and companion.head_updates[waiting].tolist() == [0, 0]
    assert warm.learners[2].n_updates == 0 and torch.equal(flat(warm.learners[2].net), idle)
    for module in ("net", "target"):
        assert torch.equal(flat(getattr(warm.learners[0], module)),
                           flat(getattr(ready.learners[0], module))), module


# -- (c), (d) the robot --------------------------------------------------------------------------
def robot_configs(rule: str) -> list[ExplorationConfig]:
    """The workbook's robot runs (the default profile's emulated log's configuration, every
    seed), with ``learner.update_start=rule``."""
    from pegexplore import experiments
    from pegexplore.workbook.session import Workbook
    from pegexplore.workbook.sweep_spec import expand

    wb = Workbook.open("default")
    (single,) = expand(experiments.robot_spec(wb))
    assert isinstance(single, ExplorationConfig)
    return [single.replace(seed=s, learner=single.learner.replace(update_start=rule))
            for s in wb.profile.seeds]


def drive(explorer: Explorer, limit: int, stop_at_first: bool = True) -> int | None:
    """Feed the explorer's own learner random transitions as its episodes would (one
    ``begin_episode`` per ``episode_steps`` steps, the environment stubbed: the readiness
    depends only on the transitions per memory), calling ``update`` after each, for ``limit``
    steps or until the first gradient step; the run step of the first gradient step."""
    ln, cfg = explorer.learner, explorer.cfg
    rng = np.random.default_rng(0)
    first = None
    for step in range(limit):
        if step % cfg.episode_steps == 0:
            ln.begin_episode()
        ln.observe(rng.uniform(-1, 1, S), rng.uniform(-1, 1, A), -1.0,
                   rng.uniform(-1, 1, S), False)
        ln.update()
        if ln.n_updates and first is None:
            first = step + 1
            if stop_at_first:
                break
    return first


def test_the_robots_first_gradient_step_comes_in_its_first_random_episode() -> None:
    """On every seed of the workbook's robot configuration: per_head's first gradient step
    comes within the first random episode (before step 400), all_memories' only after the
    paper's 1,200 steps (when the tenth memory gets its batch); the learner the exploration
    loop builds and :func:`first_update_step` (the readiness computation tables use) agree."""
    for rule in ("per_head", "all_memories"):
        for cfg in robot_configs(rule):
            explorer = Explorer(cfg)
            try:
                assert explorer.learner.update_rule == rule
                lengths = [cfg.episode_steps] * cfg.episodes
                direct = first_update_step(cfg.learner, cfg.seed, lengths, rule)
                assert direct is not None
                assert drive(explorer, direct) == direct, (rule, cfg.seed)
            finally:
                explorer.close()
            if rule == "per_head":
                assert direct <= cfg.episode_steps and direct < 400, cfg.seed
            else:
                assert direct > 1200, cfg.seed


def test_the_robots_planned_episodes_start_from_trained_heads() -> None:
    """At the start of the first planned episode (after the robot's 2 random episodes, seed
    0 of the workbook's configuration), under per_head every head whose memory holds a batch
    has been trained (the value stream on every step from the first batch on) and the heads
    without data are still at their initial weights; under all_memories nothing has."""
    cfg = robot_configs("per_head")[0]
    assert cfg.random_episodes is not None
    explorer = Explorer(cfg)
    try:
        ln = explorer.learner
        init = ln.flat.detach().clone()
        steps = cfg.random_episodes * cfg.episode_steps
        assert drive(explorer, steps, stop_at_first=False) == ln.cfg.batch_size
    finally:
        explorer.close()
    have = ln.memory.size >= ln.cfg.batch_size
    assert have.sum() == cfg.random_episodes  # one memory per episode
    assert (ln.head_updates[have] >= 1).all()
    assert ln.n_updates == ln.cfg.updates_per_step * (steps - ln.cfg.batch_size + 1)
    groups = head_groups(ln.net)
    for b in np.flatnonzero(~have):
        assert ln.head_updates[b] == 0
        assert torch.equal(ln.flat.detach()[groups == 1 + b], init[groups == 1 + b])
    literal = robot_configs("all_memories")[0]
    assert first_update_step(literal.learner, 0, [cfg.episode_steps] * cfg.episodes,
                             "all_memories") > steps


# -- the recorded step -------------------------------------------------------------------------
@pytest.mark.parametrize("rule", ["per_head", "all_memories"])
def test_a_run_records_its_first_update_step(tmp_path, rule) -> None:
    """complete.json holds ``first_update_step``; for a run from before it was recorded the
    same step is recomputed from the config and the episode lengths."""
    cfg = ExplorationConfig(task="A", method="ours", episodes=3, episode_steps=6,
                            random_episodes=3, health_every=0, learner_preset="literal",
                            learner=LearnerConfig(**{**SMALL, "n_heads": 2, "batch_size": 3,
                                                     "update_start": rule}))
    result = run_exploration(cfg, tmp_path)
    assert result.path is not None
    meta = json.loads((result.path / "complete.json").read_text())
    expected = 3 if rule == "per_head" else 6 + 3  # the second memory's batch
    assert meta["first_update_step"] == expected
    assert run_first_update_step(result.path) == expected
    del meta["first_update_step"]
    (result.path / "complete.json").write_text(json.dumps(meta))
    assert run_first_update_step(result.path) == expected
    rand = run_exploration(cfg.replace(method="random"), tmp_path)
    assert rand.path is not None and run_first_update_step(rand.path) is None
