"""The double peg-in-hole simulator (pymunk), registered as gymnasium environments.

Importing this package (``import pegexplore`` does) registers

- ``pegexplore/DoublePegA-v0``: rigid pegs, stiff rotation (task A),
- ``pegexplore/DoublePegB-v0``: dangling pegs on off-axis pivots (task B),
- ``pegexplore/DoublePegRobot-v0``: task B with the real robot's box and force-torque abort,

each with a 200-step time limit (paper footnote 2). Registration is cheap: pymunk is imported
only when an environment is made, matplotlib only when one renders.
"""

from __future__ import annotations

from typing import Any

import gymnasium

__all__ = ["ENV_IDS", "MAX_EPISODE_STEPS", "make_env", "space_dims"]

MAX_EPISODE_STEPS = 200
"""Episode length (paper footnote 2), enforced by gymnasium's TimeLimit (``truncated``)."""

ENV_IDS: dict[str, str] = {
    "A": "pegexplore/DoublePegA-v0",
    "B": "pegexplore/DoublePegB-v0",
    "robot": "pegexplore/DoublePegRobot-v0",
}
"""Task name -> registered environment id."""

for _task, _id in ENV_IDS.items():
    if _id not in gymnasium.registry:
        gymnasium.register(
            id=_id,
            entry_point="pegexplore.envs.double_peg:DoublePegEnv",
            max_episode_steps=MAX_EPISODE_STEPS,
            kwargs={"task": _task},
        )


def make_env(task: str, **kwargs: Any) -> gymnasium.Env:
    """``gymnasium.make`` of the environment of ``task`` ("A", "B" or "robot") with ``kwargs``
    (``sigma``, ``render_mode``, ``max_substeps``, ...; see :class:`~.double_peg.DoublePegEnv`)."""
    if task not in ENV_IDS:
        raise ValueError(f"unknown task {task!r}; valid tasks: {', '.join(ENV_IDS)}")
    return gymnasium.make(ENV_IDS[task], **kwargs)


def space_dims(env: gymnasium.Env) -> tuple[int, int]:
    """Observation and action sizes of ``env``, whose spaces are flat Boxes (every task's are;
    :func:`pegexplore.ddpg.evaluation.make_env` checks other ids')."""
    obs, act = env.observation_space.shape, env.action_space.shape
    assert obs is not None and act is not None, "flat Box spaces have a shape"
    return obs[0], act[0]
