"""The simulator and the plan controller, on the paper's example and the assembly task."""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from hrcplan.clock import DispatchMode
from hrcplan.controller import Controller
from hrcplan.domain import scenario_domain
from hrcplan.errors import InputError
from hrcplan.messages import Advance, Cancel, Dispatch, Done
from hrcplan.pipeline import PLANNER_NAMES, planner_named
from hrcplan.plan import PlanAction
from hrcplan.planners import Options
from hrcplan.scenario import AgentState, load_scenario
from hrcplan.sensing import Sensing, sensing_of
from hrcplan.simulate import (
    Outcome,
    Reason,
    Run,
    Settings,
    simulate,
    success_probability,
)
from hrcplan.timeline import After, Change, Event, Timeline, load_timeline
from hrcplan.worlds.simulated import SimulatedWorld
from tests.conftest import (
    NOMINAL,
    PAPER,
    PROBLEMS,
    by_agent,
    golden_json,
    golden_text,
    json_actions,
    mask,
    table_actions,
    val_value_on_paper,
)

DISTRACTED = PROBLEMS / "timelines" / "paper-distracted.yaml"
ASSEMBLY = PROBLEMS / "assembly.yaml"
FORGETS = PROBLEMS / "timelines" / "assembly-forgets.yaml"
Cli = Callable[..., Any]


def _run(scenario: Path, timeline: Path | None, model: bool = True, seed: int = 1) -> Run:
    loaded = load_scenario(scenario)
    events = Timeline()
    if timeline is not None:
        events = load_timeline(timeline, loaded, scenario_domain(loaded).actions)
    settings = Settings(sensing=sensing_of(model, None), seed=seed)
    return simulate(loaded, events, planner_named("kairos", Options(timeout_s=60, seed=seed)),
                    settings)


def test_distracted_human_with_the_model_one_replan_and_the_robot_takes_over() -> None:
    run = _run(PAPER, DISTRACTED)
    assert run.success and run.replans == 1
    assert [p.reason for p in run.plans] == [Reason.INITIAL, Reason.STATE_CHANGE]
    # The controller waited for the robot's move to end (t=50) before replanning.
    assert run.plans[1].time == 50.0
    human = [e for e in run.executed if e.agent == "human"]
    assert [e.action.pddl() for e in human] == ["(grasp human blue wp4)",
                                                "(place human blue wp4)"]
    robot_last = [e.action.pddl() for e in run.executed if e.agent == "robot"][-4:]
    assert robot_last == ["(move robot wp2 wp4)", "(grasp robot blue wp4)",
                          "(move robot wp4 wp5)", "(place robot blue wp5)"]
    assert run.failed == 0
    assert run.state_changes[0].time == 10.0 and run.state_changes[0].sensed


def test_distracted_human_without_the_model_fails_after_five_replans() -> None:
    run = _run(PAPER, DISTRACTED, model=False)
    assert not run.success and run.replans == 5
    assert "replan limit" in run.ended
    assert all(p.reason is Reason.FAILURE for p in run.plans[1:])
    failed = [e for e in run.executed if e.outcome is Outcome.FAILED]
    # The human's move to wp5 keeps being assigned and keeps failing (p = 0).
    assert {e.action.pddl() for e in failed} == {"(move human wp4 wp5)"}
    assert len(failed) == 6
    # A failed move changes nothing: every new plan starts the human from wp4.
    for plan in run.plans[1:]:
        first = next(a for a in plan.actions if a.agent == "human")
        assert first.pddl() == "(move human wp4 wp5)"


def test_same_seed_same_run_byte_for_byte(cli: Cli) -> None:
    args = ["simulate", PAPER, "--timeline", DISTRACTED, "--seed", "7"]
    for extra in ([], ["--json"]):
        first, second = cli(*args, *extra), cli(*args, *extra)
        assert first.exit_code == 0, first.output
        assert mask(first.stdout) == mask(second.stdout)  # only planner times differ


def test_a_different_seed_can_change_the_outcomes() -> None:
    loaded = load_scenario(PAPER)
    half = Timeline((Event("human", (Change("motivation", 5),), at=0.0),))
    outcomes = {tuple((e.action.pddl(), e.outcome) for e in simulate(
        loaded, half, planner_named("kairos"), Settings(sensing=Sensing.NONE, seed=s)).executed)
        for s in range(1, 6)}
    assert len(outcomes) > 1


@pytest.mark.parametrize("seed", range(1, 11))
def test_the_nominal_paper_run_has_no_failure(seed: int) -> None:
    run = _run(PAPER, None, seed=seed)
    assert run.success and run.replans == 0 and run.failed == 0
    assert run.assigned()["human"] > 0  # the human still works: nominal values are costs


def test_second_domain_simulates_with_no_code_of_its_own() -> None:
    with_model, without = _run(ASSEMBLY, FORGETS), _run(ASSEMBLY, FORGETS, model=False)
    assert with_model.success
    assert with_model.plans[1].reason is Reason.STATE_CHANGE
    # After the change every action goes to the robot.
    assert {a.agent for a in with_model.plans[1].actions} == {"robot"}
    assert with_model.replans <= without.replans
    assert without.plans[1].reason is Reason.FAILURE
    names = {e.action.name for e in with_model.executed}
    assert names <= {"walk", "pick", "mount", "inspect"} and "mount" in names


def test_outcome_model() -> None:
    state = AgentState(knowledge=2, motivation=5, capacity_default=0, capacity=(("wp5", 10),))
    everything = [("knowledge", None), ("motivation", None), ("capacity", None)]
    assert success_probability(AgentState(), "wp1", 10, everything) == 1.0
    assert success_probability(state, "wp1", 10, everything) == pytest.approx(0.8 * 0.5)
    assert success_probability(state, "wp5", 10, everything) == 0.0
    assert success_probability(AgentState(motivation=12), "wp1", 10, everything) == 0.0
    # Only the causes count: nominal values are costs, not failures.
    assert success_probability(state, "wp5", 10, []) == 1.0
    assert success_probability(state, "wp1", 10, [("capacity", "wp5")]) == 1.0
    assert success_probability(state, "wp5", 10, [("capacity", "wp5")]) == 0.0
    assert success_probability(state, "wp1", 10, [("motivation", None)]) == pytest.approx(0.5)


@pytest.mark.parametrize("component", ["knowledge", "motivation", "capacity"])
def test_a_level_fails_with_probability_level_over_max(component: str) -> None:
    """Case 2: one component at level L fails a human action with probability L / 10,
    whatever the scenario's nominal values of the others."""
    state = load_scenario(PAPER).state.of("human").with_component(component, 3.0, None)
    assert success_probability(state, "wp4", 10, [(component, None)]) == pytest.approx(0.7)


def test_a_put_down_is_seen_without_the_model() -> None:
    loaded = load_scenario(PAPER)
    stop = Timeline((Event("human", (Change("motivation", 10),), after=After("human", "grasp"),
                           drop=True),))
    run = simulate(loaded, stop, planner_named("kairos"), Settings(sensing=Sensing.NONE))
    put_down = next(c for c in run.state_changes if "puts down blue" in c.event)
    assert put_down.sensed and put_down.replan
    assert Reason.WORLD_CHANGE in {p.reason for p in run.plans}


def test_robot_actions_always_succeed() -> None:
    loaded = load_scenario(PAPER)
    robot_broken = loaded.state.with_agent("robot", AgentState(knowledge=10))
    run = simulate(loaded.with_state(robot_broken), Timeline(), planner_named("kairos"), Settings())
    assert run.success
    assert all(e.outcome is Outcome.SUCCEEDED for e in run.executed if e.agent == "robot")


def test_an_action_whose_conditions_do_not_hold_is_a_failure() -> None:
    """The controller does not dispatch it: it fails at once, taking no time. (The action
    is put before the plan's own, so it is due by the timetable: it has no links.)"""
    controller = Controller(load_scenario(PAPER), planner_named("kairos"),
                            Settings(dispatch=DispatchMode.TIME))
    controller.queues["robot"].append(("x", PlanAction(0, 10, "grasp", ("robot", "blue",
                                                                         "wp4"))))
    commands = controller.handle(Advance(time=0.0))
    (done,) = controller.executed
    assert done.outcome is Outcome.FAILED and done.action.duration == 0
    assert done.why == "conditions did not hold at its start: (at robot wp4)"
    # Nothing else was running: the controller replanned at once.
    assert [(p.reason, p.time) for p in controller.plans] == [(Reason.INITIAL, 0.0),
                                                             (Reason.FAILURE, 0.0)]
    cancels = [c for c in commands if isinstance(c, Cancel)]
    assert cancels[0].ids == ("x",) and "x" not in {
        c.id for c in commands if isinstance(c, Dispatch)}


def test_the_simulated_world_fails_a_dispatch_that_cannot_start() -> None:
    world = SimulatedWorld(load_scenario(PAPER), Timeline(), seed=1)
    assert world.receive() == Advance(time=0.0)
    world.send(Dispatch(id="g", agent="robot", name="grasp", args=("robot", "blue", "wp4"),
                        time=0.0, duration=10.0))
    world.send(Dispatch(id="f", agent="robot", name="fly", args=("robot",), time=0.0,
                        duration=1.0))
    assert world.receive() == Done(id="g", outcome=Outcome.FAILED, time=0.0,
                                   why="conditions did not hold at its start: (at robot wp4)")
    refused = world.receive()
    assert isinstance(refused, Done) and refused.outcome is Outcome.FAILED
    assert refused.why == "(fly robot) is not an action of 'robot'"
    assert world.receive() == Advance(time=0.0)  # the controller acts again at once


def test_time_events_change_the_true_state_without_the_model() -> None:
    loaded = load_scenario(PAPER)
    timeline = Timeline((Event("human", (Change("motivation", 10),), at=5.0),))
    run = simulate(loaded, timeline, planner_named("kairos"), Settings(sensing=Sensing.NONE))
    assert run.state_changes[0].time == 5.0 and not run.state_changes[0].sensed
    grasp = run.executed[0] if run.executed[0].agent == "human" else run.executed[1]
    assert grasp.outcome is Outcome.FAILED  # motivation 10 at its end: certain failure


def test_replan_limit_zero() -> None:
    loaded = load_scenario(PAPER)
    events = load_timeline(DISTRACTED, loaded, scenario_domain(loaded).actions)
    run = simulate(loaded, events, planner_named("kairos"),
                   Settings(sensing=Sensing.NONE, max_replans=0))
    assert not run.success and run.replans == 0


def test_simulate_story_golden(cli: Cli, golden: Callable[[str, str], None]) -> None:
    for name, extra in (("with-model", []), ("no-model", ["--no-model"])):
        result = cli("simulate", PAPER, "--timeline", DISTRACTED, *extra)
        assert result.exit_code == 0, result.output
        golden(f"simulate-paper-distracted-{name}.txt", mask(result.stdout))
    model = _Story(golden_text("simulate-paper-distracted-with-model.txt"))
    baseline = _Story(golden_text("simulate-paper-distracted-no-model.txt"))
    for story in (model, baseline):
        assert by_agent(table_actions(story.first_plan)) == NOMINAL
    # With the model: the sensed distraction is a replan before any failure, then success.
    assert "SUCCESS: goal reached" in model.text and model.failures == []
    assert model.replans == [(50.0, "state-change")]
    assert model.replans[0][0] < baseline.failures[0][0]  # before the baseline's first
    assert model.counts("failed") == {"robot": 0, "human": 0, "all": 0}
    # The replan keeps the human away from wp5 only: the robot takes the blue box there,
    # the human the green one to wp2 (cheaper than the robot doing both: 30.255 < 32.75).
    replanned = model.text.split("Replan 1 ", 1)[1]
    assert "(place robot blue wp5)" in replanned and "(place human green wp2)" in replanned
    assert "human wp5" not in replanned.split("\ncost ", 1)[0]
    assert "cost 30.255," in replanned
    assert model.counts("assigned") == model.counts("succeeded") == {
        "robot": 5, "human": 6, "all": 11}
    assert model.last_line.startswith("replans 1   makespan 180.04")
    # Without it: the human's move fails again and again until the replans run out.
    assert "FAILURE: replan limit reached (5 replans)" in baseline.text
    assert baseline.failures == [(t, "(move human wp4 wp5)") for t in (60, 110, 160, 210, 260, 310)]
    assert baseline.replans == [(t, "failure") for t in (60, 110, 160, 210, 260)]
    assert baseline.counts("failed") == {"robot": 0, "human": 6, "all": 6}
    assert baseline.counts("assigned") == {"robot": 4, "human": 7, "all": 11}
    assert baseline.counts("succeeded") == {"robot": 4, "human": 1, "all": 5}
    assert baseline.last_line.startswith("replans 5   makespan 310")


class _Story:
    """What a golden simulation story shows: its first plan, failures, replans, counts."""

    def __init__(self, text: str) -> None:
        self.text = text
        self.first_plan = text.split("Plan 0 (initial)\n", 1)[1].split("\ncost ", 1)[0]
        self.failures = [(float(t), action) for t, action in re.findall(
            r"^  t=\s*([\d.]+)  FAILED  (\([^()]+\))", text, re.MULTILINE)]
        self.replans = [(float(t), reason) for t, reason in re.findall(
            r"^Replan \d+ at t=([\d.]+) \(([a-z-]+):", text, re.MULTILINE)]
        self.last_line = text.rstrip("\n").rsplit("\n", 1)[1]

    def counts(self, row: str) -> dict[str, int]:
        """A row of the closing table of actions, by agent and in all."""
        header = re.search(r"^┃\s+┃ (.*) ┃$", self.text, re.MULTILINE)
        values = re.search(rf"^│ {row}\s+│(.*)│$", self.text, re.MULTILINE)
        assert header is not None and values is not None, row
        columns = [c.strip() for c in header.group(1).split("┃")]
        return dict(zip(columns, (int(v) for v in values.group(1).split("│")), strict=True))


def test_simulate_json_golden(cli: Cli, golden: Callable[[str, str], None],
                              tmp_path: Path) -> None:
    result = cli("simulate", PAPER, "--timeline", DISTRACTED, "--seed", "1", "--json",
                 "--gantt", tmp_path / "run.png", "--out", tmp_path / "out")
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["success"] is True and data["replans"] == 1
    assert [a for a in data["actions"] if a["agent"] == "human"][-1]["name"] == "place"
    assert [p["reason"] for p in data["plans"]] == ["initial", "state-change"]
    golden("simulate-paper-distracted.json", mask(result.stdout))
    frozen = golden_json("simulate-paper-distracted.json")
    assert (frozen["success"], frozen["replans"], frozen["failed"]) == (True, 1, 0)
    assert {a["outcome"] for a in frozen["actions"]} == {"succeeded"}
    assert frozen["assigned"] == frozen["succeeded"] == {"robot": 5, "human": 6}
    first, replan = frozen["plans"]
    assert (replan["reason"], replan["time"]) == ("state-change", 50.0)
    actions = json_actions(first["actions"])
    assert by_agent(actions) == NOMINAL
    assert val_value_on_paper(actions) == first["cost"] == 25.0  # VAL accepts the first plan
    assert (tmp_path / "run.png").read_bytes().startswith(b"\x89PNG")
    assert json.loads((tmp_path / "out" / "run.json").read_text()) == data
    assert (tmp_path / "out" / "plan-1" / "problem.pddl").exists()
    no_model = json.loads(cli("simulate", PAPER, "--timeline", DISTRACTED, "--seed", "1",
                              "--json", "--no-model").stdout)
    assert no_model["success"] is False and no_model["replans"] == 5


def _timeline(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "timeline.yaml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(("text", "expected"), [
    ("events:\n  - {agent: human, motivation: 5}\n",
     r"events\[0\]: give exactly one of 'at: TIME' or 'after"),
    ("events:\n  - {at: 5, after: {agent: human, action: grasp}, agent: human, motivation: 5}\n",
     r"events\[0\]: give exactly one of"),
    ("events:\n  - {at: 5, agent: alien, motivation: 5}\n",
     r"events\[0\]\.agent: unknown agent 'alien'"),
    ("events:\n  - {at: 5, agent: human, motivation: 11}\n",
     r"events\[0\]\.motivation: 11 is outside \[0, 10\]"),
    ("events:\n  - {at: -1, agent: human, motivation: 1}\n",
     r"events\[0\]\.at: -1 is outside"),
    ("events:\n  - {at: 5, agent: human}\n",
     r"events\[0\]: an event must set knowledge, motivation or capacity, or drop"),
    ("events:\n  - {at: 5, agent: human, capacity: {wp9: 1}}\n",
     r"events\[0\]\.capacity\.wp9: unknown location 'wp9'"),
    ("events:\n  - {after: {agent: human, action: fly}, agent: human, motivation: 1}\n",
     r"events\[0\]\.after\.action: 'fly' is not an action of the domain"),
    ("events:\n  - {after: {agent: human, action: grasp, count: 0}, agent: human, "
     "motivation: 1}\n", r"events\[0\]\.after\.count: 0 is outside \[1, 1000000\]"),
    ("events:\n  - {at: 5, agent: human, mood: 3}\n", r"events\[0\]: unknown field 'mood'"),
    ("events: [\n", r"line \d+, column \d+: not valid YAML"),
    ("{}\n", "top level: missing field 'events'"),
])
def test_bad_timeline_names_file_and_field(tmp_path: Path, text: str, expected: str) -> None:
    loaded = load_scenario(PAPER)
    path = _timeline(tmp_path, text)
    with pytest.raises(InputError, match=expected) as raised:
        load_timeline(path, loaded, scenario_domain(loaded).actions)
    assert str(raised.value).startswith(f"{path}: ")


def test_bad_timeline_through_the_cli(cli: Cli, tmp_path: Path) -> None:
    path = _timeline(tmp_path, "events:\n  - {at: 5, agent: alien, motivation: 5}\n")
    result = cli("simulate", PAPER, "--timeline", path)
    assert result.exit_code == InputError.exit_code
    assert result.stdout == ""
    assert "unknown agent 'alien'" in result.stderr


def test_model_invariants() -> None:
    with pytest.raises(ValueError, match="either at a time or after an action"):
        Event("human", (Change("motivation", 1),))
    with pytest.raises(ValueError, match="at least one component, or drops"):
        Event("human", (), at=1.0)
    with pytest.raises(ValueError, match="only capacity is per location"):
        Change("motivation", 1, "wp1")
    with pytest.raises(ValueError, match="unknown state component"):
        Change("mood", 1)
    with pytest.raises(ValueError, match="max_replans"):
        Settings(max_replans=-1)


def test_capacity_default_then_locations_whatever_the_order(tmp_path: Path) -> None:
    loaded = load_scenario(PAPER)
    path = _timeline(tmp_path, "events:\n  - {at: 5, agent: human, capacity: {wp5: 10, "
                     "default: 3}}\n")
    (event,) = load_timeline(path, loaded, scenario_domain(loaded).actions).events
    state = event.apply(AgentState())
    assert (state.capacity_at("wp5"), state.capacity_at("wp1")) == (10, 3)


def test_a_change_that_changes_nothing_does_not_replan() -> None:
    loaded = load_scenario(PAPER)
    timeline = Timeline((Event("human", (Change("motivation", 0),), at=5.0),))
    run = simulate(loaded, timeline, planner_named("kairos"), Settings(seed=3))
    (change,) = run.state_changes
    assert change.sensed and not change.replan
    assert Reason.STATE_CHANGE not in {p.reason for p in run.plans}


@pytest.mark.parametrize("planner", sorted(set(PLANNER_NAMES) - {"fast-downward-lama"}))
def test_every_planner_shows_the_papers_example(planner: str) -> None:
    # Not LAMA's first plan: after the distraction it has the human put the box down
    # where its capacity is 10 (a satisficing search; docs/planners.md).
    loaded = load_scenario(PAPER)
    events = load_timeline(DISTRACTED, loaded, scenario_domain(loaded).actions)
    for model in (True, False):
        run = simulate(loaded, events, planner_named(planner),
                       Settings(sensing=sensing_of(model, None)))
        assert run.success is model
        assert run.replans == (1 if model else 5)


def test_gantt_names_objects_units_and_state_changes(cli: Cli, tmp_path: Path) -> None:
    chart = tmp_path / "run.svg"
    assert cli("simulate", PAPER, "--timeline", DISTRACTED, "--gantt", chart).exit_code == 0
    text = chart.read_text(encoding="utf-8")
    for label in ("grasp blue", "place blue", "move wp1 wp3", "time (s)", "1 replan<",
                  "replan 1: state-change", "human: capacity at wp5 = 10", "state change"):
        assert label in text, label


def test_changes_at_one_time_make_one_replan() -> None:
    """The world reports all that happens at one time before the controller acts on it."""
    loaded = load_scenario(PAPER)
    both = Timeline((Event("human", (Change("motivation", 4),), at=5.0),
                     Event("human", (Change("knowledge", 4),), at=5.0)))
    run = simulate(loaded, both, planner_named("kairos"), Settings(seed=2))
    assert [c.replan for c in run.state_changes] == [True, False]
    assert [p.reason for p in run.plans].count(Reason.STATE_CHANGE) == 1
    assert run.plans[1].time == 50.0  # once the robot's move, under way at t=5, ended


def test_a_domain_of_its_own_names_simulates_and_puts_down() -> None:
    """The kitchen's roles drive the world: the cook stops after its first take and puts
    the carrot down where it stands (item-at, hands-empty), and the robot does the rest.
    (Fast Downward's nominal kitchen plan gives the cook nothing to take: the sweep test
    runs it.)"""
    loaded = load_scenario(PROBLEMS / "kitchen.yaml")
    stop = Timeline((Event("chef", (Change("motivation", 10),), after=After("chef", "take"),
                           drop=True),))
    run = simulate(loaded, stop, planner_named("portfolio"), Settings())
    assert run.success
    put_down = next(c for c in run.state_changes if "puts down" in c.event
                    and "carrot" in c.event)
    assert put_down.event == "chef puts down carrot at pantry"
    after = [e for e in run.executed if e.plan > 0]
    assert after and {e.agent for e in after} == {"arm"}
