"""The planning stage: a request in, a result with a status out.

A ``Planner`` turns a ``PlanRequest`` (the scenario, its domain, the world's
facts and the agents' state) into a ``PlanResult``. The stages compose:
``Solver`` renders the problem, runs one planner (hrcplan.planners) and has
VAL validate its plan; ``Portfolio`` asks a planner on variants of the
request and keeps the cheapest plan as VAL values it; ``Cached`` reuses
results of identical requests; ``Keeping`` writes each request's files into
a directory. ``planner_named`` builds the stack the command line asks for.

No plan is a result (unsolvable, timeout, crashed, unreadable, invalid,
refused), which a controller and a sweep reason about; a planner that is not
installed is an exception that stops the command.
"""

from __future__ import annotations

import itertools
import logging
import os
import re
import threading
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field, replace
from enum import Enum
from functools import cached_property
from pathlib import Path
from typing import Protocol

from hrcplan.cache import Entry, PlanCache
from hrcplan.domain import Domain, scenario_domain
from hrcplan.errors import (
    HrcplanError,
    InvalidPlan,
    PlannerCrashed,
    PlannerRejected,
    PlannerTimeout,
    PlanParseError,
    Unsolvable,
)
from hrcplan.files import write_whole
from hrcplan.improve import ITERATIONS, improve
from hrcplan.memo import Recent
from hrcplan.plan import Plan
from hrcplan.planners import ADAPTERS, Adapter, Kairos, Options, PlannerRun, run_planner
from hrcplan.process import end_running_planners
from hrcplan.render import render_problem
from hrcplan.scenario import Atom, Scenario, StateModel
from hrcplan.validate import Validation, check_cost, validate

log = logging.getLogger(__name__)


class PlanStatus(str, Enum):
    """How asking for a plan ended."""

    SOLVED = "solved"
    UNSOLVABLE = "unsolvable"
    TIMEOUT = "timeout"
    CRASHED = "crashed"
    UNREADABLE = "unreadable"
    """The planner printed something that is not a plan in its format."""
    INVALID = "invalid"
    """VAL rejected the plan (or its value differs from the planner's claim)."""
    REFUSED = "refused"
    """The planner refused its input or options: a configuration error, which stops
    a command rather than end one run."""

    @classmethod
    def of(cls, error: HrcplanError) -> PlanStatus:
        for kind, status in _STATUS:
            if isinstance(error, kind):
                return status
        raise TypeError(f"{type(error).__name__} is not an outcome of planning") from error


_STATUS: tuple[tuple[type[HrcplanError], PlanStatus], ...] = (
    (Unsolvable, PlanStatus.UNSOLVABLE), (PlannerTimeout, PlanStatus.TIMEOUT),
    (PlannerCrashed, PlanStatus.CRASHED), (PlanParseError, PlanStatus.UNREADABLE),
    (InvalidPlan, PlanStatus.INVALID), (PlannerRejected, PlanStatus.REFUSED))


@dataclass(frozen=True)
class PlanRequest:
    """What to plan: ``scenario``'s goal from ``facts`` with ``state``'s costs, in ``domain``."""

    scenario: Scenario
    domain: Domain
    facts: frozenset[Atom]
    state: StateModel

    @classmethod
    def of(cls, scenario: Scenario, *, domain: Domain | None = None,
           facts: Iterable[Atom] | None = None, state: StateModel | None = None) -> PlanRequest:
        """A request; the domain is read (and checked) if not given, the facts and state
        default to the scenario's initial ones."""
        domain = scenario_domain(scenario) if domain is None else domain
        return cls(scenario, domain,
                   scenario.initial_facts(domain.roles) if facts is None else frozenset(facts),
                   scenario.state if state is None else state)

    def problem(self, classical: bool = False) -> str:
        return render_problem(self.scenario, self.domain, facts=self.facts, state=self.state,
                              classical=classical)

    @property
    def goal_holds(self) -> bool:
        return set(self.scenario.goal) <= self.facts


@dataclass(frozen=True)
class Found:
    """A plan that VAL accepted, with VAL's verdict on it as scheduled, against the
    durative domain (so costs compare across planners)."""

    plan: Plan
    validation: Validation


@dataclass(frozen=True)
class Attempt:
    """A planner run made for a request: where its files are kept (a subdirectory of
    the request's, "" for the request's own), and whether VAL accepted its plan."""

    where: str
    run: PlannerRun
    accepted: bool


@dataclass(frozen=True)
class PlanResult:
    """How a request ended: a plan VAL accepted (``found``), or why there is none.

    ``problem`` is the problem as stated (durative); ``runs`` are the planner runs
    made for it; ``complete`` is False when a portfolio passed over a variant
    that got no plan (its choice is then not kept in a cache).
    """

    status: PlanStatus
    planner: str
    problem: str
    planner_time_s: float = 0.0
    """The time the answer waited on planner runs (wall clock, VAL's runs not counted): a
    portfolio's variants' times, a variant without a plan's too, added when they ran one
    after another, the longest when they ran at once (each run's own is in ``runs``).
    For a plan from the plan cache, the time it took when it was solved."""
    found: Found | None = None
    error: HrcplanError | None = None
    stopped_at_limit: bool = False
    runs: tuple[Attempt, ...] = ()
    complete: bool = True

    def __post_init__(self) -> None:
        if (self.status is PlanStatus.SOLVED) != (self.found is not None) or \
                (self.found is None) == (self.error is None):
            raise ValueError(f"a {self.status.value} result has a plan exactly when solved, "
                             "and an error exactly when not")

    def solved(self) -> Found:
        """The plan and VAL's verdict; raises why there is none."""
        if self.found is None:
            assert self.error is not None  # __post_init__
            raise self.error
        return self.found

    @property
    def plan(self) -> Plan:
        return self.solved().plan

    @property
    def validation(self) -> Validation:
        return self.solved().validation

    @property
    def cost(self) -> float:
        return self.solved().validation.value


class Planner(Protocol):
    """A way to answer plan requests."""

    @property
    def name(self) -> str: ...

    def solve(self, request: PlanRequest) -> PlanResult: ...

    def key(self, request: PlanRequest) -> tuple[object, ...]:
        """All that the answer to ``request`` depends on (a plan cache's key)."""
        ...


@dataclass(frozen=True)
class Solver:
    """One planner on the request; its plan validated by VAL against the problem as
    stated (for a classical planner, its sequential plan against the classical twin
    as well)."""

    adapter: Adapter
    options: Options = field(default_factory=Options)

    @property
    def name(self) -> str:
        return self.adapter.name

    @cached_property
    def _placeholder(self) -> str:
        """The planner's command line, its files' names left out (as a text: a key's
        parts are hashed as their texts)."""
        return str(self.adapter.command(Path("DOMAIN"), Path("PROBLEM"), self.options))

    def key(self, request: PlanRequest) -> tuple[object, ...]:
        classical = self.adapter.classical
        # The time limit too: not every planner's command line carries it (LPG's does not,
        # a template's need not), and a plan found in 30 s may not come in 1.
        stated = request.problem()  # looked up once: each lookup checks the template files
        return (self._placeholder, self.options.timeout_s, self.options.patience_s,
                request.domain.text(classical), request.domain.text(False),
                request.problem(True) if classical else stated, stated)

    def solve(self, request: PlanRequest) -> PlanResult:
        problem = request.problem()
        if request.goal_holds:
            # Nothing to do (an empty goal, or one that holds): some planners crash on
            # such a problem, and the empty plan is the answer; its metric value is 0.
            return PlanResult(PlanStatus.SOLVED, self.name, problem, found=Found(
                Plan(()), Validation(0.0, "the goal holds already")))
        given = request.problem(True) if self.adapter.classical else problem
        run = run_planner(self.adapter, request.domain, given, self.options)
        log.info("%s: %s after %.3f s", self.name,
                 "a plan" if run.error is None else run.error, run.wall_time_s)
        found = run.error if run.plan is None else self._validated(request, run.plan, given)
        if isinstance(found, HrcplanError):
            return PlanResult(PlanStatus.of(found), run.planner, problem, run.wall_time_s,
                              error=found, stopped_at_limit=run.stopped_at_limit,
                              runs=(Attempt("", run, False),))
        return PlanResult(PlanStatus.SOLVED, run.planner, problem, run.wall_time_s, found,
                          stopped_at_limit=run.stopped_at_limit, runs=(Attempt("", run, True),))

    def _validated(self, request: PlanRequest, plan: Plan,
                   given: str) -> Found | InvalidPlan | PlannerTimeout:
        try:
            if self.adapter.classical:
                validate(request.domain.text(True), given, "".join(
                    f"({' '.join((name, *args))})\n" for name, args in plan.sequence))
            verdict = validated(request.domain.text(False), request.problem(), plan)
            if not self.adapter.classical and self.adapter.reports_metric:
                check_cost(verdict, plan.planner_cost, self.name)
        except (InvalidPlan, PlannerTimeout) as rejected:  # or VAL ran out of time
            return rejected
        return Found(plan, verdict)


@dataclass(frozen=True)
class Portfolio:
    """One planner on the request as stated and on variants of it; the plan VAL values
    cheapest *under the problem as stated* wins.

    A variant multiplies the metric's time term by a factor. Kairos's searches
    charge the time term action by action, as if the actions ran one after
    another, so they undervalue plans in which the agents work in parallel: on
    the paper scenario, from a human cost of 2 on, Kairos alone hands
    everything to the robot (cost 32) although the split plan costs 28. With
    the time term weighted 10 times, Kairos returns the split plan, and VAL
    says which of the two is cheaper. The variant as stated comes first, and a
    later one replaces the plan in hand only if it is cheaper by more than
    ``tolerance`` (the planners' small time separations show in VAL's value),
    so the portfolio is never worse than the planner alone, ties keep its plan,
    and the choice is as deterministic as the planner is for a seed.

    A variant that gets no plan (a timeout, a crash, a plan VAL rejects) is
    passed over: the problem as stated decides whether there is a plan. Each
    run has the planner's whole time limit; the planner time is the total of
    the variants that got a plan. ``at_once``: the variants run at the same time,
    one thread each (for a single request on a machine with cores to spare; a
    sweep's workers keep theirs busy already); the choice is made in the variants'
    order, whichever finished first.
    """

    planner: Planner
    time_factors: tuple[float, ...] = (1.0, 10.0)
    tolerance: float = 0.01
    at_once: bool = False

    def __post_init__(self) -> None:
        if not self.time_factors or self.time_factors[0] != 1.0:
            raise ValueError("a portfolio starts with the problem as stated (factor 1)")

    @property
    def name(self) -> str:
        return "portfolio"

    def key(self, request: PlanRequest) -> tuple[object, ...]:
        return (self.name, self.time_factors, self.tolerance, *self.planner.key(request))

    def _variants(self, request: PlanRequest) -> list[tuple[float, PlanRequest]]:
        tried, variants = set(), []
        for factor in self.time_factors:
            scenario = replace(request.scenario,
                               time_weight=request.scenario.time_weight * factor)
            if scenario.time_weight not in tried:  # time_weight 0: every factor is the same
                tried.add(scenario.time_weight)
                variants.append((factor, replace(request, scenario=scenario)))
        return variants

    def solve(self, request: PlanRequest) -> PlanResult:
        variants = self._variants(request)
        together = self.at_once and len(variants) > 1
        results = iter(self._solved_at_once(variants) if together
                       else (self.planner.solve(variant) for _, variant in variants))
        best = next(results)
        if best.found is None:
            return replace(best, planner=f"{self.name}/{best.planner}")
        spent, runs, complete = best.planner_time_s, list(best.runs), True
        for (factor, _), result in zip(variants[1:], results, strict=False):
            runs += [replace(a, where=f"time-x{factor:g}/{a.where}".rstrip("/"))
                     for a in result.runs]
            if result.status is PlanStatus.REFUSED:
                return replace(result, planner=f"{self.name}/{result.planner}",
                               runs=tuple(runs))
            # The time waited on planners: variants run at once overlap, in turn add up.
            spent = max(spent, result.planner_time_s) if together \
                else spent + result.planner_time_s
            if result.found is None:
                complete = False
                continue
            try:
                verdict = stated_value(request.domain.text(False), best.problem, result)
            except (InvalidPlan, PlannerTimeout):
                complete = False
                continue
            if verdict.value < best.cost - self.tolerance:
                best = replace(result, found=Found(result.plan, verdict), problem=best.problem)
        return replace(best, planner=f"{self.name}/{best.planner}", planner_time_s=spent,
                       runs=tuple(runs), complete=complete)

    def _solved_at_once(self, variants: list[tuple[float, PlanRequest]]) -> list[PlanResult]:
        """Each variant's result, in the variants' order, the first solved in this thread
        and each other in a thread of its own at the same time."""
        for _, variant in variants:
            variant.problem()  # rendered here: each thread then finds it rendered
        others = [_Solving(self.planner, variant) for _, variant in variants[1:]]
        for other in others:
            other.start()
        try:
            first = self.planner.solve(variants[0][1])
        except BaseException as stopped:
            if not isinstance(stopped, Exception):  # Ctrl-C: the others' planners too
                end_running_planners()
            for other in others:
                other.join()
            raise
        return [first, *(other.result() for other in others)]


class _Solving(threading.Thread):
    """A planner solving one request in a thread of its own."""

    def __init__(self, planner: Planner, request: PlanRequest) -> None:
        super().__init__(name=f"hrcplan-{planner.name}", daemon=True)
        self.planner, self.request = planner, request
        self.outcome: PlanResult | BaseException | None = None

    def run(self) -> None:
        try:
            self.outcome = self.planner.solve(self.request)
        except BaseException as error:  # handed to the thread that waits for the result
            self.outcome = error

    def result(self) -> PlanResult:
        self.join()
        if isinstance(self.outcome, BaseException):
            raise self.outcome
        assert self.outcome is not None  # run() ended
        return self.outcome


METRIC = re.compile(r"\(:metric\s+minimize\s+\(\+\s+\(total-cost\)\s+\(\*\s+"
                    r"(\d+(?:\.\d+)?)\s+\(total-time\)\s*\)\s*\)\s*\)")
"""The metric the shipped problem templates write: total-cost plus a weighted makespan."""
SHORT_DIGITS = 8
"""At most this many significant digits: a value VAL prints (to 10) without rounding."""


def stated_value(domain: str, stated: str, result: PlanResult) -> Validation:
    """VAL's verdict on the plan of ``result`` (solved for a variant of the problem
    ``stated`` whose metric weighs the makespan differently) under ``stated``: computed
    from the variant's verdict where revalued() can, else VAL's, run on ``stated``."""
    return revalued(result.validation, result.plan, result.problem, stated) or \
        validate(domain, stated, result.plan.to_val())


def revalued(verdict: Validation, plan: Plan, problem: str, other: str) -> Validation | None:
    """VAL's ``verdict`` on ``plan`` for ``problem``, as VAL would give it for ``other``,
    when the two problems differ in the metric's time weight alone (a portfolio's
    variants); None otherwise.

    The plan is then valid for both, and its value under ``other`` is its value
    under ``problem`` plus the difference of the weights times the makespan: VAL's
    to the digit when both values are short decimals (as the shipped domains' costs
    and weights make them), where the 10 digits VAL prints round neither.
    """
    ours, theirs = METRIC.search(problem), METRIC.search(other)
    if ours is None or theirs is None or \
            problem[:ours.start(1)] + theirs.group(1) + problem[ours.end(1):] != other:
        return None
    makespan = max((float(f"{a.start:.4f}") + float(f"{a.duration:.4f}")
                    for a in plan.actions), default=0.0)  # as VAL reads the plan
    value = verdict.value + (float(theirs.group(1)) - float(ours.group(1))) * makespan
    if not (_short(verdict.value) and _short(value)):
        return None
    return Validation(float(f"{value:.10g}"), verdict.report +
                      f"\n(value under the metric of another time weight: {value:.10g})\n")


VERDICTS_KEPT = 64
_VERDICTS: Recent[tuple[str, str, str], tuple[str, Validation]] = Recent(VERDICTS_KEPT)
"""VAL's last verdicts in this process, by domain, problem without its metric's time
weight, and plan: each with the problem it was given for."""


def validated(domain: str, problem: str, plan: Plan) -> Validation:
    """VAL's verdict on ``plan`` for ``problem`` (InvalidPlan if it rejects it); a plan VAL
    accepted for a problem that differs only in the metric's time weight is revalued
    instead of run through VAL again: a portfolio's variants get the same plan more
    often than not (63 of Table I's 97 problems). The same problem and plan again go to
    VAL again (a plan cache keeps repeated requests' results)."""
    text = plan.to_val()
    weight = METRIC.search(problem)
    if weight is None:
        return validate(domain, problem, text)
    key = (domain, problem[:weight.start(1)] + problem[weight.end(1):], text)
    seen = _VERDICTS.get(key)
    if seen is not None and seen[0] != problem and \
            (verdict := revalued(seen[1], plan, seen[0], problem)) is not None:
        return verdict
    verdict = validate(domain, problem, text)
    _VERDICTS.put(key, (problem, verdict))
    return verdict


def _short(value: float) -> bool:
    digits = f"{abs(value):.9e}".split("e")[0].replace(".", "").rstrip("0")
    return len(digits) <= SHORT_DIGITS


class Around:
    """A stage around another planner: its name and its requests' keys are that
    planner's."""

    planner: Planner

    @property
    def name(self) -> str:
        return self.planner.name

    def key(self, request: PlanRequest) -> tuple[object, ...]:
        return self.planner.key(request)


@dataclass(frozen=True)
class Cached(Around):
    """A planner whose solved results are kept in a plan cache and reused for identical
    requests (a portfolio's only when it passed over no variant). A process about to
    solve holds the key's lock, so another one meeting the same request waits for the
    entry rather than solve it again."""

    planner: Planner
    cache: PlanCache
    wait_s: float | None = 30.0
    """At most how long to wait for another process solving the same request; None:
    take no lock (a portfolio's: its members hold their own while they solve)."""

    def solve(self, request: PlanRequest) -> PlanResult:
        if request.goal_holds:  # the empty plan costs no planner run: nothing to keep
            return self.planner.solve(request)
        key = self.cache.key(*self.planner.key(request))
        if (hit := self._hit(key, request)) is not None:
            return hit
        if self.wait_s is None:
            return self._solved(key, request)
        with self.cache.solving(key, self.wait_s):
            if (hit := self._hit(key, request)) is not None:  # solved by the lock's holder
                return hit
            return self._solved(key, request)

    def _solved(self, key: str, request: PlanRequest) -> PlanResult:
        result = self.planner.solve(request)
        if result.found is not None and result.complete:
            self.cache.put(key, Entry(result.planner, result.plan, result.cost,
                                      result.planner_time_s, result.stopped_at_limit))
        return result

    def _hit(self, key: str, request: PlanRequest) -> PlanResult | None:
        where = (self.cache.directory, key)
        if (result := _HITS.get(where)) is None:
            if (hit := self.cache.get(key)) is None:
                return None
            result = PlanResult(PlanStatus.SOLVED, hit.planner, request.problem(),
                                hit.planner_time_s,
                                Found(hit.plan, Validation(hit.value, "(from the plan cache)")),
                                stopped_at_limit=hit.stopped_at_limit)
            _HITS.put(where, result)
        log.info("%s: a plan from the cache (%s)", self.name, key[:12])
        return result


HITS_KEPT = 1024
_HITS: Recent[tuple[Path, str], PlanResult] = Recent(HITS_KEPT)
"""The results of the last HITS_KEPT cache entries this process read and verified, by
cache directory and key: a sweep worker meets the same requests run after run, and
reading, verifying and decoding an entry, and rendering its problem again, took a
third of a warm run. A key is all that the answer depends on (Planner.key), its
stated problem too, so a kept result is what reading the entry again would give; only
entries read are kept (one just written is read back first, as before)."""


@dataclass(frozen=True)
class Keeping(Around):
    """A planner that writes each request's files into ``directory``: the domain and
    problem each planner run was given, what it printed, and the plan chosen (a
    portfolio's other variants in ``time-xFACTOR/``). ``numbered``: each request in a
    ``plan-N/`` of its own, N counting from 0 (a controller's plans)."""

    planner: Planner
    directory: Path
    numbered: bool = False
    _count: Iterator[int] = field(default_factory=itertools.count, repr=False)

    def solve(self, request: PlanRequest) -> PlanResult:
        where = self.directory / f"plan-{next(self._count)}" if self.numbered \
            else self.directory
        result = self.planner.solve(request)
        for attempt in result.runs:
            here = where / attempt.where if attempt.where else where
            write_whole(here / "domain.pddl", attempt.run.domain)
            write_whole(here / "problem.pddl", attempt.run.problem)
            write_whole(here / "planner-output.txt", attempt.run.output)
            if attempt.where and attempt.accepted and attempt.run.plan is not None:
                write_whole(here / "plan.txt", attempt.run.plan.to_val())
        if result.found is not None and result.runs:  # no run: the goal held, no files
            write_whole(where / "plan.txt", result.plan.to_val())  # the plan chosen
        return result


@dataclass(frozen=True)
class Improving(Around):
    """A planner whose plan is improved by giving chains of work to other agents (see the
    module's docstring); ``iterations``: at most this many candidates evaluated."""

    planner: Planner
    iterations: int = ITERATIONS
    tolerance: float = 0.01

    def __post_init__(self) -> None:
        if self.iterations < 0:
            raise ValueError("an improvement's budget is a number of candidates, 0 or more")

    def key(self, request: PlanRequest) -> tuple[object, ...]:
        return ("improving", self.iterations, self.tolerance, *self.planner.key(request))

    def solve(self, request: PlanRequest) -> PlanResult:
        result = self.planner.solve(request)
        if result.found is None or not result.plan.actions or not self.iterations:
            return result
        began = time.perf_counter()
        better = improve(request, result.plan, self.iterations, self.tolerance)
        spent = result.planner_time_s + time.perf_counter() - began
        if better is None:
            return replace(result, planner_time_s=spent)
        try:
            verdict = validate(request.domain.text(False), result.problem, better.to_val())
        except (InvalidPlan, PlannerTimeout) as rejected:  # the in-process model missed it
            log.info("improving: VAL did not accept the improved plan: %s", rejected)
            return replace(result, planner_time_s=spent)
        if verdict.value >= result.cost - self.tolerance:
            return replace(result, planner_time_s=spent)
        log.info("improving: %s's plan %g -> %g", result.planner, result.cost, verdict.value)
        return replace(result, planner=f"{result.planner}+improved", planner_time_s=spent,
                       found=Found(better, verdict))


PORTFOLIO = "portfolio"
IMPROVED = ("fast-downward-lama",)
"""Planners whose plans the command line's name gives improved (hrcplan.improve): LAMA's
first plan is far from the cheapest allocation, and what the optimal search would find."""
PLANNER_NAMES = (PORTFOLIO, *ADAPTERS)
DEFAULT_PLANNER = PORTFOLIO


def planner_named(name: str | Adapter, options: Options | None = None, *,
                  cache: PlanCache | None = None, keep: Path | None = None,
                  numbered: bool = False, at_once: bool = True) -> Planner:
    """The planner the command line names (or an adapter: a user's command template),
    with a plan cache, or keeping its files in ``keep`` (then without the cache: the
    files come from a planner run). ``at_once``: a portfolio runs its variants at the
    same time, on a machine with more than one core (not for a sweep's workers)."""
    options = Options() if options is None else options
    cache = None if keep is not None else cache

    def one(adapter: Adapter) -> Planner:
        solver = Solver(adapter, options)
        return solver if cache is None else Cached(solver, cache, options.timeout_s)

    planner: Planner
    if name == PORTFOLIO:
        planner = Improving(Portfolio(one(Kairos()), at_once=at_once and (os.cpu_count() or 1) > 1))
        if cache is not None:
            planner = Cached(planner, cache, None)
    elif name in IMPROVED:
        planner = Improving(one(ADAPTERS[name]))
    else:
        planner = one(name if isinstance(name, Adapter) else ADAPTERS[name])
    return planner if keep is None else Keeping(planner, keep, numbered)


def solve(scenario: Scenario, planner: Planner, *, facts: Iterable[Atom] | None = None,
          state: StateModel | None = None, domain: Domain | None = None) -> PlanResult:
    """``planner``'s answer for ``scenario`` (from ``facts`` with ``state``'s costs)."""
    return planner.solve(PlanRequest.of(scenario, domain=domain, facts=facts, state=state))
