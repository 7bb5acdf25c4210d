"""The replication report's verdicts (REPLICATION_SPEC §6): each claim gets an effect, a bootstrap
confidence interval (:func:`pegexplore.stats.estimates.contrast_ci`) and a verdict by one rule,
stated here once:

**Verdict rule.** A claim is written as "effect > threshold" (``direction="greater"``) or
"effect < threshold" (``direction="less"``), where the effect is a statistic of one group of
seeds or a contrast between groups (e.g. mean of ours minus mean of a baseline) and the
threshold is fixed before looking at the data (0 for "better than"; a stated margin for "does
not hurt" / "no improvement" claims, e.g. ``-0.1 * reference mean``). With the two-sided 95%
bootstrap confidence interval ``[low, high]`` of the effect:

* **supported** if the whole interval lies on the claimed side of the threshold;
* **not supported** if the whole interval lies on the other side;
* **inconclusive** otherwise (the interval contains the threshold), or when it cannot be
  computed (fewer than two seeds in a group).

The rule is symmetric: swapping the claim's direction swaps "supported" and "not supported" and
leaves "inconclusive".
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any, Literal

import numpy as np

from .estimates import Statistic, contrast_ci, mann_whitney

__all__ = ["VERDICTS", "Verdict", "decide", "verdict", "verdict_table"]

VERDICTS = ("supported", "not supported", "inconclusive")


@dataclasses.dataclass(frozen=True)
class Verdict:
    """One row of the replication report."""

    claim: str
    verdict: str
    """``supported``, ``not supported`` or ``inconclusive`` (module docstring)."""
    effect: float
    ci_low: float
    ci_high: float
    n: tuple[int, ...]
    """Seeds per group."""
    detail: str
    unmeasured: str = ""
    """Why the effect could not be measured, in words (e.g. a run that never inserts has no
    steps to success): shown instead of the effect; empty when it was measured."""

    def to_row(self) -> dict[str, str]:
        """Formatted cells for a markdown table: 3 significant digits; an effect that is not a
        finite number reads as :attr:`unmeasured` (or "not measurable"), and an interval
        that is not finite, or over a group of one seed, as "none" (saying so for one seed)."""
        effect = (f"{self.effect:.3g}" if math.isfinite(self.effect) and not self.unmeasured
                  else self.unmeasured or "not measurable")
        one_seed = bool(self.n) and min(self.n) < 2
        if (math.isfinite(self.ci_low) and math.isfinite(self.ci_high) and not one_seed
                and not self.unmeasured):
            ci = f"[{self.ci_low:.3g}, {self.ci_high:.3g}]"
        else:
            ci = "none" + (" (one seed)" if one_seed else "")
        return {
            "claim": self.claim, "verdict": self.verdict, "effect": effect, "95% CI": ci,
            "n": "/".join(map(str, self.n)), "detail": self.detail,
        }


def decide(low: float, high: float, direction: Literal["greater", "less"],
           threshold: float = 0.0) -> str:
    """The verdict rule of the module docstring for an interval ``[low, high]`` (an exactly
    known value, e.g. C11's steps of one emulated run, is ``low = high = value``)."""
    if direction not in ("greater", "less"):
        raise ValueError(f"direction must be 'greater' or 'less', got {direction!r}")
    if not (math.isfinite(low) and math.isfinite(high)):
        return "inconclusive"
    sign = 1.0 if direction == "greater" else -1.0
    lo, hi = sorted((sign * (low - threshold), sign * (high - threshold)))
    if lo > 0:
        return "supported"
    if hi < 0:
        return "not supported"
    return "inconclusive"


def verdict(
    claim: str,
    *samples: Any,
    weights: Sequence[float] | None = None,
    direction: Literal["greater", "less"] = "greater",
    threshold: float = 0.0,
    stat: Statistic = np.mean,
    confidence: float = 0.95,
    n_resamples: int = 9999,
    rng: np.random.Generator | int = 0,
) -> Verdict:
    """Judge ``claim`` by the rule of the module docstring.

    The effect is ``stat(samples[0])`` for one sample, ``stat(a) - stat(b)`` for two, and the
    contrast ``sum_k weights[k] stat(samples[k])`` otherwise (e.g. C6, "the improvement is
    larger on task B": ``weights=(1, -1, -1, 1)`` for fd_B, scratch_B, fd_A, scratch_A). The
    detail names the CI method and, for two samples, the probability of superiority and the
    two-sided Mann-Whitney p value.
    """
    if not samples:
        raise ValueError("verdict needs at least one sample")
    if weights is None:
        if len(samples) > 2:
            raise ValueError("more than two samples need weights")
        weights = (1.0,) if len(samples) == 1 else (1.0, -1.0)
    ci = contrast_ci(samples, weights, stat, confidence, n_resamples, rng)
    outcome = decide(ci.low, ci.high, direction, threshold)
    sizes = tuple(int(np.asarray(s).size) for s in samples)
    detail = f"effect {'>' if direction == 'greater' else '<'} {threshold:.3g}; CI {ci.method}"
    if ci.method == "too few":
        detail += " (a group has fewer than 2 seeds)"
    if len(samples) == 2 and min(sizes) > 0:
        mw = mann_whitney(samples[0], samples[1])
        detail += f"; P(superiority) {mw.auc:.2f}, Mann-Whitney p {mw.p:.3g}"
    return Verdict(claim, outcome, ci.estimate, ci.low, ci.high, sizes, detail)


def verdict_table(verdicts: Sequence[Verdict]) -> str:
    """A markdown table of verdicts (one row each, in order)."""
    rows = [v.to_row() for v in verdicts]
    head = ["claim", "verdict", "effect", "95% CI", "n", "detail"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r[h].replace("|", "\\|") for h in head) + " |" for r in rows]
    return "\n".join(lines) + "\n"
