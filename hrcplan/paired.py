"""Exact tests and paired intervals, in plain Python (scipy is no dependency of hrcplan).

Table I's a and b cases run on the same draws, so they are compared draw by draw:
McNemar's exact test on the draws where they differ, and Newcombe's interval for the
difference of two paired proportions. Our rates are compared with the paper's, which
come from other runs, by Fisher's exact test.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hrcplan.sweep.stats import Z95

RELATIVE_TIE = 1 + 1e-7
"""Outcomes whose probability is within this factor of the observed one's count as at
least as extreme: their probabilities are equal, but computed through logarithms."""


def _log_choose(n: int, k: int) -> float:
    return math.lgamma(n + 1) - math.lgamma(k + 1) - math.lgamma(n - k + 1)


def _log_sum(logs: list[float]) -> float:
    """``log(sum(exp(x) for x in logs))`` without underflow (logs not empty)."""
    top = max(logs)
    return top + math.log(math.fsum(math.exp(x - top) for x in logs))


def binomial_p(k: int, n: int) -> float:
    """The exact two-sided p-value of ``k`` successes in ``n`` trials of probability 1/2:
    the probability of an outcome no more likely than ``k``."""
    if not 0 <= k <= n:
        raise ValueError(f"{k} successes of {n} trials")
    if n == 0:
        return 1.0
    observed = _log_choose(n, k)
    logs = [x for i in range(n + 1)
            if (x := _log_choose(n, i)) <= observed + math.log(RELATIVE_TIE)]
    return min(1.0, math.exp(_log_sum(logs) - n * math.log(2)))


def mcnemar_p(first_only: int, second_only: int) -> float:
    """McNemar's exact test of two paired outcomes: under no difference, each of the
    ``first_only + second_only`` discordant pairs falls either way with probability 1/2."""
    return binomial_p(first_only, first_only + second_only)


def fisher_p(successes: int, runs: int, other_successes: int, other_runs: int) -> float:
    """Fisher's exact two-sided test that two rates, from independent runs, are one: the
    probability, given the margins, of a table no more likely than the observed one."""
    if not (0 <= successes <= runs and 0 <= other_successes <= other_runs):
        raise ValueError("successes are between 0 and the runs")
    total, hits = runs + other_runs, successes + other_successes
    low, high = max(0, hits - other_runs), min(runs, hits)

    def log_p(x: int) -> float:  # hypergeometric: x of the hits among the first runs
        return _log_choose(runs, x) + _log_choose(other_runs, hits - x) - \
            _log_choose(total, hits)

    observed = log_p(successes)
    logs = [x for i in range(low, high + 1)
            if (x := log_p(i)) <= observed + math.log(RELATIVE_TIE)]
    return min(1.0, math.exp(_log_sum(logs)))


def _wilson(successes: int, n: int) -> tuple[float, float]:
    """Wilson's 95% score interval as proportions, unrounded (n > 0)."""
    p, z2 = successes / n, Z95 * Z95
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = Z95 / (1 + z2 / n) * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


@dataclass(frozen=True)
class Pairs:
    """Two paired outcomes over the same draws: in how many both succeeded, only the
    first, only the second, or neither."""

    both: int
    first_only: int
    second_only: int
    neither: int

    @property
    def n(self) -> int:
        return self.both + self.first_only + self.second_only + self.neither

    def difference(self) -> float:
        """The first's success rate minus the second's, in percentage points."""
        return 100 * (self.first_only - self.second_only) / self.n if self.n else 0.0

    def newcombe(self) -> tuple[float, float]:
        """Newcombe's 95% interval for the difference of the paired rates (his method 10:
        each rate's Wilson interval, combined through the pairs' correlation), in
        percentage points."""
        n = self.n
        if n == 0:
            return -100.0, 100.0
        a, b, c, d = self.both, self.first_only, self.second_only, self.neither
        p1, p2 = (a + b) / n, (a + c) / n
        l1, u1 = _wilson(a + b, n)
        l2, u2 = _wilson(a + c, n)
        margins = (a + b) * (c + d) * (a + c) * (b + d)
        phi = (a * d - b * c) / math.sqrt(margins) if margins else 0.0
        below = math.sqrt(max(0.0, (p1 - l1) ** 2 - 2 * phi * (p1 - l1) * (u2 - p2)
                              + (u2 - p2) ** 2))
        above = math.sqrt(max(0.0, (u1 - p1) ** 2 - 2 * phi * (u1 - p1) * (p2 - l2)
                              + (p2 - l2) ** 2))
        diff = p1 - p2
        return 100 * max(-1.0, diff - below), 100 * min(1.0, diff + above)
