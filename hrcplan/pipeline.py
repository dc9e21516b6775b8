"""The planning pipeline in one place: scenario -> PDDL -> planner -> validated plan."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from hrcplan.domain import Domain, check_scenario, load_domain
from hrcplan.files import write_whole
from hrcplan.plan import Plan
from hrcplan.planners import Adapter, Options, run_planner
from hrcplan.render import render_problem
from hrcplan.scenario import Atom, Scenario, StateModel
from hrcplan.validate import Validation, validate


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
) -> PlanResult:
    """Plan from ``facts`` (default: the initial world) with ``state`` costs, and validate.

    ``keep``, if given, is a directory that receives the domain, the problem,
    the planner's raw output and the plan.
    """
    domain = scenario_domain(scenario)
    facts = scenario.initial_facts() if facts is None else frozenset(facts)
    problem = render_problem(scenario, domain, facts=facts, state=state)
    planner_problem = problem
    if adapter.classical:
        planner_problem = render_problem(scenario, domain, facts=facts, state=state,
                                         classical=True)
    run = run_planner(adapter, domain, planner_problem, options, keep=keep)
    if adapter.classical:
        sequential = "".join(f"({' '.join((name, *args))})\n" for name, args in run.plan.sequence)
        validate(domain.classical_path, planner_problem, sequential)
    verdict = validate(domain.pddl_path, problem, run.plan.to_val())
    if keep is not None:
        write_whole(keep / "plan.txt", run.plan.to_val())
    return PlanResult(run.planner, run.plan, verdict, run.wall_time_s, problem,
                      run.stopped_at_limit)
