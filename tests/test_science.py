"""Table I's science: exact tests against scipy, paired intervals, recorded draws, the
level breakdown, and the cost models."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from scipy import stats

from hrcplan.costs import CostModel
from hrcplan.domain import scenario_domain
from hrcplan.errors import InputError
from hrcplan.paired import Pairs, binomial_p, fisher_p, mcnemar_p
from hrcplan.render import render_problem
from hrcplan.scenario import load_scenario, parse_scenario
from hrcplan.sweep import Row
from hrcplan.sweep.row import Draw
from hrcplan.sweep.stats import Ratio, paired_bootstrap
from tests.conftest import PAPER

Cli = Callable[..., Any]


@pytest.mark.parametrize(("k", "n"), [(0, 0), (0, 1), (1, 1), (0, 7), (3, 7), (5, 10),
                                      (12, 14), (104, 104), (0, 109), (40, 97), (500, 1003)])
def test_the_exact_binomial_test_is_scipys(k: int, n: int) -> None:
    expected = stats.binomtest(k, n, 0.5).pvalue if n else 1.0
    assert binomial_p(k, n) == pytest.approx(expected, rel=1e-9, abs=1e-300)
    assert mcnemar_p(k, n - k) == binomial_p(k, n) == binomial_p(n - k, n)


@pytest.mark.parametrize(("ours", "runs", "theirs"),
                         [(24, 40, 10), (40, 40, 40), (0, 40, 10), (205, 400, 10),
                          (397, 400, 38), (29, 40, 15), (0, 5, 0), (3, 3, 0), (130, 200, 15)])
def test_fishers_exact_test_is_scipys(ours: int, runs: int, theirs: int) -> None:
    table = [[ours, runs - ours], [theirs, 40 - theirs]]
    assert fisher_p(ours, runs, theirs, 40) == \
        pytest.approx(stats.fisher_exact(table).pvalue, rel=1e-9)


def test_bad_counts_are_refused() -> None:
    with pytest.raises(ValueError):
        binomial_p(3, 2)
    with pytest.raises(ValueError):
        fisher_p(41, 40, 0, 40)


def test_newcombes_interval_is_his_example_and_stays_in_range() -> None:
    # Newcombe (1998), Statistics in Medicine 17, 2635-2650, Table II example (a): 36
    # pairs both, 12 the first only, 2 the second only, 0 neither; method 10: 0.0569,
    # 0.3404.
    low, high = Pairs(36, 12, 2, 0).newcombe()
    assert (round(low / 100, 4), round(high / 100, 4)) == (0.0569, 0.3404)
    for pairs in (Pairs(40, 0, 0, 0), Pairs(0, 40, 0, 0), Pairs(0, 0, 0, 40),
                  Pairs(3, 17, 1, 19), Pairs(0, 0, 5, 0)):
        low, high = pairs.newcombe()
        assert -100 <= low <= pairs.difference() <= high <= 100
    assert Pairs(0, 0, 0, 0).newcombe() == (-100.0, 100.0)


def test_the_paired_bootstrap_keeps_the_pairs() -> None:
    first = Ratio([1, 3, 0, 2, 5, 1], [1] * 6)
    shifted = Ratio([3, 5, 2, 4, 7, 3], [1] * 6)  # each run two more than its pair
    other = Ratio([0, 4, 1, 1, 6, 2], [1] * 6)
    ci = paired_bootstrap({"same": (first, first), "shift": (first, shifted),
                           "other": (first, other)}, 6)
    assert ci["same"] == [0.0, 0.0] and ci["shift"] == [2.0, 2.0]
    assert ci["other"][0] < 0 < ci["other"][1]
    assert paired_bootstrap({"shift": (first, shifted)}, 0) == {"shift": [0.0, 0.0]}


def test_a_rows_draw_and_busy_times_round_trip_and_a_bad_draw_is_refused() -> None:
    data = {"key": "1a/0000", "spec": "x", "group": "1a", "model": False, "seed": 3,
            "success": True, "replans": 0, "executed": 3, "failed": 0,
            "assigned": {"human": 3}, "succeeded": {"human": 3},
            "first_replan_assigned": None, "makespan": 70.0, "planner_time_s": 0.1,
            "ended": "goal reached",
            "draw": {"index": 0, "component": "knowledge", "level": 10.0, "at": 65.5},
            "busy": {"human": 70.0, "robot": 0}}
    row = Row.from_json(data)
    assert row.draw == Draw(0, "knowledge", 10.0, 65.5) and row.idle("robot") == 70.0
    assert Row.from_json(row.to_json()) == row
    for bad in ({"index": -1, "component": None, "level": None, "at": None},
                {"index": 0, "level": 1}, {"index": 0, "component": 3, "level": 1, "at": 0}):
        with pytest.raises(ValueError):
            Row.from_json({**data, "draw": bad})


def test_table1_pairs_its_cases_records_its_draws_and_breaks_them_down(
        cli: Cli, tmp_path: Path) -> None:
    out = tmp_path / "out"
    result = cli("sweep", "table1", "--runs", "3", "--seed", "2", "--scenario", PAPER,
                 "--extended", "--out", out, "--json")
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    for case in ("1b", "1c", "1d", "2b", "2c", "2d"):
        paired = data[case]["paired"]
        assert paired["against"] == f"{case[0]}a" and paired["draws"] == 3
        assert sum(paired[k] for k in ("both", "model_only", "baseline_only", "neither")) == 3
        low, high = paired["success_diff_ci"]
        assert low <= paired["success_diff"] <= high and 0 < paired["mcnemar_p"] <= 1
    assert all("paired" not in data[c] and "vs_paper" in data[c] for c in ("1a", "2a"))
    assert 0 < data["2a"]["vs_paper"]["fisher_p"] <= 1
    rows = [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()]
    assert len(rows) == 24 and all(set(r["draw"]) == {"index", "component", "level", "at"}
                                   for r in rows)
    by_index = {(r["group"][0], r["draw"]["index"]): r["draw"] for r in rows}
    assert all(r["draw"] == by_index[(r["group"][0], r["draw"]["index"])] for r in rows)
    assert all(r["draw"]["level"] == 10 for r in rows if r["group"][0] == "1")
    levels = (out / "levels.csv").read_text().splitlines()
    assert levels[0].startswith("case,component,level,runs,success_rate,success_ci_lo")
    assert sum(int(line.split(",")[3]) for line in levels[1:]) == 24
    assert (out / "levels.png").read_bytes()[:4] == b"\x89PNG"
    shown = cli("sweep", "table1", "--runs", "3", "--seed", "2", "--scenario", PAPER,
                "--extended", "--out", out, "--resume", "--by", "window")
    assert shown.exit_code == 0 and "Paired on the same draws" in shown.output
    assert "by the drawn window" in shown.output
    wrong = cli("sweep", "table1", "--by", "colour", "--out", tmp_path / "x")
    assert wrong.exit_code == 2 and "choose one of level, component, window" in wrong.output


def test_the_expected_cost_model_prices_failure_as_expected_attempts() -> None:
    linear, expected = CostModel.LINEAR, CostModel.EXPECTED
    assert [linear.cost(v, 10) for v in (0, 3.5, 10)] == [0, 3.5, 10]
    assert [expected.cost(v, 10) for v in (0, 5, 9, 10, 12)] == [0, 10, 90, 100, 100]
    assert expected.cost(0.01, 10) == pytest.approx(0.01, rel=1e-3)  # as linear near 0
    assert expected.cost(9.5, 10) == 100  # bounded at max_cost squared


def test_a_scenario_chooses_its_cost_model_and_the_problem_carries_it(tmp_path: Path) -> None:
    text = PAPER.read_text()
    linear = load_scenario(PAPER)
    assert linear.cost_model is CostModel.LINEAR
    expected = parse_scenario(PAPER, "cost_model: expected\n" + text)
    assert expected.cost_model is CostModel.EXPECTED
    domain = scenario_domain(linear)
    plain, mapped = (render_problem(s, domain) for s in (linear, expected))
    assert "(= (knowledge human) 1)" in plain
    assert "(= (knowledge human) 1.111111)" in mapped
    # Only the human's one value above 0 is priced otherwise.
    assert mapped.replace("human) 1.111111)", "human) 1)") == plain
    with pytest.raises(InputError, match=r"cost_model.*choose from linear, expected"):
        parse_scenario(PAPER, "cost_model: quadratic\n" + text)
