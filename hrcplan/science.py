"""What Table I's runs say beyond its columns: each model case against its baseline on the
same draws, our rates against the paper's, the time runs take, and the cases broken down
by what was drawn (the component, its level, when it changed).

Percentages of actions are pooled over the runs of a group (summed, then divided), as
Table I's are; a run's "assigned" actions are those dispatched to an agent.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, cast

from hrcplan.paired import Pairs, fisher_p, mcnemar_p
from hrcplan.sweep import Row, pct, wilson
from hrcplan.sweep.row import Draw
from hrcplan.sweep.stats import Interval, Ratio, bootstrap, paired_bootstrap

PAPER_RUNS = 40
WINDOW_BIN = 10.0
"""Case 1's change times are broken down in bins of this much simulated time (the paper
scenario's human acts over 0-10, 10-60 and 60-70)."""


def _key_index(row: Row) -> str:
    """The draw's index in a run's key (``1b/0007`` -> ``0007``): a and b share it."""
    return row.key.rsplit("/", 1)[-1]


def _humans_share(rows: Sequence[Row], humans: Sequence[str], kind: str) -> Ratio:
    """The named humans' share of the actions assigned (or succeeded), pooled over rows."""
    counts = [r.tally.assigned if kind == "assigned" else r.tally.succeeded for r in rows]
    return Ratio([sum(c.get(h, 0) for h in humans) for c in counts],
                 [sum(c.values()) for c in counts], percent=True)


def _ratios(rows: Sequence[Row], humans: Sequence[str]) -> dict[str, Ratio]:
    """The per-run statistics a paired comparison takes the difference of."""
    n = len(rows)
    return {"replans": Ratio([r.tally.replans for r in rows], [1] * n),
            "failed_pct": Ratio([r.tally.failed for r in rows],
                                [r.tally.executed for r in rows], percent=True),
            "human_assigned_pct": _humans_share(rows, humans, "assigned"),
            "human_succeeded_pct": _humans_share(rows, humans, "succeeded"),
            "makespan": Ratio([r.makespan for r in rows], [1] * n)}


def paired(model: Sequence[Row], baseline: Sequence[Row], humans: Sequence[str],
           against: str) -> dict[str, object]:
    """``model``'s runs against ``baseline``'s (case ``against``) on the same draws: the
    success counts, McNemar's exact p, the success difference with Newcombe's interval,
    and the differences (model - baseline) of the other statistics with paired bootstrap
    intervals. Only draws both cases ran are compared."""
    by_index = {_key_index(r): r for r in baseline}
    pairs = [(r, by_index[_key_index(r)]) for r in model if _key_index(r) in by_index]
    mine, theirs = [m for m, _ in pairs], [b for _, b in pairs]
    counts = Pairs(sum(m.tally.success and b.tally.success for m, b in pairs),
                   sum(m.tally.success and not b.tally.success for m, b in pairs),
                   sum(b.tally.success and not m.tally.success for m, b in pairs),
                   sum(not (m.tally.success or b.tally.success) for m, b in pairs))
    ours, base = _ratios(mine, humans), _ratios(theirs, humans)
    intervals = paired_bootstrap({k: (base[k], ours[k]) for k in ours}, len(pairs))
    everything = list(range(len(pairs)))
    low, high = counts.newcombe()
    result: dict[str, object] = {
        "against": against, "draws": counts.n, "both": counts.both,
        "model_only": counts.first_only, "baseline_only": counts.second_only,
        "neither": counts.neither,
        "mcnemar_p": mcnemar_p(counts.first_only, counts.second_only),
        "success_diff": round(counts.difference(), 2),
        "success_diff_ci": [round(low, 2), round(high, 2)]}
    for name in ours:
        diff = ours[name].unrounded(*_sums(ours[name], everything)) - \
            base[name].unrounded(*_sums(base[name], everything))
        result[f"{name}_diff"] = round(diff, 2)
        result[f"{name}_diff_ci"] = intervals[name]
    return result


def _sums(ratio: Ratio, sample: Sequence[int]) -> tuple[float, float]:
    return (sum(map(ratio.parts.__getitem__, sample)),
            sum(map(ratio.wholes.__getitem__, sample)))


def against_paper(rows: Sequence[Row], paper_rate: float) -> dict[str, object]:
    """Fisher's exact test of our success rate against the paper's over its 40 runs."""
    successes = sum(r.tally.success for r in rows)
    theirs = round(paper_rate * PAPER_RUNS / 100)
    return {"successes": successes, "runs": len(rows), "paper_successes": theirs,
            "paper_runs": PAPER_RUNS,
            "fisher_p": fisher_p(successes, len(rows), theirs, PAPER_RUNS)}


def timing(rows: Sequence[Row], agents: Sequence[str]) -> dict[str, object]:
    """The makespan of the runs (all, and the successful ones) and each agent's idle time
    (simulated time in no action, of runs that recorded it), means with 95% bootstrap
    intervals."""
    n = len(rows)
    idle = [r for r in rows if r.busy is not None]
    ratios = {"makespan": Ratio([r.makespan for r in rows], [1] * n),
              "successes": Ratio([r.makespan * r.tally.success for r in rows],
                                 [int(r.tally.success) for r in rows])}
    per_agent = {a: Ratio([r.idle(a) or 0.0 for r in idle], [1] * len(idle)) for a in agents}
    ci = bootstrap(ratios, n)
    idle_ci = bootstrap(per_agent, len(idle))
    everything, kept = list(range(n)), list(range(len(idle)))
    successes = sum(r.tally.success for r in rows)
    return {
        "makespan": round(ratios["makespan"].unrounded(*_sums(ratios["makespan"],
                                                              everything)), 2),
        "makespan_ci": ci["makespan"],
        "makespan_successes": round(ratios["successes"].unrounded(
            *_sums(ratios["successes"], everything)), 2) if successes else None,
        "makespan_successes_ci": ci["successes"] if successes else None,
        "idle": {a: round(r.unrounded(*_sums(r, kept)), 2) for a, r in per_agent.items()},
        "idle_ci": idle_ci, "idle_runs": len(idle)}


def analysed(data: Mapping[str, object], groups: Mapping[str, Sequence[Row]],
             agents: Sequence[str], humans: Sequence[str]) -> dict[str, dict[str, Any]]:
    """Table I's JSON (``data``, per case) with, added to each case: ``timing``; to each
    case with a paper row, ``vs_paper``; to each model case (b, c, d), ``paired`` against
    its a case."""
    from hrcplan.experiments import PAPER_TABLE1

    out: dict[str, dict[str, Any]] = {}
    for case, values in data.items():
        rows = groups[case]
        extra: dict[str, object] = {"timing": timing(rows, agents)}
        if case in PAPER_TABLE1:
            extra["vs_paper"] = against_paper(rows, PAPER_TABLE1[case].success_rate)
        baseline = f"{case[:-1]}a"
        if case != baseline and baseline in groups:
            extra["paired"] = paired(rows, groups[baseline], humans, baseline)
        out[case] = {**cast(Mapping[str, object], values), **extra}
    return out


# -- breakdowns by the draw ---------------------------------------------------------

BY = ("level", "component", "window")
"""What ``--by`` breaks Table I down by."""


def _window(draw: Draw) -> str:
    """The bin of a change time, e.g. ``60-70``."""
    at = draw.at or 0.0
    start = WINDOW_BIN * int(at // WINDOW_BIN)
    return f"{start:g}-{start + WINDOW_BIN:g}"


LABELS: dict[str, Callable[[Draw], tuple[tuple[str, object], ...]]] = {
    "level": lambda d: (("level", d.level),),
    "component": lambda d: (("component", d.component),),
    "window": lambda d: (("window", _window(d)),),
    "levels": lambda d: (("component", d.component), ("level", d.level)),
}
"""How each breakdown labels a run by its draw (``levels``: levels.csv's)."""


@dataclass(frozen=True)
class Slice:
    """The runs of one case whose draws share a label: Table I's columns over them, the
    humans' shares pooled, and the makespan's mean (None: no successful run)."""

    case: str
    label: tuple[tuple[str, object], ...]
    runs: int
    success_rate: float
    success_ci: Interval
    replans: float
    failed_pct: float
    human_assigned_pct: float
    human_succeeded_pct: float
    makespan: float
    makespan_successes: float | None

    def to_json(self) -> dict[str, object]:
        data = asdict(self)
        del data["label"]
        return {"case": self.case, **dict(self.label), **{k: v for k, v in data.items()
                                                          if k != "case"}}


def _slice(case: str, label: tuple[tuple[str, object], ...], rows: Sequence[Row],
           humans: Sequence[str]) -> Slice:
    n, wins = len(rows), [r for r in rows if r.tally.success]
    assigned, succeeded = (_humans_share(rows, humans, k) for k in ("assigned", "succeeded"))
    return Slice(case, label, n, pct(len(wins), n), wilson(len(wins), n),
                 round(sum(r.tally.replans for r in rows) / n, 2),
                 pct(sum(r.tally.failed for r in rows), sum(r.tally.executed for r in rows)),
                 pct(sum(assigned.parts), sum(assigned.wholes)),
                 pct(sum(succeeded.parts), sum(succeeded.wholes)),
                 round(sum(r.makespan for r in rows) / n, 2),
                 round(sum(r.makespan for r in wins) / len(wins), 2) if wins else None)


def breakdown(groups: Mapping[str, Sequence[Row]], draws: Mapping[str, Draw | None],
              humans: Sequence[str], by: str) -> list[Slice]:
    """Each case's runs by their draws' label (see LABELS), labels in order."""
    label = LABELS[by]
    slices = []
    for case, rows in groups.items():
        parts: dict[tuple[tuple[str, object], ...], list[Row]] = {}
        for row in rows:
            draw = draws.get(row.key) or row.draw
            if draw is not None:
                parts.setdefault(label(draw), []).append(row)
        slices += [_slice(case, key, parts[key], humans)
                   for key in sorted(parts, key=lambda k: [_order(v) for _, v in k])]
    return slices


def _order(value: object) -> tuple[float, str]:
    if isinstance(value, str) and value[:1].isdigit():  # a window: by its start
        return float(value.split("-")[0]), value
    return (float(value), "") if isinstance(value, int | float) else (0.0, str(value))


def draw_levels(slices: Sequence[Slice], path: Path, cases: Sequence[str] = ("2a", "2b")
                ) -> None:
    """The threshold picture as a PNG in ``path``: per drawn level (``slices`` by level),
    the success rate (with its Wilson interval) and the humans' share of the actions
    assigned, of ``cases``."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    from hrcplan.files import write_whole

    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    for at, (case, marker) in enumerate(zip(cases, "os^v", strict=False)):
        mine = [s for s in slices if s.case == case]
        if not mine:
            continue
        colour = f"C{at}"
        # b's error bars a little to the right of a's, so that both show.
        levels = [float(dict(s.label)["level"]) + 0.12 * at  # type: ignore[arg-type]
                  for s in mine]
        rates = [s.success_rate for s in mine]
        errors = [[r - s.success_ci[0] for r, s in zip(rates, mine, strict=True)],
                  [s.success_ci[1] - r for r, s in zip(rates, mine, strict=True)]]
        left.errorbar(levels, rates, yerr=errors, marker=marker, capsize=3, label=case,
                      color=colour)
        right.plot(levels, [s.human_assigned_pct for s in mine], marker=marker,
                   color=colour, label=f"{case} assigned")
        right.plot(levels, [s.human_succeeded_pct for s in mine], marker=marker,
                   color=colour, linestyle="--", label=f"{case} successful")
    left.set_ylabel("success % (95% interval)")
    right.set_ylabel("humans' share of the actions (%)")
    for ax in (left, right):
        ax.set_xlabel("level drawn (a human action fails with probability level/max_cost)",
                      fontsize="small")
        ax.set_ylim(-2, 102)
        ax.grid(alpha=0.3)
        ax.legend(fontsize="small")
    fig.suptitle("Table I's case 2 by the drawn level: without (a) and with (b) the model")
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    plt.close(fig)
    write_whole(path, buffer.getvalue())
