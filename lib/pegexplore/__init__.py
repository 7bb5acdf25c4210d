"""pegexplore: a replication workbook of Hoppe, Lou, Hennes, Toussaint, "Planning Approximate
Exploration Trajectories for Model-Free Reinforcement Learning in Contact-Rich Manipulation".

Importing the package registers the gymnasium environments ``pegexplore/DoublePegA-v0``,
``pegexplore/DoublePegB-v0`` and ``pegexplore/DoublePegRobot-v0``. Before anything imports
numpy or torch it applies the numerics mode (``PEGEXPLORE_NUMERICS``, :mod:`.numerics`).
"""

from __future__ import annotations

from . import numerics as numerics

numerics.apply()  # before numpy and torch load: they read its variables then

from . import envs as envs  # noqa: E402  (registers the environments)

__version__ = "0.1.0"


def __getattr__(name: str):  # lazy heavy imports: `import pegexplore` stays cheap
    if name == "run_exploration":
        from .exploration.runner import run_exploration

        return run_exploration
    raise AttributeError(f"module 'pegexplore' has no attribute {name!r}")
