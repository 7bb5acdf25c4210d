"""ExplorationConfig on its own: every range check of ``check`` (exact bounds, exact messages)
and every value ``__post_init__`` derives (the random episodes, the method's network, the
learner preset, a learner given as a table). No run is started: each test builds configs only.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import pytest

from pegexplore.config import ConfigError
from pegexplore.exploration.config import ExplorationConfig
from pegexplore.learner.config import LearnerConfig

# (field, the valid extreme(s), the first invalid value beyond, the stated valid range)
_BOUNDS: list[tuple[str, list[Any], Any, str]] = [
    ("seed", [0], -1, "a non-negative integer"),
    ("episodes", [1], 0, "an integer >= 1"),
    ("episode_steps", [1], 0, "an integer >= 1"),
    ("random_episodes", [0], -1, "an integer >= 0"),
    ("n_waypoints", [1], 0, "an integer >= 1"),
    ("random_steps", [0], -1, "an integer >= 0"),
    ("waypoint_tolerance", [1e-12], 0.0, "a number > 0"),
    ("progress_min", [0.0], -1e-9, "a number >= 0"),
    ("progress_patience", [1], 0, "an integer >= 1"),
    ("planner_max_evals", [1], 0, "an integer >= 1"),
    ("health_every", [0], -1, "an integer >= 0"),
    ("planner_xtol", [1e-12], 0.0, "a number > 0"),
    ("steer_noise_std", [0.0], -1e-9, "a number >= 0"),
    ("steer_rotation_deg", [-180.0, 180.0], 180.0 + 1e-9, "a number of degrees in [-180, 180]"),
    ("steer_rotation_deg", [-180.0, 180.0], -180.0 - 1e-9,
     "a number of degrees in [-180, 180]"),
]


@pytest.mark.parametrize(("field", "valid", "bad", "stated"), _BOUNDS,
                         ids=[f"{b[0]}={b[2]!r}" for b in _BOUNDS])
def test_each_bound_is_exact_and_the_error_states_the_valid_range(field, valid, bad, stated):
    """ExplorationConfig.check: the extremes of each range are accepted (one waypoint, no
    random episode or random step, the Fig. 4 rotations of +-180 degrees, ...), the first value
    beyond is rejected with the one-line message naming the field, the value and the range."""
    for v in valid:
        assert getattr(ExplorationConfig(**{field: v}), field) == v
    with pytest.raises(ConfigError) as err:
        ExplorationConfig(**{field: bad})
    assert str(err.value) == f"{field}={bad!r} is invalid: must be {stated}"


@pytest.mark.parametrize("method", ["ours", "ucb-greedy"])
def test_an_advantage_method_rejects_a_q_learner_and_says_the_method_sets_it(method):
    """The network is the component the ablation (Sec. V-A) swaps per method: a Q learner
    given to an advantage method is an error naming the method, not a silent other method."""
    with pytest.raises(ConfigError) as err:
        ExplorationConfig(method=method, learner=LearnerConfig(network="q"))
    assert str(err.value) == (f"learner.network='q' is invalid: must be 'advantage' for method "
                              f"{method!r} (the method sets it; leave it unset)")


@pytest.mark.parametrize(("method", "given", "network"), [
    ("ours", "advantage", "advantage"),
    ("ucb-greedy", "advantage", "advantage"),
    ("qnet", "advantage", "q"),          # the default network is the method's to set
    ("qnet-greedy", "advantage", "q"),
    ("qnet", "q", "q"),
    ("random", "advantage", "advantage"),  # no learner: whatever network, none is built
    ("random", "q", "q"),
])
def test_the_method_sets_the_learners_network(method, given, network):
    """__post_init__ gives the learner the method's network (Sec. V-A: ours vs qnet differ only
    there) when it is left at the default; ``random`` trains no learner and accepts any."""
    cfg = ExplorationConfig(method=method, learner=LearnerConfig(network=given))
    assert cfg.learner == LearnerConfig(network=network)


@pytest.mark.parametrize(("task", "given", "resolved"), [
    ("A", None, 10),      # footnote 3: 10 initial random episodes
    ("B", None, 10),
    ("robot", None, 2),   # Sec. V-C: 2 on the robot
    ("A", 3, 3),
    ("robot", 5, 5),
    ("robot", 0, 0),      # an explicit 0 is kept, not taken for "unset"
    ("A", 0, 0),
])
def test_random_episodes_default_to_the_papers_count_per_task(task, given, resolved):
    """Unset random_episodes resolves to the paper's count for the task (footnote 3: 10 in
    simulation; Sec. V-C: 2 on the robot); a given count is kept as it is."""
    cfg = ExplorationConfig(task=task, random_episodes=given)
    assert cfg.random_episodes == resolved
    assert isinstance(cfg.random_episodes, int)


def test_a_learner_table_becomes_a_learner_config_with_the_methods_network():
    """A learner given as a table (a TOML ``[learner]`` or ``--set learner.x=``) is built into
    a LearnerConfig, and the method still picks its network."""
    cfg = ExplorationConfig(method="qnet", learner={"hidden": 64, "n_heads": 3})
    assert cfg.learner == LearnerConfig(network="q", hidden=64, n_heads=3)
    assert ExplorationConfig(learner={}).learner == LearnerConfig()


def test_errors_in_a_learner_table_name_the_field_with_its_learner_prefix():
    """A bad or unknown key of the learner table is reported as ``learner.<field>``, the name
    the user wrote in ``--set`` or the TOML file."""
    with pytest.raises(ConfigError) as err:
        ExplorationConfig(learner={"hidden": 0})
    assert str(err.value) == "learner.hidden=0 is invalid: must be in [1, 4096]"
    with pytest.raises(ConfigError) as err:
        ExplorationConfig(learner={"hiden": 64})
    valid = ", ".join(f.name for f in dataclasses.fields(LearnerConfig))
    assert str(err.value) == (f"unknown field(s) learner.hiden for LearnerConfig; valid fields: "
                              f"{valid}")


@pytest.mark.parametrize(("change", "message"), [
    (dict(learner="literal"),  # the preset's name given as the learner
     "learner='literal' has the wrong type: expected LearnerConfig"),
    (dict(learner=5), "learner=5 has the wrong type: expected LearnerConfig"),
    (dict(method=["ours"]),    # a TOML list where one name belongs
     "method=['ours'] is invalid: must be one of 'random', 'ucb-greedy', 'ours', 'qnet', "
     "'qnet-greedy', 'goal-steer', 'random-waypoints'"),
], ids=["learner-as-preset-name", "learner-as-int", "method-as-list"])
def test_a_wrongly_typed_learner_or_method_is_a_config_error_naming_the_field(change, message):
    """__post_init__ resolves the network and the preset only for a real LearnerConfig and a
    method name, so a wrongly typed value reaches the type check's message (not a TypeError
    from inside the preset resolution)."""
    with pytest.raises(ConfigError) as err:
        ExplorationConfig(**change)
    assert str(err.value) == message


def test_the_selected_preset_applies_the_methods_own_overrides(plant_selection):
    """learner_preset="selected" (the screening study's choice) applies the method's selected
    learner fields to the fields left at their defaults and stays "selected"; a method without
    overrides, or the literal preset, resolves to "literal" with LearnerConfig's defaults (so
    its hash is the literal one)."""
    plant_selection({"ours": {"tau": 0.02, "hidden": 48}, "qnet": {},
                     "ucb-greedy": {"tau": 0.03}})
    cfg = ExplorationConfig(method="ours")
    assert (cfg.learner, cfg.learner_preset) == (LearnerConfig(tau=0.02, hidden=48), "selected")
    cfg = ExplorationConfig(method="ours", learner=LearnerConfig(tau=0.5))
    assert (cfg.learner, cfg.learner_preset) == (LearnerConfig(tau=0.5, hidden=48), "selected")
    cfg = ExplorationConfig(method="ucb-greedy")  # another method's selection, not ours
    assert (cfg.learner, cfg.learner_preset) == (LearnerConfig(tau=0.03), "selected")
    cfg = ExplorationConfig(method="qnet")
    assert (cfg.learner, cfg.learner_preset) == (LearnerConfig(network="q"), "literal")
    cfg = ExplorationConfig(method="qnet-greedy")  # not in the selection at all
    assert (cfg.learner, cfg.learner_preset) == (LearnerConfig(network="q"), "literal")
    cfg = ExplorationConfig(method="ours", learner_preset="literal")
    assert (cfg.learner, cfg.learner_preset) == (LearnerConfig(), "literal")
    # every overridden field set explicitly: nothing selected is in effect
    cfg = ExplorationConfig(method="ours", learner=LearnerConfig(tau=0.5, hidden=16))
    assert (cfg.learner, cfg.learner_preset) == (LearnerConfig(tau=0.5, hidden=16), "literal")
