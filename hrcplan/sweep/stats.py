"""Statistics over a sweep's runs: Table I's columns, with 95% intervals.

A success rate's interval is Wilson's score interval; every other column's is a
percentile bootstrap (runs resampled from a fixed seed, so tables are reproducible).
"""

from __future__ import annotations

import random
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, fields
from typing import Any, TypeVar

from hrcplan.sweep.row import Row, Scalar, Tally, number

Z95 = 1.959963984540054
"""The standard normal quantile of a two-sided 95% interval."""
BOOTSTRAP_RESAMPLES = 1000
BOOTSTRAP_SEED = "hrcplan/bootstrap"
"""Resamples are drawn from a generator seeded with this, so intervals are reproducible."""
Interval = list[float]
"""A 95% interval ``[lo, hi]``, in the unit of its value (as the JSON writes it)."""


def pct(part: float, whole: float) -> float:
    """``part`` as a percentage of ``whole``, to 2 decimals (0 when whole is 0)."""
    return round(100.0 * part / whole, 2) if whole else 0.0


def wilson(successes: int, n: int) -> Interval:
    """Wilson's 95% score interval for ``successes`` of ``n``, in percent.

    Unlike the normal approximation it stays inside [0, 100] and is not empty at 0 or
    n successes (the paper's 100% of 40 runs is [91.24, 100]); no runs: [0, 100].
    """
    if n == 0:
        return [0.0, 100.0]
    p, z2 = successes / n, Z95 * Z95
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = Z95 / (1 + z2 / n) * (p * (1 - p) / n + z2 / (4 * n * n)) ** 0.5
    return [round(100 * max(0.0, centre - half), 2), round(100 * min(1.0, centre + half), 2)]


@dataclass(frozen=True)
class Ratio:
    """A statistic of a sample of runs: ``scale * sum(parts) / sum(wholes)`` over the
    runs sampled (0 when the wholes sum to 0), one part and whole per run: a mean when
    every whole is 1, else a pooled share; ``percent``: to 2 decimals, as pct."""

    parts: Sequence[float]
    wholes: Sequence[float]
    scale: float = 1.0
    percent: bool = False

    def of(self, sample: Sequence[int]) -> float:
        whole = sum(self.wholes[i] for i in sample)
        if self.percent:
            return pct(sum(self.parts[i] for i in sample), whole)
        return self.scale * sum(self.parts[i] for i in sample) / whole if whole else 0.0


def bootstrap(ratios: Mapping[str, Ratio], n: int, seed: str = BOOTSTRAP_SEED,
              resamples: int = BOOTSTRAP_RESAMPLES) -> dict[str, Interval]:
    """Percentile bootstrap 95% intervals of each ratio over ``n`` runs, all from the same
    resamples: each draws n runs with replacement from a generator seeded with ``seed``."""
    if n == 0:
        return {name: [0.0, 0.0] for name in ratios}
    draws = random.Random(seed)
    stats: dict[str, list[float]] = {name: [] for name in ratios}
    for _ in range(resamples):
        sample = [draws.randrange(n) for _ in range(n)]
        for name, ratio in ratios.items():
            stats[name].append(ratio.of(sample))
    low, high = int(0.025 * resamples), int(0.975 * resamples) - 1
    result = {}
    for name, values in stats.items():
        values.sort()
        result[name] = [round(values[low], 2), round(values[high], 2)]
    return result


@dataclass(frozen=True)
class Aggregate:
    """Table I's columns over a group of runs (percentages of actions summed over runs).

    Each ``*_ci`` is a 95% interval in the unit of its column: ``success_ci`` Wilson's
    score interval for the success rate; ``replans_ci``, ``failed_pct_ci`` and
    ``assigned_pct_ci`` percentile bootstrap intervals (runs resampled,
    BOOTSTRAP_RESAMPLES times, from a fixed seed).
    """

    runs: int
    success_rate: float
    success_ci: Interval
    replans: float
    replans_ci: Interval
    failed_pct: float
    failed_pct_ci: Interval
    assigned_pct: dict[str, float]
    assigned_pct_ci: dict[str, Interval]
    succeeded_pct: dict[str, float]

    def to_json(self) -> dict[str, object]:
        return asdict(self)

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> Aggregate:
        """The aggregate ``to_json`` wrote (other keys of ``data`` are left alone)."""
        return cls(**{f.name: data[f.name] for f in fields(cls)})


@dataclass(frozen=True)
class Point:
    """A point of a sweep: what it sets (parameter, value, in order), and Table I's
    columns over its runs."""

    setting: tuple[tuple[str, Scalar], ...]
    summary: Aggregate

    def number(self, name: str) -> float:
        """The numeric value the point sets ``name`` to."""
        return number(self.setting, name)

    def to_json(self) -> dict[str, object]:
        return {**dict(self.setting), **self.summary.to_json()}

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> Point:
        """The point ``to_json`` wrote: the aggregate's keys, after what it sets."""
        names = {f.name for f in fields(Aggregate)}
        return cls(tuple((k, v) for k, v in data.items() if k not in names),
                   Aggregate.from_json(data))


def summarize(tallies: Sequence[Tally], agents: Sequence[str]) -> Aggregate:
    """Table I's columns over the runs that counted ``tallies``."""
    n = len(tallies)
    executed = sum(t.executed for t in tallies)
    assigned = {a: sum(t.assigned.get(a, 0) for t in tallies) for a in agents}
    succeeded = {a: sum(t.succeeded.get(a, 0) for t in tallies) for a in agents}
    successes = sum(t.success for t in tallies)
    everyone = [sum(t.assigned.get(a, 0) for a in agents) for t in tallies]
    intervals = bootstrap({
        "replans": Ratio([t.replans for t in tallies], [1] * n),
        "failed_pct": Ratio([t.failed for t in tallies], [t.executed for t in tallies],
                            percent=True),
        **{f"assigned/{a}": Ratio([t.assigned.get(a, 0) for t in tallies], everyone,
                                  percent=True) for a in agents}}, n)
    return Aggregate(
        runs=n,
        success_rate=pct(successes, n),
        success_ci=wilson(successes, n),
        replans=round(sum(t.replans for t in tallies) / n, 2) if n else 0.0,
        replans_ci=intervals["replans"],
        failed_pct=pct(sum(t.failed for t in tallies), executed),
        failed_pct_ci=intervals["failed_pct"],
        assigned_pct={a: pct(assigned[a], sum(assigned.values())) for a in agents},
        assigned_pct_ci={a: intervals[f"assigned/{a}"] for a in agents},
        succeeded_pct={a: pct(succeeded[a], sum(succeeded.values())) for a in agents},
    )


def aggregate(rows: Sequence[Mapping[str, Any]], agents: Sequence[str]) -> dict[str, Any]:
    """Table I's columns (see Aggregate) of rows as runs.jsonl holds them, as JSON (for
    the grid's points, which are JSON)."""
    return summarize([Tally.from_json(r) for r in rows], agents).to_json()


Grouped = TypeVar("Grouped", Row, Mapping[str, Any])


def grouped(rows: Iterable[Grouped]) -> dict[str, list[Grouped]]:
    """The rows by group, groups in the order they first appear (rows as values, or as
    runs.jsonl holds them)."""
    groups: dict[str, list[Grouped]] = {}
    for row in rows:
        group = row.group if isinstance(row, Row) else row["group"]
        groups.setdefault(group, []).append(row)
    return groups
