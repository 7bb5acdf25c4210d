"""The verdict rule of the replication report (REPLICATION_SPEC §6), fixed before any result
is looked at: the margin of the "does not hurt" / "does not improve" claims and the rule's text
that the report and ``RESULTS.md`` print above the claims table."""

from __future__ import annotations

MARGIN = 0.10
"""Relative margin for claims of no harm (C2, C3) or no gain (C10)."""

VERDICT_RULE = f"""**Verdict rule (fixed before the runs).** Each claim is an effect over seeds
(a mean, or a difference of means between conditions) with a claimed direction and a threshold:
0 for "better than" / "worse than", and a margin of {MARGIN:.0%} of the reference mean for
"does not hurt" (effect > -margin) and "does not improve" (effect < +margin). With the 95% BCa
bootstrap confidence interval of the effect (seeds resampled independently per group):
**supported** if the whole interval lies on the claimed side of the threshold, **not supported**
if it lies wholly on the other side, **inconclusive** otherwise. Caveat shared with the paper:
Fig. 3's best configuration of each method is chosen on the same seeds the claims are judged on.
"""
