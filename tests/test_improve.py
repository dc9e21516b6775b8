"""The allocation-improving search (hrcplan.improve) and its pipeline stage, with the real
planner and VAL."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from hrcplan import pipeline
from hrcplan.improve import improve
from hrcplan.pipeline import Improving, PlanRequest, Portfolio, Solver, planner_named, solve
from hrcplan.plan import Plan, PlanAction
from hrcplan.planners import Kairos, Options
from hrcplan.scenario import load_scenario
from hrcplan.validate import validate
from tests.conftest import PAPER, ROOT

OPTIONS = Options(timeout_s=60, seed=1)


def _team(tmp_path: Path) -> Path:
    """Two boxes, a robot and a human who knows the task less well (bench/family.py's
    2x2): Kairos gives the human all six actions (26); the robot can take a box (22)."""
    data = {
        "name": "team", "domain": str(ROOT / "domains" / "paper"),
        "locations": ["wp1", "wp2", "wp3", "wp4"],
        "agents": [{"name": "robot", "type": "robot", "at": "wp1"},
                   {"name": "human1", "type": "human", "at": "wp3"}],
        "objects": [{"name": "box1", "type": "box", "at": "wp3"},
                    {"name": "box2", "type": "box", "at": "wp4"}],
        "init": ["hand-free robot", "hand-free human1"],
        "goal": ["at box1 wp4", "at box2 wp1"],
        "state": {"agents": {"human1": {"knowledge": 1}}},
    }
    path = tmp_path / "team.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_the_search_gives_the_idle_robot_work_and_val_agrees(tmp_path: Path) -> None:
    scenario = load_scenario(_team(tmp_path))
    alone = solve(scenario, Portfolio(Solver(Kairos(), OPTIONS)))
    assert not alone.plan.for_agent("robot")  # what the search is for
    better = solve(scenario, Improving(Portfolio(Solver(Kairos(), OPTIONS))))
    assert better.planner == "portfolio/kairos+improved"
    assert better.cost < alone.cost - 1
    assert better.plan.for_agent("robot") and better.plan.for_agent("human1")
    request = PlanRequest.of(scenario)
    assert validate(request.domain.text(False), request.problem(),
                    better.plan.to_val()).value == better.cost


def test_the_search_is_deterministic(tmp_path: Path) -> None:
    scenario = load_scenario(_team(tmp_path))
    request = PlanRequest.of(scenario)
    plan = solve(scenario, Solver(Kairos(), OPTIONS)).plan
    first, second = improve(request, plan), improve(request, plan)
    assert first is not None and second is not None
    assert first.to_val() == second.to_val()


@pytest.mark.parametrize("level", [0, 2, 5, 10])
def test_the_papers_plans_are_the_portfolios(level: int) -> None:
    """On two agents the default keeps the portfolio's plans: the paper's, and Table I."""
    scenario = load_scenario(PAPER)
    state = scenario.state.with_agent("human", scenario.state.of("human").with_component(
        "knowledge", float(level), None))
    before = solve(scenario, Portfolio(Solver(Kairos(), OPTIONS)), state=state)
    after = solve(scenario, planner_named("portfolio", OPTIONS), state=state)
    assert after.plan == before.plan and after.planner == before.planner


def test_a_plan_that_is_not_a_sequence_is_left_alone() -> None:
    """A place before its grasp: not a valid sequence, so nothing to improve from."""
    request = PlanRequest.of(load_scenario(PAPER))
    plan = Plan((PlanAction(0, 10, "place", ("human", "blue", "wp4")),
                 PlanAction(1, 10, "grasp", ("human", "blue", "wp4"))))
    assert improve(request, plan) is None


def test_a_plan_val_rejects_keeps_the_planners(tmp_path: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    """Should the in-process model be wrong, VAL's verdict keeps the planner's plan."""
    scenario = load_scenario(_team(tmp_path))
    kairos = Solver(Kairos(), OPTIONS)
    alone = solve(scenario, kairos)
    wrong = Plan((PlanAction(0, 10, "place", ("robot", "box1", "wp4")),))
    monkeypatch.setattr(pipeline, "improve", lambda *args: wrong)
    kept = solve(scenario, Improving(kairos))
    assert kept.plan == alone.plan and kept.planner == "kairos"


def test_a_budget_is_a_number_of_candidates(tmp_path: Path) -> None:
    scenario = load_scenario(_team(tmp_path))
    kairos = Solver(Kairos(), OPTIONS)
    assert solve(scenario, Improving(kairos, iterations=0)).plan == solve(scenario, kairos).plan
    with pytest.raises(ValueError, match="number of candidates"):
        Improving(kairos, iterations=-1)


def test_the_default_improves_a_teams_plan(tmp_path: Path) -> None:
    """Three agents: the default's plan is the search's, cheaper than the portfolio's."""
    path = _team(tmp_path)
    data = yaml.safe_load(path.read_text())
    data["agents"].append({"name": "human2", "type": "human", "at": "wp2"})
    data["init"].append("hand-free human2")
    data["state"]["agents"]["human2"] = {"knowledge": 1}
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    scenario = load_scenario(path)
    alone = solve(scenario, Portfolio(Solver(Kairos(), OPTIONS)))
    default = solve(scenario, planner_named("portfolio", OPTIONS))
    assert default.planner.endswith("+improved") and default.cost < alone.cost - 1
