"""Statistics over a sweep's runs: Table I's columns, with 95% intervals.

A success rate's interval is Wilson's score interval; every other column's is a
percentile bootstrap (runs resampled from a fixed seed, so tables are reproducible).
"""

from __future__ import annotations

import array
import random
import sys
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, fields
from typing import Any, TypeVar, cast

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
        return self.value(sum(map(self.parts.__getitem__, sample)),
                          sum(map(self.wholes.__getitem__, sample)))

    def value(self, part: float, whole: float) -> float:
        """The statistic of a sample whose parts sum to ``part`` and wholes to ``whole``."""
        if self.percent:
            return pct(part, whole)
        return self.scale * part / whole if whole else 0.0

    def unrounded(self, part: float, whole: float) -> float:
        """``value`` before a percentage is rounded (differences are taken of these)."""
        return (100.0 if self.percent else self.scale) * part / whole if whole else 0.0


def bootstrap(ratios: Mapping[str, Ratio], n: int, seed: str = BOOTSTRAP_SEED,
              resamples: int = BOOTSTRAP_RESAMPLES) -> dict[str, Interval]:
    """Percentile bootstrap 95% intervals of each ratio over ``n`` runs, all from the same
    resamples: each draws n runs with replacement from a generator seeded with ``seed``
    (as ``n`` calls of its ``randrange(n)`` would)."""
    if n == 0:
        return {name: [0.0, 0.0] for name in ratios}
    samples = resampled(random.Random(seed), n, resamples)
    columns = list({id(c): c for r in ratios.values() for c in (r.parts, r.wholes)}.values())
    by_column = zip(*_column_sums(columns, samples), strict=True)
    sums = dict(zip(map(id, columns), by_column, strict=True))
    low, high = int(0.025 * resamples), int(0.975 * resamples) - 1
    result = {}
    for name, ratio in ratios.items():
        values = sorted(map(ratio.value, sums[id(ratio.parts)], sums[id(ratio.wholes)]))
        result[name] = [round(values[low], 2), round(values[high], 2)]
    return result


def paired_bootstrap(differences: Mapping[str, tuple[Ratio, Ratio]], n: int,
                     seed: str = BOOTSTRAP_SEED, resamples: int = BOOTSTRAP_RESAMPLES
                     ) -> dict[str, Interval]:
    """Percentile bootstrap 95% intervals of each difference ``second - first`` of two
    ratios over ``n`` paired runs (the runs of two cases on the same draws): each resample
    draws n draws with replacement, as ``bootstrap`` does, and takes both cases' runs of
    them, so the pairing is kept."""
    if n == 0:
        return {name: [0.0, 0.0] for name in differences}
    samples = resampled(random.Random(seed), n, resamples)
    columns = list({id(c): c for pair in differences.values() for r in pair
                    for c in (r.parts, r.wholes)}.values())
    by_column = zip(*_column_sums(columns, samples), strict=True)
    sums = dict(zip(map(id, columns), by_column, strict=True))
    low, high = int(0.025 * resamples), int(0.975 * resamples) - 1
    result = {}
    for name, (first, second) in differences.items():
        values = sorted(
            b - a for a, b in zip(map(first.unrounded, sums[id(first.parts)],
                                      sums[id(first.wholes)]),
                                  map(second.unrounded, sums[id(second.parts)],
                                      sums[id(second.wholes)]), strict=True))
        result[name] = [round(values[low], 2), round(values[high], 2)]
    return result


def resampled(draws: random.Random, n: int, count: int) -> list[list[int]]:
    """``count`` samples of ``n`` indices below ``n``: the indices ``count * n`` calls of
    ``draws.randrange(n)`` give, in their order, drawn in bulk.

    ``randrange(n)`` takes the top ``k = n.bit_length()`` bits of the generator's next
    32-bit word and draws again while they are ``n`` or more; ``getrandbits(32 * m)``
    gives the next m words, the first as its lowest 32 bits. The generator's state after
    the draws differs (a bulk draw takes words past the last one needed), and no caller
    draws from it after.
    """
    k = n.bit_length()
    if k > 32:  # randrange draws several words a number: no bulk equivalent here
        return [[draws.randrange(n) for _ in range(n)] for _ in range(count)]
    need, indices = n * count, list[int]()
    while len(indices) < need:
        words = ((need - len(indices)) << k) // n + 64  # about what is needed, and a few
        raw = draws.getrandbits(32 * words).to_bytes(4 * words, "little")
        indices += _below(raw, n, k)
    return [indices[i:i + n] for i in range(0, need, n)]


def _below(raw: bytes, n: int, k: int) -> list[int]:
    """The top ``k`` bits of each little-endian 32-bit word of ``raw`` that are below ``n``."""
    if k <= 8:  # the top bits of each word's last byte: bytes' own methods, at C speed
        shift = 8 - k
        table = bytes(b >> shift for b in range(256))
        return list(raw[3::4].translate(table, bytes(b for b in range(256) if b >> shift >= n)))
    words = array.array("I", raw)
    if sys.byteorder == "big":
        words.byteswap()
    shift = 32 - k
    return [r for word in words if (r := word >> shift) < n]


def _column_sums(columns: Sequence[Sequence[float]],
                 samples: Sequence[Sequence[int]]) -> list[tuple[float, ...]]:
    """Each sample's sum of each column (the column's values at the sample's indices).

    Counts (non-negative integers, as Table I's are) are packed side by side into one
    integer a run, each in a field wide enough for any sample's sum, so that one sum a
    sample gives them all: the same integers, in a tenth of the time.
    """
    if not all(type(v) is int and v >= 0 for column in columns for v in column):
        return [tuple(sum(map(column.__getitem__, sample)) for column in columns)
                for sample in samples]
    counts = cast(Sequence[Sequence[int]], columns)
    n = len(samples[0]) if samples else 0
    width = max(1, (max((max(c, default=0) for c in counts), default=0) * n).bit_length())
    packed = [sum(v << (width * c) for c, v in enumerate(values))
              for values in zip(*counts, strict=True)]
    mask, shifts = (1 << width) - 1, [width * c for c in range(len(columns))]
    return [tuple((total >> s) & mask for s in shifts)
            for total in (sum(map(packed.__getitem__, sample)) for sample in samples)]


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
