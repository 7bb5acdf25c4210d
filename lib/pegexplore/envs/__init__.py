"""The double peg-in-hole simulator (pymunk), registered as gymnasium environments.

Importing this package (``import pegexplore`` does) registers

- ``pegexplore/DoublePegA-v0``: rigid pegs, stiff rotation (task A),
- ``pegexplore/DoublePegB-v0``: dangling pegs on off-axis pivots (task B),
- ``pegexplore/DoublePegRobot-v0``: task B with the real robot's box and force-torque abort,

each with a 200-step time limit (paper footnote 2), and the same ids with ``-v1`` for every
further version in :data:`.geometry.SIM_VERSIONS` (v1: calibrated, docs/calibration.md).
Registration is cheap: pymunk is imported only when an environment is made, matplotlib only
when one renders.
"""

from __future__ import annotations

import warnings
from typing import Any

import gymnasium

from .geometry import SIM_VERSIONS

__all__ = ["ENV_IDS", "MAX_EPISODE_STEPS", "VERSIONS", "env_id", "make_env", "space_dims"]

MAX_EPISODE_STEPS = 200
"""Episode length (paper footnote 2), enforced by gymnasium's TimeLimit (``truncated``)."""

ENV_IDS: dict[str, str] = {
    "A": "pegexplore/DoublePegA-v0",
    "B": "pegexplore/DoublePegB-v0",
    "robot": "pegexplore/DoublePegRobot-v0",
}
"""Task name -> registered environment id."""

VERSIONS: tuple[str, ...] = tuple(SIM_VERSIONS)
"""Simulator versions (gymnasium's ``-vN`` suffix, :data:`.geometry.SIM_VERSIONS`): v0, the
original tasks; v1, calibrated to the paper's evidence of difficulty by the calibration's
pre-registered selection rule (docs/calibration.md): the coupled servo and 0.2 mm clearance."""

for _task, _id in ENV_IDS.items():
    for _version in VERSIONS:
        _vid = _id.removesuffix("-v0") + f"-{_version}"
        if _vid not in gymnasium.registry:
            gymnasium.register(
                id=_vid,
                entry_point="pegexplore.envs.double_peg:DoublePegEnv",
                max_episode_steps=MAX_EPISODE_STEPS,
                # v0 keeps the kwargs it was registered with (its env spec is unchanged)
                kwargs={"task": _task} if _version == "v0" else {"task": _task,
                                                                  "version": _version},
            )


def make_env(task: str, version: str = "v0", **kwargs: Any) -> gymnasium.Env:
    """``gymnasium.make`` of the environment of ``task`` ("A", "B" or "robot") in simulator
    ``version`` ("v0" or "v1") with ``kwargs`` (``sigma``, ``render_mode``, ``max_substeps``,
    ...; see :class:`~.double_peg.DoublePegEnv`)."""
    if task not in ENV_IDS:
        raise ValueError(f"unknown task {task!r}; valid tasks: {', '.join(ENV_IDS)}")
    if version not in VERSIONS:
        raise ValueError(f"unknown version {version!r}; valid versions: {', '.join(VERSIONS)} "
                         "(docs/calibration.md)")
    with warnings.catch_warnings():  # v0 is kept on purpose: no "out of date" warning
        warnings.filterwarnings("ignore", message=".*is out of date", category=DeprecationWarning)
        return gymnasium.make(env_id(task, version), **kwargs)


def env_id(task: str, version: str = "v0") -> str:
    """The registered id of ``task`` in simulator ``version``."""
    return ENV_IDS[task].removesuffix("-v0") + f"-{version}"


def space_dims(env: gymnasium.Env) -> tuple[int, int]:
    """Observation and action sizes of ``env``, whose spaces are flat Boxes (every task's are;
    :func:`pegexplore.ddpg.evaluation.make_checked_env` checks other ids')."""
    obs, act = env.observation_space.shape, env.action_space.shape
    assert obs is not None and act is not None, "flat Box spaces have a shape"
    return obs[0], act[0]
