"""Sensing without an oracle: the estimator's posteriors, the noisy sensor, and both in runs."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from fractions import Fraction
from pathlib import Path
from typing import Any

import pytest

from hrcplan.domain import scenario_domain
from hrcplan.durative import read_durative
from hrcplan.errors import DomainError
from hrcplan.estimator import Belief, Estimator, EstimatorSettings
from hrcplan.pipeline import planner_named
from hrcplan.planners import Options
from hrcplan.scenario import AgentState, StateModel, load_scenario
from hrcplan.sensing import SensorModel
from hrcplan.sensor import Reading, ReadingFilter, Sensor
from hrcplan.simulate import Outcome, Reason, Run, Sensing, Settings, simulate
from hrcplan.timeline import Change, Event, Timeline, load_timeline
from hrcplan.twin import StateEffect, state_effects
from tests.conftest import PAPER, PROBLEMS

DISTRACTED = PROBLEMS / "timelines" / "paper-distracted.yaml"
Cli = Callable[..., Any]
# Two levels (5 and 10), no transition: posteriors small enough to compute by hand.
STILL = EstimatorSettings(prior_cause=0.5, onset=0.0, recovery=0.0, levels=2)


def _probs(belief: Belief) -> dict[str, float]:
    return {h.describe(): p for h, p in zip(belief.space, belief.probs, strict=True) if p}


def _close(got: dict[str, float], want: dict[str, Fraction]) -> None:
    assert set(got) == set(want)
    for name, p in want.items():
        assert got[name] == pytest.approx(float(p), abs=1e-12), name


def test_prior_by_hand() -> None:
    belief = Belief.prior(["a"], 10.0, STILL)
    f = Fraction
    _close(_probs(belief), {
        "none": f(1, 2), "knowledge = 5": f(1, 12), "knowledge = 10": f(1, 12),
        "motivation = 5": f(1, 12), "motivation = 10": f(1, 12),
        "capacity = 5": f(1, 24), "capacity = 10": f(1, 24),
        "capacity at a = 5": f(1, 24), "capacity at a = 10": f(1, 24)})


def test_a_failure_then_a_success_elsewhere_by_hand() -> None:
    f = Fraction
    failed = Belief.prior(["a"], 10.0, STILL).update("a", success=False)
    # P(fail | level) = level / 10; none cannot fail: joint 1/24 per level-5 global
    # cause, 1/12 per level 10, over a total of 3/8.
    _close(_probs(failed), {
        "knowledge = 5": f(1, 9), "knowledge = 10": f(2, 9),
        "motivation = 5": f(1, 9), "motivation = 10": f(2, 9),
        "capacity = 5": f(1, 18), "capacity = 10": f(1, 9),
        "capacity at a = 5": f(1, 18), "capacity at a = 10": f(1, 9)})
    assert failed.mean("knowledge", None, 0.0) == pytest.approx(25 / 9)
    assert failed.quantile("knowledge", None, 0.0, 0.7) == 5.0
    assert failed.quantile("knowledge", None, 0.0, 0.9) == 10.0
    # A success at b: level 10 of what bears on b is ruled out, capacity at a untouched.
    then = failed.update("b", success=True)
    _close(_probs(then), {
        "knowledge = 5": f(2, 11), "motivation = 5": f(2, 11), "capacity = 5": f(1, 11),
        "capacity at a = 5": f(2, 11), "capacity at a = 10": f(4, 11)})
    state = then.state(AgentState(), ["a", "b"], risk=None)
    assert state.capacity_at("a") == round(5 * 1 / 11 + 5 * 2 / 11 + 10 * 4 / 11, 2)
    assert state.capacity_at("b") == round(5 / 11, 2)


def test_the_transition_by_hand() -> None:
    settings = dataclasses.replace(STILL, onset=0.1, recovery=0.2)
    space = Belief.prior(["a"], 10.0, settings)
    weights = [0.0] + [p / 0.5 for p in space.probs[1:]]
    stepped = _probs(space.step(settings, weights))
    assert stepped["none"] == pytest.approx(0.5 * 0.9 + 0.5 * 0.2)
    assert stepped["knowledge = 5"] == pytest.approx(1 / 12 * 0.8 + 0.5 * 0.1 * 1 / 6)


def test_an_impossible_outcome_leaves_the_belief_as_it_was() -> None:
    certain = Belief(Belief.prior(["a"], 10.0, STILL).space, (1.0,) + (0.0,) * 8, 10.0)
    assert certain.update("a", success=False) == certain


def test_the_belief_recovers_when_the_person_recovers() -> None:
    nominal = StateModel(agents=(("h", AgentState()),))
    estimator = Estimator(nominal, ["h"], ["a", "b"])
    for _ in range(3):
        estimator.observe("h", "a", success=False)
    assert estimator.state().of("h").knowledge >= 8
    assert estimator.beliefs["h"].probs[0] == pytest.approx(0.0, abs=0.05)
    for _ in range(3):
        estimator.observe("h", "a", success=True)
    assert estimator.beliefs["h"].probs[0] > 0.6
    assert estimator.state().of("h") == AgentState()


def test_the_trigger_is_a_dead_band_around_the_planned_state() -> None:
    nominal = StateModel(agents=(("h", AgentState()),))
    estimator = Estimator(nominal, ["h"], ["a"])
    assert estimator.trigger() is None  # no plan yet
    estimator.plan_made(estimator.state())
    estimator.observe("h", "a", success=True)
    assert estimator.trigger() is None  # a success moves nothing by 2
    estimator.observe("h", "a", success=False)
    why = estimator.trigger()
    assert why is not None and why.startswith("belief: h knowledge 0 -> ")
    estimator.plan_made(estimator.state())
    assert estimator.trigger() is None


@pytest.mark.parametrize("bad", [{"prior_cause": 1.5}, {"onset": -0.1}, {"levels": 0},
                                 {"threshold": 0.0}, {"risk": 1.0}])
def test_estimator_settings_are_checked(bad: dict[str, Any]) -> None:
    with pytest.raises(ValueError):
        EstimatorSettings(**bad)


@pytest.mark.parametrize("bad", [{"sigma": -1.0}, {"drop": 1.0}, {"delay": float("nan")}])
def test_sensor_settings_are_checked(bad: dict[str, Any]) -> None:
    with pytest.raises(ValueError):
        SensorModel(**bad)


def _run(sensing: Sensing, seed: int = 1, sensor: SensorModel | None = None,
         events: Timeline | None = None) -> Run:
    loaded = load_scenario(PAPER)
    timeline = events or load_timeline(DISTRACTED, loaded, scenario_domain(loaded).actions)
    settings = Settings(seed=seed, sensing=sensing, sensor=sensor or SensorModel())
    return simulate(loaded, timeline, planner_named("kairos", Options(timeout_s=60, seed=seed)),
                    settings)


@pytest.mark.parametrize("seed", range(1, 6))
def test_estimated_sensing_reaches_the_goal_on_the_distracted_example(seed: int) -> None:
    run = _run(Sensing.ESTIMATED, seed)
    assert run.success, run.ended
    assert run.plans[0].belief.startswith("human: knowledge 1, motivation 0")
    assert run.plans[1].reason is Reason.FAILURE  # it learns only from the failure
    assert "wp5 10" not in run.plans[0].belief and "P(none)" in run.plans[0].belief
    assert not run.state_changes[0].sensed


def _noise_free(run: Run) -> Run:
    """The run without what may differ: its settings, and each plan's belief and time."""
    plans = tuple(dataclasses.replace(p, belief="", planner_time_s=0.0) for p in run.plans)
    return dataclasses.replace(run, plans=plans, settings=Settings(seed=run.settings.seed))


@pytest.mark.parametrize("events", ["distracted", "case1", "case2"])
def test_noisy_sensing_with_sigma_0_is_perfect_sensing_byte_for_byte(events: str) -> None:
    timeline = None
    if events == "case1":
        timeline = Timeline((Event("human", (Change("motivation", 10.0),), at=35.0,
                                   drop=True),))
    elif events == "case2":
        timeline = Timeline((Event("human", (Change("knowledge", 6.0),), at=0.0),))
    exact = SensorModel(sigma=0.0, delay=0.0, drop=0.0)
    noisy = _run(Sensing.NOISY, 3, exact, timeline)
    perfect = _run(Sensing.PERFECT, 3, None, timeline)
    assert [p.belief for p in noisy.plans] and all(p.belief for p in noisy.plans)
    assert repr(_noise_free(noisy)) == repr(_noise_free(perfect))


def test_jitter_alone_does_not_replan() -> None:
    """No event: the true state stays nominal, the sensor reads it every 10 s with noise."""
    for seed in range(1, 11):
        run = _run(Sensing.NOISY, seed, SensorModel(sigma=1.0), Timeline())
        assert run.success and run.replans == 0, run.ended


def test_a_noisy_sensor_still_sees_the_distraction() -> None:
    run = _run(Sensing.NOISY, 1)
    assert run.success
    assert any(p.reason is Reason.STATE_CHANGE for p in run.plans[1:])


def test_sensor_readings_are_seeded_and_delayed() -> None:
    model = SensorModel(sigma=2.0, delay=5.0, drop=0.0)
    one = Sensor(model, ["a"], 7, 10.0).read(1.0, "h", AgentState(knowledge=3.0))
    two = Sensor(model, ["a"], 7, 10.0).read(1.0, "h", AgentState(knowledge=3.0))
    assert one == two and one is not None and one.time == 6.0
    assert all(float(v).is_integer() for _, v in one.values)  # resolution 1


def test_the_filter_averages_jitter_and_follows_a_jump() -> None:
    nominal = StateModel(agents=(("h", AgentState()),))
    flt = ReadingFilter(nominal, ["h"], ["a"], SensorModel(sigma=1.0))
    flt.plan_made()
    for value in (1.0, -1.0, 2.0, 0.0):
        flt.add(Reading(0.0, "h", ((("knowledge", None), value),)))
    assert flt.trigger() is None
    assert flt.state().of("h").knowledge == 0.4  # (0 + 1 - 1 + 2 + 0) / 5
    flt.add(Reading(0.0, "h", ((("knowledge", None), 9.0),)))
    assert flt.state().of("h").knowledge == 9.0
    assert flt.trigger() == "sensed: h knowledge 0 -> 9"


def test_sensing_through_the_cli(cli: Cli) -> None:
    result = cli("simulate", str(PAPER), "--timeline", str(DISTRACTED), "--sensing",
                 "estimated", "--json")
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["sensing"] == "estimated" and data["success"]
    assert data["plans"][0]["belief"].startswith("human: knowledge 1")
    story = cli("simulate", str(PAPER), "--timeline", str(DISTRACTED), "--sensing", "noisy")
    assert "through a noisy sensor (sigma 1" in story.stdout
    assert "planned with human:" in story.stdout
    clash = cli("simulate", str(PAPER), "--no-model", "--sensing", "perfect")
    assert clash.exit_code != 0 and "--no-model is --sensing none" in clash.output


# -- interaction actions ---------------------------------------------------------------

INTERACT = PROBLEMS / "paper-interact.yaml"
UNMOTIVATED = PROBLEMS / "timelines" / "paper-unmotivated.yaml"


def _interact(timeline: Path | None, seed: int = 1, planner: str = "kairos",
              sensing: Sensing = Sensing.PERFECT) -> Run:
    loaded = load_scenario(INTERACT)
    events = load_timeline(timeline, loaded, scenario_domain(loaded).actions) if timeline \
        else Timeline()
    settings = Settings(seed=seed, sensing=sensing)
    return simulate(loaded, events, planner_named(planner, Options(timeout_s=60, seed=seed)),
                    settings)


def test_the_interaction_domain_declares_its_numeric_effects() -> None:
    domain = scenario_domain(load_scenario(INTERACT))
    path = domain.directory / "domain.pddl"
    effects = state_effects(read_durative(domain.durative_text, path), path)
    assert effects == {
        "encourage": (StateEffect("encourage", "assign", "motivation", (1,), 0.0),),
        "explain": (StateEffect("explain", "assign", "knowledge", (1,), 0.0),)}


@pytest.mark.parametrize("effect", ["(assign (motivation ?h) (motivation ?r))",
                                    "(assign (motivation ?x) 0)"])
def test_a_numeric_effect_the_simulator_cannot_apply_is_refused(effect: str) -> None:
    text = ("(define (domain d) (:durative-action talk :parameters (?r - robot ?h - human)"
            f" :effect (and (at end {effect}))))")
    with pytest.raises(DomainError, match="talk"):
        state_effects(read_durative(text, Path("d.pddl")), Path("d.pddl"))


@pytest.mark.parametrize("planner", ["kairos", "lpg"])
@pytest.mark.parametrize("seed", [1, 3])
def test_an_unmotivated_human_is_encouraged_and_the_goal_reached(planner: str,
                                                                seed: int) -> None:
    run = _interact(UNMOTIVATED, seed, planner)
    assert run.success, run.ended
    encouraged = [e for e in run.executed if e.action.name == "encourage"]
    assert encouraged and encouraged[-1].outcome is Outcome.SUCCEEDED
    assert "an interaction: p(success) 0.80" in encouraged[-1].why
    # Its effect lowers the true state: the human's last actions cannot fail.
    human = [e for e in run.executed if e.agent == "human"]
    assert human[-1].action.pddl() == "(place human blue wp5)"
    assert human[-1].why.startswith("p(success) 1.00")
    assert any(c.event == "(encourage robot human wp4): human motivation = 0"
               for c in run.state_changes)


def test_a_human_at_0_is_not_encouraged() -> None:
    run = _interact(None)
    assert run.success and run.replans == 0
    assert not any(e.action.name in ("encourage", "explain") for e in run.executed)


def test_without_the_model_nobody_is_encouraged() -> None:
    run = _interact(UNMOTIVATED, 1, sensing=Sensing.NONE)
    assert not any(e.action.name in ("encourage", "explain") for e in run.executed)


def test_an_interaction_resets_the_belief_and_the_filter() -> None:
    nominal = StateModel(agents=(("h", AgentState()),))
    estimator = Estimator(nominal, ["h"], ["a"])
    for _ in range(2):
        estimator.observe("h", "a", success=False)
    estimator.expect("h", "motivation", None)
    belief = estimator.beliefs["h"]
    assert sum(p for h, p in zip(belief.space, belief.probs, strict=True)
               if h.component == "motivation") == 0.0
    assert estimator.state().of("h").motivation == 0.0
    flt = ReadingFilter(nominal, ["h"], ["a"], SensorModel())
    flt.add(Reading(0.0, "h", ((("motivation", None), 9.0),)))
    flt.expect("h", ("motivation", None), 0.0)
    assert flt.state().of("h").motivation == 0.0 and flt.trigger() is None


def test_a_reported_value_is_an_observation_under_single_causes() -> None:
    nominal = StateModel(agents=(("h", AgentState(knowledge=1.0)),))
    estimator = Estimator(nominal, ["h"], ["a", "b"])
    estimator.observe_value("h", "capacity", "a", 7.0)
    (top, p), = estimator.beliefs["h"].top(1)
    assert top.describe() == "capacity at a = 7" and p == pytest.approx(1.0)
    assert estimator.state().of("h") == AgentState(knowledge=1.0, capacity=(("a", 7.0),))
    # The nominal value refutes the whole belief: back to the prior, less capacity causes.
    estimator.observe_value("h", "capacity", "a", 0.0)
    belief = estimator.beliefs["h"]
    assert belief.probs[0] == pytest.approx(0.7 / (0.7 + 0.3 * (2 / 3 + 1 / 12)))
    assert not any(p for h, p in zip(belief.space, belief.probs, strict=True)
                   if h.component == "capacity" and h.location in (None, "a"))


# (kind, location, success) outcomes and (kind, component, location, value at max_cost 10)
# reports: a distracted human who fails at a, is reported low at b, and recovers (a
# drift of one level at b, below the dead band, replans nothing).
SCALED_TIMELINE: tuple[tuple[Any, ...], ...] = (
    ("outcome", "a", True), ("outcome", "a", False), ("outcome", "b", True),
    ("report", "capacity", "b", 7.0), ("outcome", "a", False), ("outcome", "a", True),
    ("report", "capacity", "b", 1.0), ("report", "capacity", "b", 2.0), ("outcome", "a", True),
    ("outcome", "b", True), ("outcome", "a", True))


def _belief_replans(max_cost: float) -> list[tuple[bool, AgentState]]:
    """At each step of SCALED_TIMELINE (values times max_cost / 10): whether the belief
    called for a replan (the controller then plans with its state), and that state."""
    scale = max_cost / 10
    nominal = StateModel(agents=(("h", AgentState(knowledge=1.0 * scale,
                                                   capacity_default=1.0 * scale)),),
                         max_cost=max_cost)
    estimator = Estimator(nominal, ["h"], ["a", "b"])
    estimator.plan_made(estimator.state())
    seen = []
    for step in SCALED_TIMELINE:
        if step[0] == "outcome":
            estimator.observe("h", step[1], step[2])
        else:
            estimator.observe_value("h", step[1], step[2], step[3] * scale)
        replan = estimator.trigger() is not None
        if replan:
            estimator.plan_made(estimator.state())
        seen.append((replan, estimator.state().of("h")))
    return seen


@pytest.mark.parametrize("max_cost", [1.0, 100.0])
def test_the_belief_replans_at_any_max_cost_as_at_10(max_cost: float) -> None:
    """The dead band and the roundings scale with max_cost: the same replans, at the same
    steps, with the planning values scaled (at max_cost 1 a band of 2 never replanned)."""
    at_10, scaled = _belief_replans(10.0), _belief_replans(max_cost)
    assert [r for r, _ in scaled] == [r for r, _ in at_10]
    assert sum(r for r, _ in at_10) >= 2
    scale = max_cost / 10
    for (_, ten), (_, other) in zip(at_10, scaled, strict=True):
        for field in ("knowledge", "motivation", "capacity_default"):
            assert getattr(other, field) == pytest.approx(getattr(ten, field) * scale,
                                                          abs=0.01 * scale)
        assert other.capacity_at("b") == pytest.approx(ten.capacity_at("b") * scale,
                                                       abs=0.01 * scale)
