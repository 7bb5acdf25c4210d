"""The exploration learner of the paper's Sec. IV: bootstrapped advantage networks (or the
Q-net baseline) trained with separate updates of the value and the advantage streams, each head
on its own replay memory.

Modules: :mod:`~pegexplore.learner.config` (``LearnerConfig``), :mod:`~pegexplore.learner.agent`
(``Learner``), :mod:`~pegexplore.learner.targets` (the update's targets),
:mod:`~pegexplore.learner.update_start` (when the heads start learning),
:mod:`~pegexplore.learner.layers`, :mod:`~pegexplore.learner.ensemble` and
:mod:`~pegexplore.learner.networks` (the networks of Fig. 2), :mod:`~pegexplore.learner.ucb`
(the UCB), :mod:`~pegexplore.learner.replay` (the memories), :mod:`~pegexplore.learner.fused`
and :mod:`~pegexplore.learner.fused_ops` (the update without autograd),
:mod:`~pegexplore.learner.lockstep` and :mod:`~pegexplore.learner.lockstep_stack` (seeds in
lockstep), :mod:`~pegexplore.learner.presets` (the screened selection).
"""
