"""The planning pipeline in one place: scenario -> PDDL -> planner -> validated plan."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from hrcplan.cache import PlanCache, plan_from_data, plan_to_data
from hrcplan.domain import Domain, check_scenario, load_domain
from hrcplan.errors import InvalidPlan, PlannerCrashed, PlannerTimeout, PlanParseError, Unsolvable
from hrcplan.files import write_whole
from hrcplan.plan import Plan
from hrcplan.planners import Adapter, Options, Portfolio, run_planner
from hrcplan.render import render_problem
from hrcplan.scenario import Atom, Scenario, StateModel
from hrcplan.validate import Validation, check_cost, validate


@dataclass(frozen=True)
class PlanResult:
    """A plan that VAL accepted, with where it came from.

    ``validation`` is VAL's verdict on the plan as scheduled, against the
    durative domain, so costs compare across planners; for a classical planner
    its sequential plan was validated against the classical twin as well.
    """

    planner: str
    plan: Plan
    validation: Validation
    planner_time_s: float
    problem: str
    stopped_at_limit: bool = False

    @property
    def cost(self) -> float:
        return self.validation.value


def scenario_domain(scenario: Scenario) -> Domain:
    domain = load_domain(scenario.domain_dir)
    check_scenario(scenario, domain)
    return domain


def solve(
    scenario: Scenario,
    adapter: Adapter,
    options: Options,
    *,
    facts: Iterable[Atom] | None = None,
    state: StateModel | None = None,
    keep: Path | None = None,
    cache: PlanCache | None = None,
    domain: Domain | None = None,
) -> PlanResult:
    """Plan from ``facts`` (default: the initial world) with ``state`` costs, and validate.

    ``domain`` is the scenario's domain as a run read it at its start (default:
    read now); ``keep``, if given, is a directory that receives the domain, the problem,
    the planner's raw output and the plan (and the cache is not used);
    ``cache`` returns a validated plan of an identical problem solved before.
    """
    domain = scenario_domain(scenario) if domain is None else domain
    facts = scenario.initial_facts(domain.roles) if facts is None else frozenset(facts)
    if isinstance(adapter, Portfolio):
        return _solve_portfolio(scenario, adapter, options, facts, state, keep, cache, domain)
    problem = render_problem(scenario, domain, facts=facts, state=state)
    if set(scenario.goal) <= facts:
        # Nothing to do (an empty goal, or one that holds): some planners crash on
        # such a problem, and the empty plan is the answer; its metric value is 0.
        return PlanResult(adapter.name, Plan(()), Validation(0.0, "the goal holds already"),
                          0.0, problem)
    planner_problem = problem
    if adapter.classical:
        planner_problem = render_problem(scenario, domain, facts=facts, state=state,
                                         classical=True)
    if cache is None or keep is not None:
        return _planned(adapter, domain, planner_problem, problem, options, keep)
    placeholder = adapter.command(Path("DOMAIN"), Path("PROBLEM"), options)
    key = cache.key(placeholder, domain.text(adapter.classical), domain.text(False),
                    planner_problem, problem)
    if (hit := cache.get(key)) is None:
        with cache.solving(key, options.timeout_s):
            if (hit := cache.get(key)) is None:  # nor by a process that held the lock
                result = _planned(adapter, domain, planner_problem, problem, options, None)
                cache.put(key, _entry(result))
                return result
    return _kept(hit, problem)


def _entry(result: PlanResult) -> dict[str, Any]:
    """A plan cache entry's record of ``result``."""
    return {"planner": result.planner, "plan": plan_to_data(result.plan),
            "value": result.cost, "planner_time_s": result.planner_time_s,
            "stopped_at_limit": result.stopped_at_limit}


def _kept(hit: dict[str, Any], problem: str) -> PlanResult:
    """The result a plan cache entry records, for ``problem``."""
    return PlanResult(hit["planner"], plan_from_data(hit["plan"]),
                      Validation(hit["value"], "(from the plan cache)"),
                      hit["planner_time_s"], problem, hit["stopped_at_limit"])


def _planned(adapter: Adapter, domain: Domain, planner_problem: str, problem: str,
             options: Options, keep: Path | None) -> PlanResult:
    """The planner's plan for ``planner_problem``, validated by VAL against ``problem``."""
    run = run_planner(adapter, domain, planner_problem, options, keep=keep)
    if adapter.classical:
        sequential = "".join(f"({' '.join((name, *args))})\n" for name, args in run.plan.sequence)
        validate(domain.text(True), planner_problem, sequential)
    verdict = validate(domain.text(False), problem, run.plan.to_val())
    if not adapter.classical and adapter.reports_metric:
        check_cost(verdict, run.plan.planner_cost, run.planner)
    if keep is not None:
        write_whole(keep / "plan.txt", run.plan.to_val())
    return PlanResult(run.planner, run.plan, verdict, run.wall_time_s, problem,
                      run.stopped_at_limit)


NO_PLAN = (Unsolvable, PlannerTimeout, PlannerCrashed, PlanParseError, InvalidPlan)
"""What one planner run may end in without a plan."""


def _solve_portfolio(scenario: Scenario, portfolio: Portfolio, options: Options,
                     facts: frozenset[Atom], state: StateModel | None, keep: Path | None,
                     cache: PlanCache | None, domain: Domain) -> PlanResult:
    """``_choose``'s plan, kept whole in the cache (its choice then needs no VAL run)
    when every variant got a plan: one passed over (a timeout, say) is tried again."""
    if cache is None or keep is not None:
        return _choose(scenario, portfolio, options, facts, state, keep, cache, domain)[0]
    problem = render_problem(scenario, domain, facts=facts, state=state)
    placeholder = portfolio.planner.command(Path("DOMAIN"), Path("PROBLEM"), options)
    key = cache.key(portfolio.name, portfolio.time_factors, portfolio.tolerance, placeholder,
                    domain.text(False), problem)
    if (hit := cache.get(key)) is not None:
        return _kept(hit, problem)
    result, every = _choose(scenario, portfolio, options, facts, state, None, cache, domain)
    if every:
        cache.put(key, _entry(result))
    return result


def _choose(scenario: Scenario, portfolio: Portfolio, options: Options,
            facts: frozenset[Atom], state: StateModel | None, keep: Path | None,
            cache: PlanCache | None, domain: Domain) -> tuple[PlanResult, bool]:
    """The portfolio's planner on each variant; the cheapest plan as VAL values it
    against the problem as stated (ties: the earlier variant). Planner time is the
    variants' total. A variant that gets no plan (a timeout, a crash, a plan VAL
    rejects) is passed over: the problem as stated decides whether there is a
    plan. Each run has the whole ``options.timeout_s``. ``keep`` receives the
    files of the problem as stated, the plan chosen, and each other variant's
    files in ``time-xFACTOR/``. Also whether every variant got a plan."""
    best: PlanResult | None = None
    spent = 0.0
    tried = set()
    every = True
    for factor in portfolio.time_factors:
        variant = replace(scenario, time_weight=scenario.time_weight * factor)
        if variant.time_weight in tried:
            continue  # no time term (time_weight 0): every factor is the problem as stated
        tried.add(variant.time_weight)
        where = keep / f"time-x{factor:g}" if keep and best is not None else keep
        if best is None:
            best = solve(variant, portfolio.planner, options, facts=facts, state=state,
                         keep=where, cache=cache, domain=domain)
            spent += best.planner_time_s
            continue
        try:
            result = solve(variant, portfolio.planner, options, facts=facts, state=state,
                           keep=where, cache=cache, domain=domain)
            spent += result.planner_time_s
            verdict = validate(domain.text(False), best.problem,
                               result.plan.to_val())
        except NO_PLAN:
            every = False
            continue
        if verdict.value < best.cost - portfolio.tolerance:
            best = replace(result, validation=verdict, problem=best.problem)
    assert best is not None  # the first factor is 1: the problem as stated
    if keep is not None:
        write_whole(keep / "plan.txt", best.plan.to_val())  # the plan chosen
    return replace(best, planner=f"{portfolio.name}/{best.planner}", planner_time_s=spent), every
