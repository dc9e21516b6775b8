"""Dispatching by a plan's links: deriving them, their timing, and execution that waits
for people who take their own time (hrcplan.dispatch, the simulated world's durations)."""

from __future__ import annotations

import random
import statistics
from dataclasses import replace
from typing import Any

import pytest

from hrcplan.clock import DispatchMode, WallClock
from hrcplan.controller import Controller
from hrcplan.dispatch import END, START, ByLinks, LinkKind, Timetable, Underivable, derive, schedule
from hrcplan.domain import scenario_domain
from hrcplan.errors import InputError
from hrcplan.experiments import grid_specs
from hrcplan.messages import Advance, Cancel, Dispatch, Waiting
from hrcplan.pipeline import PlanRequest, planner_named
from hrcplan.plan import PlanAction
from hrcplan.scenario import load_scenario
from hrcplan.simulate import DurationNoise, Outcome, Run, Settings, simulate
from hrcplan.sweep.runner import execute
from hrcplan.timeline import Timeline, load_timeline
from hrcplan.worlds.simulated import lognormal
from tests.conftest import PAPER, PROBLEMS

KITCHEN = PROBLEMS / "kitchen.yaml"
SLOW = DurationNoise(scale=1.5)
"""A human who takes 1.5 times every planned duration."""


def _kitchen_links() -> Any:
    scenario = load_scenario(KITCHEN)
    domain = scenario_domain(scenario)
    facts = scenario.initial_facts(domain.roles)
    plan = planner_named("kairos").solve(PlanRequest(scenario, domain, facts, scenario.state))
    return derive(plan.plan.actions, domain, facts), domain, facts


def _index(links: Any, pddl: str) -> int:
    return next(i for i, a in enumerate(links.actions) if a.pddl() == pddl)


def test_the_robots_chop_waits_for_the_chefs_put_and_keeps_its_planned_time() -> None:
    links, _, _ = _kitchen_links()
    put, chop = _index(links, "(put chef carrot board)"), _index(links, "(chop arm carrot board)")
    causal = [k for k in links.into(chop) if k.before == put]
    assert [(k.kind, k.on_end, k.why) for k in causal] == [
        (LinkKind.CAUSAL, True, "needs (item-at carrot board)")]
    assert {k.kind for k in links.into(chop)} >= {LinkKind.AGENT, LinkKind.THREAT}
    on_time = {(i, p): links.planned((i, p)) for i in range(len(links.actions))
               for p in (START, END)}
    # As planned: every action's earliest start is its planned one, bit for bit.
    assert [links.earliest(i, on_time) for i in range(len(links.actions))] == \
        [a.start for a in links.actions]
    # The chef's put not ended yet: the chop waits; 30 late: it starts just after it.
    assert links.earliest(chop, {n: t for n, t in on_time.items() if n != (put, END)}) is None
    late = {**on_time, (put, END): on_time[(put, END)] + 30}
    assert links.earliest(chop, late) == pytest.approx(late[(put, END)] + 0.01)
    ends = links.forecast({n: t for n, t in on_time.items() if n[0] != chop and
                           links.actions[n[0]].start < links.actions[chop].start}, 70.0)
    assert max(ends) == pytest.approx(links.actions[-1].end)


def test_a_plan_that_holds_only_by_its_exact_timing_falls_back_to_the_timetable() -> None:
    links, domain, facts = _kitchen_links()
    actions = list(links.actions)
    chop = _index(links, "(chop arm carrot board)")
    # The robot takes the carrot off the board while it chops it: only exact times order them.
    take = PlanAction(actions[chop].start + 5, 8, "take", ("chef", "carrot", "board"))
    bad = sorted([*actions, take], key=lambda a: a.start)
    with pytest.raises(Underivable, match=r"undoes \(item-at carrot board\) at t=75.001 while "
                       r"\(chop arm carrot board\) needs it"):
        derive(bad, domain, facts)
    ids = [f"a{i}" for i in range(len(bad))]
    fallback = schedule(DispatchMode.LINKS, ids, bad, domain, facts)
    assert type(fallback) is Timetable and "its links cannot be derived" in fallback.note
    assert fallback.due(ids[3], bad[3]) == bad[3].start
    assert isinstance(schedule(DispatchMode.LINKS, ids[:-1], actions, domain, facts), ByLinks)
    nothing_adds = [PlanAction(0, 8, "put", ("chef", "carrot", "board"))]
    with pytest.raises(Underivable, match="which no earlier action makes true"):
        derive(nothing_adds, domain, facts)


def test_derived_links_are_kept_per_domain_object_and_facts() -> None:
    links, domain, facts = _kitchen_links()
    assert derive(links.actions, domain, list(facts)) is links  # kept: the same frozen links
    again = derive(links.actions, replace(domain), facts)  # an equal domain, another object
    assert again == links and again is not links
    # Other facts are another world: nothing holds at the start, so the plan's first
    # condition is unmet, and said so each time it is asked.
    for _ in range(2):
        with pytest.raises(Underivable, match="which no earlier action makes true"):
            derive(links.actions, domain, ())


def _run(scenario: Any, mode: DispatchMode, durations: DurationNoise, seed: int = 1,
         timeline: Timeline | None = None) -> Run:
    return simulate(scenario, timeline or Timeline(), planner_named("kairos"),
                    Settings(dispatch=mode, seed=seed), durations=durations)


def test_a_slow_human_is_waited_for_by_links_and_fails_the_timetable() -> None:
    scenario = load_scenario(KITCHEN)
    links = _run(scenario, DispatchMode.LINKS, SLOW)
    assert links.success and links.failed == 0 and links.replans == 0
    chef = [e for e in links.executed if e.agent == "chef"]
    assert chef[-1].action.duration == pytest.approx(12.0)  # 1.5 times its 8
    timetable = _run(scenario, DispatchMode.TIME, SLOW)
    failures = [e for e in timetable.executed if e.outcome is Outcome.FAILED]
    assert failures and failures[0].why.startswith("conditions did not hold at its start")
    assert failures[0].action.pddl() == "(chop arm carrot board)"


def test_ten_seeds_of_a_noisy_kitchen_fail_no_action() -> None:
    scenario = load_scenario(KITCHEN)
    runs = [_run(scenario, DispatchMode.LINKS, DurationNoise(0.3), seed) for seed in range(1, 11)]
    assert all(r.success and r.failed == 0 for r in runs)
    durations = {e.action.duration for r in runs for e in r.executed if e.agent == "chef"}
    assert len(durations) > 20  # the chef's times did vary


def test_no_noise_is_todays_world_and_links_are_the_timetable_on_the_paper_run() -> None:
    scenario = load_scenario(PAPER)
    events = load_timeline(PROBLEMS / "timelines" / "paper-distracted.yaml", scenario,
                           scenario_domain(scenario).actions)
    runs = [_run(scenario, mode, noise, 3, events) for mode in DispatchMode
            for noise in (DurationNoise(), DurationNoise(0.0, 0.0))]
    same = [replace(r, settings=Settings(seed=3), plans=tuple(
        replace(p, planner_time_s=0.0) for p in r.plans)) for r in runs]
    assert all(r == same[0] for r in same)


def test_the_lognormal_has_the_planned_mean_and_the_given_variation() -> None:
    rng = random.Random(7)
    draws = [lognormal(rng, 50.0, 0.4) for _ in range(20000)]
    assert statistics.fmean(draws) == pytest.approx(50.0, rel=0.02)
    assert statistics.stdev(draws) / statistics.fmean(draws) == pytest.approx(0.4, rel=0.05)
    assert min(draws) > 0


@pytest.mark.parametrize("bad", [{"human": -0.1}, {"human": 2.5}, {"robot": 3.0},
                                 {"scale": 0.0}])
def test_duration_noise_out_of_its_range_is_an_error(bad: dict[str, float]) -> None:
    with pytest.raises(ValueError, match="outside"):
        DurationNoise(**bad)


@pytest.mark.parametrize("option", ["--duration-noise", "--robot-duration-noise"])
def test_duration_noise_outside_0_to_2_is_a_usage_error(cli: Any, option: str) -> None:
    result = cli("simulate", KITCHEN, option, "2.5")
    assert result.exit_code == 2 and "2.5 is not in the range 0.0<=x<=2.0" in result.output


def test_simulate_takes_dispatch_and_noise_and_the_timetable_fails_a_slow_chef(cli: Any
                                                                               ) -> None:
    links = cli("simulate", KITCHEN, "--duration-noise", "0.4", "--seed", "4")
    timetable = cli("simulate", KITCHEN, "--duration-noise", "0.4", "--seed", "4",
                    "--dispatch", "time")
    assert links.exit_code == timetable.exit_code == 0
    assert "FAILED" not in links.stdout and "FAILED" in timetable.stdout


class _StoppedWall(WallClock):
    """A wall clock that stands still: the run's time moves only with ``advance``."""

    def __call__(self) -> float:
        return 0.0


@pytest.mark.parametrize(("mode", "limit"), [(DispatchMode.LINKS, 24.0),
                                             (DispatchMode.TIME, 13.0)])
def test_a_late_action_on_the_wall_clock_fails_only_at_its_documented_limit(
        mode: DispatchMode, limit: float) -> None:
    """By links the chef's 8-unit take is waited for until it has taken 3 times that; by
    the timetable until half its duration, at least 5 units, after its planned end."""
    controller = Controller(load_scenario(KITCHEN), planner_named("kairos"),
                            Settings(dispatch=mode), clock=_StoppedWall())
    first = controller.handle(Advance(time=0.0))
    take = next(c for c in first if isinstance(c, Dispatch) and c.agent == "chef")
    assert take.name == "take" and take.duration == 8.0
    assert first[-1] == Waiting(time=0.0, until=limit)
    late = controller.handle(Advance(time=limit - 0.01))
    assert not [c for c in late if isinstance(c, Cancel)] and not controller.executed
    assert late[-1] == Waiting(time=limit - 0.01, until=limit), "its dependants still wait"
    overdue = controller.handle(Advance(time=limit))
    cancel = next(c for c in overdue if isinstance(c, Cancel))
    assert cancel.ids[0] == take.id and "overdue, counted as failed" in cancel.why
    assert [(e.action.pddl(), e.outcome) for e in controller.executed] == [
        ("(take chef carrot pantry)", Outcome.FAILED)]


def test_a_grid_varies_duration_noise_and_dispatch(tmp_path: Any) -> None:
    config = tmp_path / "grid.yaml"
    config.write_text(f"scenarios: [{KITCHEN}]\nruns: 1\nseed: 4\n"
                      "vary:\n  duration_noise: [0, 0.4]\n  dispatch: [time, links]\n")
    specs, _ = grid_specs(config)
    assert sorted((s.duration_noise, s.dispatch) for s in specs) == [
        (0.0, "links"), (0.0, "time"), (0.4, "links"), (0.4, "time")]
    noisy = next(s for s in specs if s.duration_noise == 0.4 and s.dispatch == "time")
    assert dict(noisy.params) == {"scenario": str(KITCHEN), "duration_noise": 0.4,
                                  "dispatch": "time"}
    row = execute(noisy)
    run = simulate(load_scenario(KITCHEN), Timeline(), planner_named(noisy.planner),
                   Settings(dispatch=DispatchMode.TIME, seed=noisy.seed),
                   durations=DurationNoise(0.4))
    assert (row.tally.failed, row.tally.replans) == (run.failed, run.replans)


@pytest.mark.parametrize(("vary", "message"), [
    ("duration_noise: [2.5]",
     r"grid\.yaml: vary\.duration_noise: 2\.5 is outside \[0, 2\] \(line 3\)"),
    ("duration_noise: ['0.3']", r"vary\.duration_noise: expected a"),
    ("dispatch: [timetable]", r"vary\.dispatch: 'timetable': choose from links, time"),
])
def test_a_grid_with_a_bad_duration_noise_or_dispatch_is_an_error(tmp_path: Any, vary: str,
                                                                   message: str) -> None:
    config = tmp_path / "grid.yaml"
    config.write_text(f"scenarios: [{KITCHEN}]\nvary:\n  {vary}\n")
    with pytest.raises(InputError, match=message):
        grid_specs(config)
