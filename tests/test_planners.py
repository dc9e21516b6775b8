"""The real planners on every scenario, VAL on every plan, and the paper's allocations."""

from __future__ import annotations

import shlex
import sys
from dataclasses import replace
from pathlib import Path

import pytest

from hrcplan import pipeline
from hrcplan.cache import PlanCache
from hrcplan.domain import load_domain
from hrcplan.errors import PlannerRejected, PlannerTimeout, Unsolvable
from hrcplan.memo import Recent
from hrcplan.pipeline import (
    DEFAULT_PLANNER,
    PLANNER_NAMES,
    Cached,
    PlanResult,
    Portfolio,
    Solver,
    planner_named,
    solve,
)
from hrcplan.planners import ADAPTERS, CommandTemplate, Kairos, Options, run_planner
from hrcplan.process import Finished
from hrcplan.scenario import AgentState, load_scenario
from hrcplan.validate import Validation, validate
from tests.conftest import PAPER, ROOT, SCENARIOS

OPTIONS = Options(timeout_s=60, seed=1)


def _solve(path: Path, planner: str, **state: AgentState) -> PlanResult:
    scenario = load_scenario(path)
    model = scenario.state
    for agent, agent_state in state.items():
        model = model.with_agent(agent, agent_state)
    return solve(scenario.with_state(model), planner_named(planner, OPTIONS))


@pytest.mark.parametrize("planner", sorted(PLANNER_NAMES))
@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_every_planner_solves_every_scenario(path: Path, planner: str) -> None:
    result = _solve(path, planner)
    assert result.plan.actions, "the goal does not hold initially, so a plan has actions"
    assert result.cost > 0  # VAL accepted the plan and gave its value


@pytest.mark.parametrize("planner", sorted(PLANNER_NAMES))
def test_paper_plan_uses_both_agents(planner: str) -> None:
    plan = _solve(PAPER, planner).plan
    assert plan.for_agent("human") and plan.for_agent("robot")


def test_all_costs_zero_gives_the_papers_optimal_parallel_plan() -> None:
    plan = _solve(PAPER, DEFAULT_PLANNER, human=AgentState(), robot=AgentState()).plan
    human = [(a.name, a.args[1:]) for a in plan.for_agent("human")]
    robot = [(a.name, a.args[1:]) for a in plan.for_agent("robot")]
    assert human == [("grasp", ("blue", "wp4")), ("move", ("wp4", "wp5")),
                     ("place", ("blue", "wp5"))]
    assert robot == [("move", ("wp1", "wp3")), ("grasp", ("green", "wp3")),
                     ("move", ("wp3", "wp2")), ("place", ("green", "wp2"))]
    assert plan.makespan < sum(a.duration for a in plan.actions)  # the agents overlap


@pytest.mark.parametrize("planner", sorted(PLANNER_NAMES))
def test_unmotivated_human_gets_no_action(planner: str) -> None:
    plan = _solve(PAPER, planner, human=AgentState(motivation=10)).plan
    assert plan.for_agent("human") == ()
    assert len(plan.for_agent("robot")) == 8


def _best_paper_cost(component: str, level: int, base: float, weight: float) -> float:
    """The paper scenario's cheapest plan, by hand: the split plan (the human's 3
    actions, the robot's 4, makespan 120) or the robot alone (8 actions, 240)."""
    human = base + level + (0 if component == "knowledge" else 1)  # the nominal knowledge 1
    return min(4 * base + 3 * human + weight * 120, 8 * base + weight * 240)


@pytest.mark.parametrize("base_cost", [1.0, 10.0])
@pytest.mark.parametrize("component", ["knowledge", "motivation", "capacity"])
def test_the_default_planner_finds_the_cheapest_plan_at_every_level(
        component: str, base_cost: float) -> None:
    scenario = replace(load_scenario(PAPER), base_cost=base_cost)
    alone_worse = 0
    for level in range(11):
        human = scenario.state.of("human").with_component(component, float(level), None)
        state = scenario.state.with_agent("human", human)
        best = solve(scenario, planner_named(DEFAULT_PLANNER, OPTIONS), state=state)
        expected = _best_paper_cost(component, level, base_cost, scenario.time_weight)
        assert best.cost == pytest.approx(expected, abs=0.01), level
        assert best.planner.startswith("portfolio/")
        again = solve(scenario, planner_named(DEFAULT_PLANNER, OPTIONS), state=state)
        assert again.plan == best.plan  # deterministic for a seed
        alone = solve(scenario, planner_named("kairos", OPTIONS), state=state)
        assert best.cost <= alone.cost + 0.01
        alone_worse += alone.cost > best.cost + 0.01
    if base_cost == 1.0 or component == "knowledge":
        # What the portfolio is for: Kairos alone misses the split plan (from level 1
        # on at base cost 1; at knowledge 0 at base cost 10).
        assert alone_worse >= 1


def test_the_portfolio_keeps_each_variant_and_the_plan_chosen(tmp_path: Path) -> None:
    scenario = replace(load_scenario(PAPER), base_cost=1.0, time_weight=0.1)
    state = scenario.state.with_agent("human", AgentState(knowledge=1, motivation=2))
    result = solve(scenario, planner_named(DEFAULT_PLANNER, OPTIONS, keep=tmp_path), state=state)
    assert result.cost == pytest.approx(28, abs=0.01)  # from the variant: time weighted 10x
    assert "(* 0.1 (total-time))" in (tmp_path / "problem.pddl").read_text()
    assert "(* 1 (total-time))" in (tmp_path / "time-x10" / "problem.pddl").read_text()
    assert (tmp_path / "plan.txt").read_text() == result.plan.to_val()
    assert result.problem == (tmp_path / "problem.pddl").read_text()  # the problem as stated


def test_the_portfolios_choice_is_kept_whole_in_the_cache(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    scenario = replace(load_scenario(PAPER), base_cost=1.0, time_weight=0.1)
    state = scenario.state.with_agent("human", AgentState(knowledge=1, motivation=2))
    portfolio, cache = DEFAULT_PLANNER, PlanCache(tmp_path)
    fresh = solve(scenario, planner_named(portfolio, OPTIONS), state=state)
    cold = solve(scenario, planner_named(portfolio, OPTIONS, cache=cache), state=state)
    monkeypatch.setattr(pipeline, "validate", None)  # a warm choice runs no VAL
    warm = solve(scenario, planner_named(portfolio, OPTIONS, cache=cache), state=state)
    for result in (cold, warm):
        assert (result.plan, result.cost, result.planner, result.problem) == \
            (fresh.plan, fresh.cost, fresh.planner, fresh.problem)
    assert warm.planner_time_s == cold.planner_time_s


def test_own_planner_through_a_command_template() -> None:
    template = CommandTemplate("kairos DOMAIN PROBLEM --format popf --threads 1")
    template_plan = solve(load_scenario(PAPER), planner_named(template, OPTIONS)).plan
    assert template_plan.actions == _solve(PAPER, "kairos").plan.actions


def test_out_dir_keeps_the_planner_files(tmp_path: Path) -> None:
    solve(load_scenario(PAPER), planner_named("kairos", OPTIONS, keep=tmp_path))
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "domain.pddl", "plan.txt", "planner-output.txt", "problem.pddl"]
    assert ";;;; Solution Found" in (tmp_path / "planner-output.txt").read_text()


@pytest.mark.parametrize("planner", [DEFAULT_PLANNER, "kairos"])
def test_no_planner_run_no_files(tmp_path: Path, planner: str) -> None:
    """A goal that holds is the empty plan, no planner run: nothing to keep."""
    scenario = load_scenario(PAPER)
    holds = replace(scenario, goal=scenario.init[:1])  # a fact of the initial world
    result = solve(holds, planner_named(planner, OPTIONS, keep=tmp_path / "kept"))
    assert result.plan.actions == () and not (tmp_path / "kept").exists()


def fake(mode: str, *extra: str) -> CommandTemplate:
    script = Path(__file__).parent / "fakes" / "planner.py"
    words = [sys.executable, str(script), mode, "DOMAIN", "PROBLEM", *extra]
    return CommandTemplate(shlex.join(words))


UNSOLVABLE = Path(__file__).parent / "fixtures" / "unsolvable.yaml"


@pytest.mark.parametrize("planner", ["lpg", "fast-downward"])
def test_unsolvable_problem_is_reported_as_such(planner: str) -> None:
    with pytest.raises(Unsolvable, match=f"{planner} proved the problem unsolvable"):
        solve(load_scenario(UNSOLVABLE), planner_named(planner, OPTIONS)).solved()


def test_kairos_cannot_prove_it_and_times_out() -> None:
    # Kairos searches the (finite) state space rather than proving the goals mutex.
    with pytest.raises(PlannerTimeout, match="kairos reached its time limit"):
        solve(load_scenario(UNSOLVABLE), planner_named("kairos", Options(timeout_s=1))).solved()


@pytest.mark.parametrize(("domain_name", "actions"), [("kitchen", 10), ("paper", 7)])
def test_lpg_plan_read_from_its_output_when_it_writes_no_file(tmp_path: Path, domain_name: str,
                                                              actions: int) -> None:
    """LPG's own output on each domain, with the plan file gone."""
    output = (ROOT / "tests" / "fixtures" / f"lpg-{domain_name}-stdout.txt").read_text()
    domain = load_domain(ROOT / "domains" / domain_name)
    plan = ADAPTERS["lpg"].outcome(Finished(0, output, tmp_path, 0.1), domain)
    assert plan is not None and len(plan.actions) == actions


def test_a_planner_failure_shows_the_planners_first_error() -> None:
    """Kairos exits 0 on a problem it rejects; its error line is the message, whatever
    the length of what follows it."""
    domain = load_domain(ROOT / "domains" / "paper")
    problem = ("(define (problem x) (:domain hrc-boxes) (:objects r - robot l - place)\n"
               "(:init) (:goal (and (at r l))))\n")
    run = run_planner(ADAPTERS["kairos"], domain, problem, OPTIONS)
    assert run.plan is None and run.error is not None
    with pytest.raises(PlannerRejected, match=r"kairos refused .*unknown type 'place'"):
        raise run.error


class _VariantFails(Kairos):
    """Kairos, but the portfolio's variant (the time term weighted 10x) crashes."""

    def command(self, domain: Path, problem: Path, options: Options) -> list[str]:
        if problem.is_file() and "(* 1.25 (total-time))" in problem.read_text():
            return [sys.executable, "-c", "raise SystemExit(3)"]  # a crash, no plan
        return super().command(domain, problem, options)


def test_a_variant_without_a_plan_leaves_the_plan_as_stated() -> None:
    scenario = load_scenario(PAPER)
    alone = solve(scenario, planner_named("kairos", OPTIONS))
    result = solve(scenario, Portfolio(Solver(_VariantFails(), OPTIONS)))
    assert result.plan == alone.plan and result.planner == "portfolio/kairos"
    # No plan for the problem as stated: its outcome is the portfolio's.
    with pytest.raises((Unsolvable, PlannerTimeout)):
        solve(load_scenario(UNSOLVABLE),
              planner_named(DEFAULT_PLANNER, Options(timeout_s=1))).solved()


def test_a_choice_with_a_variant_passed_over_is_not_kept(tmp_path: Path) -> None:
    """A variant without a plan (a timeout, say) is tried again next time."""
    cache = PlanCache(tmp_path)
    portfolio = Cached(Portfolio(Cached(Solver(_VariantFails(), OPTIONS), cache)), cache, None)
    result = solve(load_scenario(PAPER), portfolio)
    assert result.planner == "portfolio/kairos"
    assert len(list(tmp_path.rglob("*.json"))) == 1  # the problem as stated's plan alone


def test_a_portfolio_starts_with_the_problem_as_stated() -> None:
    with pytest.raises(ValueError, match="as stated"):
        Portfolio(Solver(Kairos()), time_factors=(10.0,))


def _variant_solved(path: Path, motivation: float,
                    factor: float = 10.0) -> tuple[pipeline.PlanRequest, PlanResult]:
    """The problem of ``path`` with its human's motivation at ``motivation``, and Kairos's
    result on its variant whose time term is weighted ``factor`` times."""
    scenario = load_scenario(path)
    human = next(a.name for a in scenario.agents if a.kind.value == "human")
    scenario = scenario.with_state(scenario.state.with_agent(
        human, replace(scenario.state.of(human), motivation=motivation)))
    request = pipeline.PlanRequest.of(scenario)
    variant = replace(request, scenario=replace(
        scenario, time_weight=scenario.time_weight * factor))
    return request, Solver(Kairos(), OPTIONS).solve(variant)


@pytest.mark.parametrize("motivation", [0.0, 2.0, 7.5])
@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_a_variants_value_as_stated_is_vals(path: Path, motivation: float) -> None:
    """The portfolio computes the value of a variant's plan under the problem as stated
    from the variant's value and the makespan; VAL, run on the problem as stated, gives
    the same number."""
    request, result = _variant_solved(path, motivation)
    computed = pipeline.stated_value(request.domain.text(False), request.problem(), result)
    assert "under the metric of another time weight" in computed.report, "computed, not VAL's"
    assert computed.value == validate(request.domain.text(False), request.problem(),
                                      result.plan.to_val()).value


def test_a_value_under_another_metric_is_vals() -> None:
    request, result = _variant_solved(PAPER, 2.0)
    stated = request.problem().replace("(+ (total-cost) (* ", "(+ (* 2 (total-cost)) (* ")
    computed = pipeline.stated_value(request.domain.text(False), stated, result)
    assert "another time weight" not in computed.report, "VAL's, not computed"
    assert computed.value == validate(request.domain.text(False), stated,
                                      result.plan.to_val()).value


@pytest.mark.parametrize("name", ["paper", "paper-interact", "team"])
def test_a_variant_whose_plan_val_checked_already_is_valued_without_it(
        name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """A plan VAL accepted for the problem as stated, planned again for a variant that
    differs in the metric's time weight, is revalued rather than checked by VAL again:
    its value is the one VAL gives it for the variant."""
    request = pipeline.PlanRequest.of(load_scenario(ROOT / "problems" / f"{name}.yaml"))
    variant = replace(request, scenario=replace(
        request.scenario, time_weight=request.scenario.time_weight * 10))
    monkeypatch.setattr(pipeline, "_VERDICTS", Recent(pipeline.VERDICTS_KEPT))  # others' left
    stated = Solver(Kairos(), OPTIONS).solve(request)
    checked: list[str] = []

    def counted(*files: str) -> Validation:
        checked.append(files[1])
        return validate(*files)

    monkeypatch.setattr(pipeline, "validate", counted)
    result = Solver(Kairos(), OPTIONS).solve(variant)
    assert result.plan.to_val() == stated.plan.to_val(), "the same plan for both (Kairos)"
    assert checked == [] and "another time weight" in result.validation.report
    assert result.cost == validate(request.domain.text(False), variant.problem(),
                                   result.plan.to_val()).value


@pytest.mark.parametrize("motivation", [0.0, 3.0])
def test_a_portfolio_at_once_chooses_as_one_at_a_time(motivation: float) -> None:
    scenario = load_scenario(PAPER)
    scenario = scenario.with_state(scenario.state.with_agent(
        "human", replace(scenario.state.of("human"), motivation=motivation)))
    at_once, in_turn = (solve(scenario, Portfolio(Solver(Kairos(), OPTIONS), at_once=flag))
                        for flag in (True, False))
    assert (at_once.plan, at_once.cost, at_once.planner, at_once.problem) == \
        (in_turn.plan, in_turn.cost, in_turn.planner, in_turn.problem)
    assert [a.where for a in at_once.runs] == [a.where for a in in_turn.runs] == \
        ["", "time-x10"]
    # The planner time is what the answer waited on: runs at once overlap, in turn add up.
    assert at_once.planner_time_s == max(a.run.wall_time_s for a in at_once.runs)
    assert in_turn.planner_time_s == sum(a.run.wall_time_s for a in in_turn.runs)
