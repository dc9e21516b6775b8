"""Experiments about a team: the humans named, whom each run's event hits, their shares."""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from hrcplan.controller import Ending
from hrcplan.errors import InputError
from hrcplan.experiments import case_draw, fig5_specs, grid_specs, table1_specs
from hrcplan.scenario import load_scenario
from hrcplan.sweep import Row
from hrcplan.sweep.row import Tally
from hrcplan.teams import team_shares
from tests.conftest import PAPER, PROBLEMS

Cli = Callable[..., Any]
TEAM = PROBLEMS / "team.yaml"
HUMANS = ("alice", "bob")


def test_one_human_named_draws_the_runs_of_before() -> None:
    """A single --human draws no human: the same specs, with no parameter saying whom."""
    alone = table1_specs(PAPER, 4, 1, "kairos", 30)
    assert table1_specs(PAPER, 4, 1, "kairos", 30, human=["human"]) == alone
    assert all(not any(k == "human" for k, _ in s.params) for s in alone)
    alice = table1_specs(TEAM, 4, 1, "kairos", 30, human="alice")
    assert table1_specs(TEAM, 4, 1, "kairos", 30, human=["alice"]) == alice


def test_each_run_of_a_team_hits_a_drawn_human_on_the_cases_own_draws() -> None:
    scenario = load_scenario(TEAM)
    specs = table1_specs(TEAM, 12, 1, "kairos", 30, human=HUMANS)
    alice = {s.key: s for s in table1_specs(TEAM, 12, 1, "kairos", 30, human="alice")}
    hit: dict[str, set[tuple[str, str]]] = {}
    for spec in specs:
        event, = spec.events
        assert dict(spec.params)["human"] == event.agent in HUMANS
        same = alice[spec.key].events[0]  # when and what: the draws of one human named
        assert (event.at, event.changes, spec.seed) == (same.at, same.changes,
                                                        alice[spec.key].seed)
        hit.setdefault(spec.key.split("/")[1], set()).add((spec.group[0], event.agent))
    assert {a for pairs in hit.values() for _, a in pairs} == set(HUMANS)
    for pairs in hit.values():  # a and b of a case: the same human
        assert len({a for case, a in pairs if case == "1"}) == 1
    assert table1_specs(TEAM, 12, 1, "kairos", 30, human=HUMANS) == specs  # reproducible
    assert case_draw(2, scenario, 1, 3, human=HUMANS) == case_draw(2, scenario, 1, 3,
                                                                   human=list(HUMANS))


def test_fig5_and_grids_draw_the_human_too(tmp_path: Path) -> None:
    specs = fig5_specs(TEAM, [0.0, 5.0], 6, 1, "kairos", 30, human=HUMANS)
    assert {s.events[0].agent for s in specs} == set(HUMANS)
    assert all(dict(s.params)["human"] == s.events[0].agent for s in specs)
    grid = tmp_path / "grid.yaml"
    grid.write_text(f"scenarios: [{TEAM}]\nruns: 6\nhumans: all\nvary:\n  case: [2]\n")
    runs, config = grid_specs(grid)
    assert config["humans"] == {str(TEAM): list(HUMANS)}
    assert {s.events[-1].agent for s in runs} == set(HUMANS)
    grid.write_text(f"scenarios: [{TEAM}]\nhumans: [alice, robot]\nvary:\n  case: [2]\n")
    with pytest.raises(InputError, match=r"humans\[1\].*'robot' is not a human of"):
        grid_specs(grid)
    grid.write_text(f"scenarios: [{TEAM}]\nvary:\n  case: [2]\n")
    with pytest.raises(InputError, match="several humans"):
        grid_specs(grid)


def _row(hit: str, assigned: dict[str, int], succeeded: dict[str, int]) -> Row:
    tally = Tally(True, 0, sum(assigned.values()), 0, assigned, succeeded)
    return Row("1b/0000", "", "1b", (("human", hit),), True, None, 1, tally, None, 0.0, 0.0,
               Ending.GOAL_REACHED, "goal reached")


def test_team_shares_count_the_struck_human_the_others_and_all() -> None:
    rows = [_row("alice", {"robot": 4, "alice": 1, "bob": 3}, {"robot": 4, "alice": 0, "bob": 3}),
            _row("bob", {"robot": 5, "alice": 3, "bob": 0}, {"robot": 5, "alice": 3, "bob": 0})]
    shares = team_shares(rows, HUMANS)
    assert shares.hits == {"alice": 1, "bob": 1}
    assert shares.struck_assigned_pct == 6.25  # alice's 1 and bob's 0 of 16
    assert shares.others_assigned_pct == 37.5  # bob's 3 and alice's 3
    assert shares.team_assigned_pct == 43.75
    assert shares.struck_succeeded_pct == 0.0 and shares.team_succeeded_pct == 40.0
    lo, hi = shares.team_assigned_ci
    assert lo <= shares.team_assigned_pct <= hi


def test_table1_of_the_team_scenario(cli: Cli, tmp_path: Path) -> None:
    result = cli("sweep", "table1", "--scenario", "team", "--humans", "all", "--runs", "3",
                 "--workers", "1", "--json", "--out", tmp_path / "o")
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    for case in ("1a", "1b", "2a", "2b"):
        team = data[case]["team"]
        assert team["humans"] == list(HUMANS) and sum(team["hits"].values()) == 3
        assert team["team_assigned_pct"] == pytest.approx(
            sum(data[case]["assigned_pct"][h] for h in HUMANS), abs=0.02)
        assert data[case]["paper"]["assigned_pct"].keys() == {"humans", "others"}
    config = json.loads((tmp_path / "o" / "sweep.json").read_text())
    assert config["humans"] == list(HUMANS) and "human" not in config
    runs = (tmp_path / "o" / "runs.csv").read_text().splitlines()
    assert runs[0].split(",")[2] == "human"  # whom each run's event hit
    assert "team_struck_assigned_pct" in (tmp_path / "o" / "table1.csv").read_text()


@pytest.mark.parametrize(("extra", "says"), [
    (("--human", "alice", "--humans", "all"), "not both"),
    (("--humans", "bob"), "--humans: 'bob'; give --humans all"),
    (("--human", "alice", "--human", "alice"), "alice given more than once"),
    (("--human", "robot"), "--human: 'robot' is not a human agent"),
])
def test_the_humans_named_are_checked(cli: Cli, tmp_path: Path, extra: tuple[str, ...],
                                      says: str) -> None:
    result = cli("sweep", "table1", "--scenario", "team", "--runs", "1", *extra,
                 "--out", tmp_path / "o")
    assert result.exit_code == InputError.exit_code
    assert says in " ".join(result.stderr.split())


# -- --planner-cmd with --plan-format ipc ----------------------------------------------


def _fast_downward_script(tmp_path: Path, to_stdout: bool) -> Path:
    """A user's wrapper around the installed Fast Downward: the plan in the file it is
    given (PLAN), or, with ``to_stdout``, printed as its only output (its log discarded)."""
    from hrcplan.process import package_file

    driver = package_file("up_fast_downward", "downward", "fast-downward.py")
    script = tmp_path / ("fd-stdout.sh" if to_stdout else "fd-file.sh")
    run = f'"{sys.executable}" "{driver}" --alias seq-opt-lmcut'
    body = (f'{run} --plan-file sas_plan "$1" "$2" >/dev/null && cat sas_plan' if to_stdout
            else f'{run} --plan-file "$1" "$2" "$3"')
    script.write_text(f"#!/bin/sh\n{body}\n")
    script.chmod(0o755)
    return script


def test_an_ipc_planner_plugged_in_plans_as_its_adapter(cli: Cli, tmp_path: Path,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    own = cli("plan", PAPER, "--planner", "fast-downward", "--json")
    assert own.exit_code == 0, own.output
    expected = json.loads(own.stdout)
    _fast_downward_script(tmp_path, False)
    monkeypatch.chdir(tmp_path)  # a path relative to where the command runs
    for template in ("./fd-file.sh PLAN DOMAIN PROBLEM",
                     f"{_fast_downward_script(tmp_path, True)} DOMAIN PROBLEM"):
        result = cli("plan", PAPER, "--planner-cmd", template, "--plan-format", "ipc", "--json")
        assert result.exit_code == 0, result.output
        data = json.loads(result.stdout)
        assert data["valid"] is True and data["planner"].startswith("fd-")
        assert (data["cost"], data["actions"]) == (expected["cost"], expected["actions"])


def test_an_ipc_plan_read_as_popf_or_garbage_read_as_ipc_is_unreadable(
        cli: Cli, tmp_path: Path) -> None:
    from hrcplan.errors import PlanParseError

    stdout = f"{_fast_downward_script(tmp_path, True)} DOMAIN PROBLEM"
    result = cli("plan", PAPER, "--planner-cmd", stdout, "--plan-format", "popf")
    assert result.exit_code != 0 and "fd-stdout.sh" in result.stderr
    chatter = tmp_path / "chatter.sh"
    chatter.write_text("#!/bin/sh\necho 'searching...'\necho '(move robot wp1 wp3)'\n")
    chatter.chmod(0o755)
    result = cli("plan", PAPER, "--planner-cmd", f"{chatter} DOMAIN PROBLEM",
                 "--plan-format", "ipc")
    assert result.exit_code == PlanParseError.exit_code
    assert "searching..." in result.stderr
    result = cli("plan", PAPER, "--planner-cmd", stdout, "--plan-format", "pddl")
    assert result.exit_code == 2 and "'pddl': choose one of popf, ipc" in result.stderr
