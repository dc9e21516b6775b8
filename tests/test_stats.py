"""The sweeps' statistics against references: scipy's bootstrap, statsmodels' Wilson."""

from __future__ import annotations

import json
import random

import numpy as np
import pytest
from scipy.stats import bootstrap as scipy_bootstrap
from statsmodels.stats.proportion import proportion_confint

from hrcplan.sweep import Ending, Row, Tally
from hrcplan.sweep.row import params
from hrcplan.sweep.stats import (
    BOOTSTRAP_RESAMPLES,
    BOOTSTRAP_SEED,
    Aggregate,
    Point,
    Ratio,
    bootstrap,
    pct,
    resampled,
    summarize,
    wilson,
)

RESAMPLES = 20_000


def _data(n: int, seed: int) -> list[float]:
    draw = random.Random(seed)
    return [float(draw.randint(0, 6)) for _ in range(n)]


@pytest.mark.parametrize(("n", "seed"), [(40, 1), (25, 2), (100, 3)])
def test_the_bootstrap_of_a_mean_agrees_with_scipys_percentile_bootstrap(n: int,
                                                                          seed: int) -> None:
    data = _data(n, seed)
    ours = bootstrap({"mean": Ratio(data, [1.0] * n)}, n, resamples=RESAMPLES)["mean"]
    theirs = scipy_bootstrap((np.array(data),), np.mean, n_resamples=RESAMPLES,
                             method="percentile", confidence_level=0.95,
                             rng=np.random.default_rng(seed)).confidence_interval
    # The resamples differ: the bounds agree to a small share of the standard error.
    error = float(np.std(data)) / n ** 0.5
    assert ours[0] == pytest.approx(theirs.low, abs=0.1 * error + 0.01)
    assert ours[1] == pytest.approx(theirs.high, abs=0.1 * error + 0.01)


def test_the_bootstrap_of_a_pooled_share_agrees_with_scipys() -> None:
    draw = random.Random(7)
    wholes = [float(draw.randint(5, 20)) for _ in range(60)]
    parts = [float(draw.randint(0, int(w))) for w in wholes]

    def share(p: np.ndarray, w: np.ndarray, axis: int = -1) -> np.ndarray:
        return np.asarray(100.0 * p.sum(axis=axis) / w.sum(axis=axis))

    ours = bootstrap({"share": Ratio(parts, wholes, 100.0)}, len(parts),
                     resamples=RESAMPLES)["share"]
    theirs = scipy_bootstrap((np.array(parts), np.array(wholes)), share, paired=True,
                             n_resamples=RESAMPLES, method="percentile",
                             rng=np.random.default_rng(7)).confidence_interval
    assert ours == pytest.approx([theirs.low, theirs.high], abs=0.5)


def test_the_bootstrap_is_fixed_by_its_seed_and_empty_without_runs() -> None:
    data = _data(30, 4)
    mean = {"mean": Ratio(data, [1.0] * 30)}
    assert bootstrap(mean, 30) == bootstrap(mean, 30)
    assert bootstrap(mean, 30, seed="another") != bootstrap(mean, 30)
    assert bootstrap(mean, 0) == {"mean": [0.0, 0.0]}
    low, high = bootstrap(mean, 30)["mean"]
    assert low <= sum(data) / 30 <= high


@pytest.mark.parametrize("n", [1, 2, 3, 40, 127, 128, 200, 255, 256, 257, 600])
def test_the_bulk_draws_are_randranges_draws(n: int) -> None:
    expected = random.Random("seed")
    assert resampled(random.Random("seed"), n, 30) == \
        [[expected.randrange(n) for _ in range(n)] for _ in range(30)]


def _bootstrap_by_definition(ratios: dict[str, Ratio], n: int) -> dict[str, list[float]]:
    """The bootstrap drawn one index at a time, each statistic from its own sums."""
    draws = random.Random(BOOTSTRAP_SEED)
    samples = [[draws.randrange(n) for _ in range(n)] for _ in range(BOOTSTRAP_RESAMPLES)]
    result = {}
    for name, ratio in ratios.items():
        values = sorted(ratio.value(sum(ratio.parts[i] for i in sample),
                                    sum(ratio.wholes[i] for i in sample)) for sample in samples)
        result[name] = [round(values[25], 2), round(values[974], 2)]
    return result


@pytest.mark.parametrize("n", [7, 200, 300])
def test_the_bootstrap_is_the_same_as_drawn_one_index_at_a_time(n: int) -> None:
    draw = random.Random(n)
    counts = [draw.randint(0, 9) for _ in range(n)]
    wholes = [draw.randint(0, 12) for _ in range(n)]
    ratios = {"mean": Ratio(counts, [1] * n), "share": Ratio(counts, wholes, percent=True),
              "scaled": Ratio(wholes, counts, 100.0),
              "float mean": Ratio([c / 3 for c in counts], [1.0] * n)}
    assert bootstrap(ratios, n) == _bootstrap_by_definition(ratios, n)


@pytest.mark.parametrize("n", [1, 2, 5, 10, 40, 163, 1000])
def test_wilson_is_statsmodels_wilson(n: int) -> None:
    for successes in sorted({0, 1, n // 3, n // 2, n - 1, n} - {-1}):
        low, high = proportion_confint(successes, n, alpha=0.05, method="wilson")
        assert wilson(successes, n) == pytest.approx(
            [round(100 * low, 2), round(100 * high, 2)], abs=1e-12)


def test_wilson_unrounded_agrees_with_statsmodels_to_1e_12() -> None:
    """Our formula before rounding: the same numbers as statsmodels to 1e-12."""
    from hrcplan.sweep.stats import Z95

    for n in (3, 17, 40, 250):
        for successes in range(n + 1):
            p, z2 = successes / n, Z95 * Z95
            centre = (p + z2 / (2 * n)) / (1 + z2 / n)
            half = Z95 / (1 + z2 / n) * (p * (1 - p) / n + z2 / (4 * n * n)) ** 0.5
            low, high = proportion_confint(successes, n, alpha=0.05, method="wilson")
            assert abs(max(0.0, centre - half) - low) < 1e-12
            assert abs(min(1.0, centre + half) - high) < 1e-12


def _tally(success: bool, replans: int, failed: int, human: int, robot: int) -> Tally:
    return Tally(success, replans, human + robot, failed, {"human": human, "robot": robot},
                 {"human": human - failed, "robot": robot})


def test_summarize_by_hand() -> None:
    tallies = [_tally(True, 0, 0, 3, 3), _tally(False, 3, 2, 4, 1), _tally(True, 1, 1, 2, 6)]
    summary = summarize(tallies, ["human", "robot"])
    assert (summary.runs, summary.success_rate, summary.replans) == (3, 66.67, 1.33)
    assert summary.failed_pct == pct(3, 19)
    assert summary.assigned_pct == {"human": pct(9, 19), "robot": pct(10, 19)}
    assert summary.success_ci == wilson(2, 3)
    assert Aggregate.from_json(summary.to_json()) == summary
    point = Point((("sigma", 1.0), ("delay", 5.0)), summary)
    assert Point.from_json(point.to_json()) == point and point.number("delay") == 5.0


LINE = ('{"key": "g model=True/0000", "spec": "7a7fd0847d07721e", "group": "g model=True", '
        '"scenario": "../paper.yaml", "model": true, "case": 1, "seed": 11, "success": false, '
        '"replans": 5, "executed": 8, "failed": 3, "assigned": {"robot": 5, "human": 3}, '
        '"succeeded": {"robot": 5, "human": 0}, "first_replan_assigned": null, '
        '"makespan": 240.0, "planner_time_s": 0.057108, "ended": "replan limit reached (5 '
        'replans) and another was needed: human failed"}')


def test_a_row_writes_the_json_it_read() -> None:
    row = Row.from_json(json.loads(LINE))
    assert json.dumps(row.to_json()) == LINE
    assert row.ended is Ending.REPLAN_LIMIT and row.tally.failed == 3
    assert row.params == (("scenario", "../paper.yaml"), ("model", True), ("case", 1))
    last = json.loads(LINE.replace('"model": true, "case": 1', '"case": 1, "model": true'))
    assert Row.from_json(last).params == (("scenario", "../paper.yaml"), ("case", 1))
    assert list(Row.from_json(last).to_json()) == list(last)


@pytest.mark.parametrize("edit", [
    ('"success": false', '"success": 0'), ('"replans": 5', '"replans": true'),
    ('"human": 3}', '"human": 3.5}'), ('"key": "g model=True/0000", ', ''),
    ('"ended": "replan', '"ended": 1, "x": "replan'),
])
def test_a_row_of_other_types_is_refused(edit: tuple[str, str]) -> None:
    with pytest.raises(ValueError):
        Row.from_json(json.loads(LINE.replace(*edit)))


def test_endings_from_the_controllers_words() -> None:
    assert Ending.of("goal reached") is Ending.GOAL_REACHED
    assert Ending.of("no plan at t=3: kairos found none") is Ending.NO_PLAN
    assert Ending.of("replan limit reached (5 replans) and ...") is Ending.REPLAN_LIMIT
    assert Ending.of("stopped by the world") is Ending.STOPPED


def test_trailing_model_and_sensing_are_the_rows_own() -> None:
    assert params([("a", 1), ("model", True), ("sensing", "noisy")]) == (("a", 1),)
    assert params([("model", True), ("a", 1)]) == (("model", True), ("a", 1))
