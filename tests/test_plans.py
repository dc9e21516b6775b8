"""Plan parsers on real planner outputs, and scheduling of sequential plans."""

from __future__ import annotations

import pytest

from hrcplan.domain import load_domain
from hrcplan.errors import PlanParseError
from hrcplan.plan import (
    Plan,
    PlanAction,
    lpg_printed_plan,
    parse_lpg,
    parse_popf,
    parse_sequential,
    schedule,
)
from hrcplan.scenario import load_scenario
from tests.conftest import FIXTURES, PAPER

PAPER_SPLIT = [
    (0.0, "grasp", ("human", "blue", "wp4")), (0.0, "move", ("robot", "wp1", "wp3")),
    (10.0, "move", ("human", "wp4", "wp5")), (50.0, "grasp", ("robot", "green", "wp3")),
    (60.0, "place", ("human", "blue", "wp5")), (60.0, "move", ("robot", "wp3", "wp2")),
    (110.0, "place", ("robot", "green", "wp2")),
]


def _starts(plan: Plan) -> list[tuple[float, str, tuple[str, ...]]]:
    return [(a.start, a.name, a.args) for a in plan.actions]


def test_kairos_popf_output() -> None:
    plan = parse_popf((FIXTURES / "kairos-paper.txt").read_text(), "kairos")
    assert plan is not None
    assert _starts(plan) == PAPER_SPLIT
    assert plan.planner_cost == 74.2
    assert plan.makespan == 120.0
    assert {a.agent for a in plan.actions} == {"robot", "human"}


def test_popf_anytime_output_last_complete_plan_wins() -> None:
    text = (FIXTURES / "popf-anytime.txt").read_text()
    plan = parse_popf(text, "optic", finished=False)  # killed while printing a third plan
    assert plan is not None
    assert plan.planner_cost == 74.2
    assert _starts(plan) == PAPER_SPLIT


def test_popf_output_of_a_finished_planner_keeps_its_last_block() -> None:
    text = (FIXTURES / "kairos-paper-m10.txt").read_text()
    plan = parse_popf(text, "kairos", finished=True)
    assert plan is not None and plan.planner_cost == 82.4
    assert {a.agent for a in plan.actions} == {"robot"}


def test_popf_output_without_a_plan() -> None:
    assert parse_popf("; no plan\nSearching...\n", "optic") is None


def test_popf_garbage_inside_a_plan_quotes_the_line() -> None:
    text = ";;;; Solution Found\n0.000: (move robot wp1 wp3)  [50.000]\n10.0: move human\n"
    with pytest.raises(PlanParseError, match=r"optic: cannot read plan line 3: '10.0: move human'"):
        parse_popf(text, "optic")


def test_lpg_plan_file() -> None:
    plan = parse_lpg((FIXTURES / "lpg-paper.txt").read_text(), "lpg")
    assert [(a.name, a.args) for a in plan.actions] == [
        ("move", ("robot", "wp1", "wp3")), ("grasp", ("human", "blue", "wp4")),
        ("move", ("human", "wp4", "wp5")), ("grasp", ("robot", "green", "wp3")),
        ("move", ("robot", "wp3", "wp2")), ("place", ("human", "blue", "wp5")),
        ("place", ("robot", "green", "wp2"))]
    assert plan.actions[0].start == pytest.approx(0.0003)


def test_lpg_stray_parenthesis() -> None:
    plan = parse_lpg("0.0003:   (MOVE ROBOT WP1 WP3) [50.0000])\n", "lpg")
    assert plan.actions == (PlanAction(0.0003, 50.0, "move", ("robot", "wp1", "wp3")),)


def test_lpg_plan_printed_but_not_written() -> None:
    printed = lpg_printed_plan((FIXTURES / "lpg-kitchen-stdout.txt").read_text())
    assert printed is not None
    plan = parse_lpg(printed, "lpg")
    assert len(plan.actions) == 10
    assert plan.actions[0].pddl() == "(walk arm counter board)"
    assert plan.actions[-1].pddl() == "(cook arm carrot stove)"
    assert plan.actions[-1].duration == 40
    assert lpg_printed_plan("no plan here\n") is None


def test_lpg_garbage() -> None:
    with pytest.raises(PlanParseError, match=r"lpg: cannot read plan line 2: 'Segmentation"):
        parse_lpg("0.0003:   (MOVE ROBOT WP1 WP3) [50.0000]\nSegmentation fault\n", "lpg")


def test_fast_downward_plan_files() -> None:
    steps, cost = parse_sequential((FIXTURES / "fd-lama-paper.2.txt").read_text(), "fd")
    assert cost == 73
    assert steps[0] == ("grasp", ("human", "blue", "wp4"))
    assert len(steps) == 7
    with pytest.raises(PlanParseError, match=r"expected '\(action args\)'"):
        parse_sequential("(move robot wp1 wp3)\nmove robot\n", "fd")


def test_sequential_plan_becomes_a_parallel_schedule() -> None:
    domain = load_domain(load_scenario(PAPER).domain_dir)
    steps, cost = parse_sequential((FIXTURES / "fd-lama-paper.2.txt").read_text(), "fd")
    plan = schedule(steps, domain, "fd", cost)
    # Each agent's actions follow one another, SEPARATION apart; the two agents
    # run side by side.
    assert [(round(a.start, 6), a.name, a.args) for a in plan.actions] == [
        (0.0, "grasp", ("human", "blue", "wp4")), (0.0, "move", ("robot", "wp1", "wp3")),
        (10.01, "move", ("human", "wp4", "wp5")), (50.01, "grasp", ("robot", "green", "wp3")),
        (60.02, "place", ("human", "blue", "wp5")), (60.02, "move", ("robot", "wp3", "wp2")),
        (110.03, "place", ("robot", "green", "wp2"))]
    assert plan.makespan == pytest.approx(120.03)
    assert plan.sequence == tuple(steps)


def test_schedule_waits_for_the_actions_it_depends_on() -> None:
    domain = load_domain(load_scenario(PAPER).domain_dir)
    # The robot places the blue box at wp3; only then can the human grasp it there.
    steps = [("grasp", ("robot", "blue", "wp1")), ("move", ("robot", "wp1", "wp3")),
             ("move", ("human", "wp4", "wp3")), ("place", ("robot", "blue", "wp3")),
             ("grasp", ("human", "blue", "wp3"))]
    plan = schedule(steps, domain, "fd")
    start = {(a.name, a.agent): round(a.start, 6) for a in plan.actions}
    assert start[("move", "human")] == 0.0
    assert start[("place", "robot")] == 60.02
    assert start[("grasp", "human")] == 70.03


def test_schedule_rejects_unknown_actions() -> None:
    domain = load_domain(load_scenario(PAPER).domain_dir)
    with pytest.raises(PlanParseError, match=r"action 'fly'"):
        schedule([("fly", ("robot", "wp1"))], domain, "fd")


def test_plan_invariants() -> None:
    with pytest.raises(ValueError, match=r"start order"):
        Plan((PlanAction(5, 1, "a", ("x",)), PlanAction(1, 1, "b", ("x",))))
    with pytest.raises(ValueError, match=r"negative"):
        PlanAction(-1, 1, "a", ("x",))
    with pytest.raises(ValueError, match=r"no agent"):
        PlanAction(0, 1, "a", ())


def test_popf_block_followed_by_search_output_is_whole_even_if_killed() -> None:
    block = (FIXTURES / "kairos-paper.txt").read_text()
    plan = parse_popf(block + "b (7.000 | 10.000)", "optic", finished=False)
    assert plan is not None and plan.planner_cost == 74.2
    assert parse_popf(block, "optic", finished=False) is None  # may have been cut short
