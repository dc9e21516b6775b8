"""Cost terms of the durative domain, and the classical twin generated from it.

The ``pddl`` package rejects durative actions, and these tasks are plain
rewrites of the domain's s-expressions, so they work on hrcplan.durative's
reading of the text; the twin written here is then parsed by the ``pddl``
package like a hand-written one, and VAL checks every plan against the
durative domain as before.

A **cost term** is an action's ``(increase (total-cost) EXPR)``. EXPR is made
of numbers, ``(base-cost)``, ``(knowledge ?a)``, ``(motivation ?a)`` and
``(capacity ?a ?l)`` for the acting agent ?a (the first parameter) and one
location parameter ?l, combined with ``+ - * /``. The **classical twin** has,
for each durative action, one instantaneous action with all its conditions
(at start, over all, at end) as the precondition and all its effects, and
its cost as a static fluent ``(cost-ACTION ?a ?l)`` that the renderer fills
in from the cost term, the scenario's state and the action's duration.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Protocol

from hrcplan.durative import (
    NUMBERS,
    DurativeSource,
    SExpr,
    at,
    conjuncts,
    is_a,
    keyword,
    number,
    parameters,
    read_durative,
    show,
    timed,
    types_of,
    untimed,
)
from hrcplan.errors import DomainError

TypeCheck = Callable[[str], bool]
STATE_TERMS = {"knowledge": 1, "motivation": 1, "capacity": 2, "base-cost": 0}
"""The functions a cost term may read, and how many arguments each takes."""
OPERATORS = ("+", "-", "*", "/")
STATE_NAMES = ("knowledge", "motivation", "capacity")
# Requirements a twin has no use for: what only durative or numeric planning needs.
_TEMPORAL = {":durative-actions", ":duration-inequalities", ":timed-initial-literals",
             ":continuous-effects", ":fluents"}


@dataclass(frozen=True)
class CostTerm:
    """What one action adds to total-cost, in the domain's own expression."""

    action: str
    expression: SExpr
    location: int
    """The index of the parameter whose capacity counts (a move's destination)."""

    def evaluate(self, knowledge: float, motivation: float, capacity: float,
                 base_cost: float) -> float:
        values = {"knowledge": knowledge, "motivation": motivation, "capacity": capacity,
                  "base-cost": base_cost}
        return _evaluate(self.expression, values)


def _evaluate(expr: SExpr, values: Mapping[str, float]) -> float:
    if isinstance(expr, str):
        return float(expr)
    head, *rest = expr
    if head in values:
        return values[str(head)]
    args = [_evaluate(e, values) for e in rest]
    if head == "+":
        return sum(args)
    if head == "*":
        product = 1.0
        for a in args:
            product *= a
        return product
    if head == "-":
        return -args[0] if len(args) == 1 else args[0] - sum(args[1:])
    return args[0] / args[1]  # "/": the checks at load admit nothing else


def _is_total_cost(effect: SExpr) -> bool:
    return isinstance(effect, list) and len(effect) == 3 and effect[0] == "increase" \
        and effect[1] == ["total-cost"]


def cost_terms(source: DurativeSource, path: Path, is_location: TypeCheck,
               is_agent: TypeCheck) -> tuple[dict[str, CostTerm], list[DomainError]]:
    """Each action's cost term, checked against the convention, and a DomainError for
    every action whose term is wrong (naming the action and saying what is wrong)."""
    terms, problems = {}, []
    for action in source.actions:
        try:
            term = _cost_term(action, path, is_location, is_agent)
        except DomainError as e:
            problems.append(e)
            continue
        terms[term.action] = term
    return terms, problems


def _cost_term(action: list[SExpr], path: Path, is_location: TypeCheck,
               is_agent: TypeCheck) -> CostTerm:
    name = str(action[1]) if len(action) > 1 else "?"
    params = parameters(action)
    if not params or not is_agent(params[0][1]):
        first = f"of type {params[0][1]}" if params else "missing"
        raise DomainError(f"{path}: action {name}: its first parameter is {first}; it "
                          "must be the acting agent (of the agent type, capacity's first "
                          "argument, or a subtype)")
    effects = [untimed(e) for e in conjuncts(keyword(action, ":effect"))]
    increases = [e for e in effects if _is_total_cost(e)]
    if len(increases) != 1:
        raise DomainError(f"{path}: action {name} has {len(increases)} cost terms; each "
                          "action adds one (increase (total-cost) ...) of the agent's "
                          "state, e.g. (+ (base-cost) (+ (+ (knowledge ?a) "
                          "(motivation ?a)) (capacity ?a ?l)))")
    expression = increases[0][2]
    location = _check_expression(expression, name, params, path, is_location)
    return CostTerm(name, expression, location)


@dataclass(frozen=True)
class _Reading:
    """What a cost term is checked against: its action's parameters, and how to fail."""

    action: str
    params: list[tuple[str, str]]
    is_location: TypeCheck
    fail: Callable[[str], DomainError]

    @property
    def variables(self) -> list[str]:
        return [v for v, _ in self.params]


def _check_expression(expr: SExpr, action: str, params: list[tuple[str, str]], path: Path,
                      is_location: TypeCheck) -> int:
    """The index of the capacity's location parameter; a DomainError for anything else."""

    def fail(what: str) -> DomainError:
        return at(path, expr, f"action {action}'s cost term {show(expr)}: {what}; see the "
                  "convention in the manual, docs/formats.md")

    seen: set[str] = set()
    found: dict[str, int] = {}
    _walk(expr, _Reading(action, params, is_location, fail), seen, found)
    missing = [f for f in ("base-cost", "knowledge", "motivation", "capacity") if f not in seen]
    if missing:
        raise fail(f"it does not use {', '.join(missing)}; every action weighs the base "
                   "cost and the agent's whole state")
    if len(found) != 1:
        raise fail("it reads capacity at more than one location")
    _check_growth(CostTerm(action, expr, 0), fail)
    return next(iter(found.values()))


def _walk(e: SExpr, reading: _Reading, seen: set[str], found: dict[str, int]) -> None:
    """Check one part of a cost term; note the state functions it reads in ``seen`` and
    capacity's location parameter (its name and index) in ``found``."""
    fail = reading.fail
    if isinstance(e, str):
        if number(e) is None:
            raise fail(f"{e!r} is not a number; give {NUMBERS}")
        return
    if not e:
        raise fail("an empty ()")
    head = e[0]
    if head in STATE_TERMS:
        _check_state_term(str(head), e[1:], reading, found)
        seen.add(str(head))
        return
    if head not in OPERATORS or len(e) < 2 or (head == "/" and len(e) != 3):
        raise fail(f"{show(e)} is not + - * / of numbers and state functions")
    if head == "/" and any(name in show(e[2]) for name in STATE_TERMS):
        # A state value could make the divisor 0 on some problem.
        raise fail(f"{show(e)} divides by a state function; divide by numbers only")
    for part in e[1:]:
        _walk(part, reading, seen, found)


def _check_state_term(head: str, args: list[SExpr], reading: _Reading,
                      found: dict[str, int]) -> None:
    """``(knowledge ?a)``, ``(capacity ?a ?l)``, ...: of the acting agent, at a location."""
    fail, agent, variables = reading.fail, reading.params[0][0], reading.variables
    if len(args) != STATE_TERMS[head]:
        raise fail(f"({head} ...) takes {STATE_TERMS[head]} argument(s)")
    if args and args[0] != agent:
        raise fail(f"({head} {args[0]} ...) must be of the acting agent {agent}")
    if head == "capacity":
        where = str(args[1])
        if where not in variables:
            raise fail(f"{where} is not a parameter of {reading.action}")
        kind = reading.params[variables.index(where)][1]
        if not reading.is_location(kind):
            raise fail(f"capacity is per location, but {where} is a {kind}")
        found[where] = variables.index(where)


def _check_growth(term: CostTerm, fail: Callable[[str], DomainError]) -> None:
    """A worse state costs more: the term grows with each component, from all at 0."""
    try:
        if (least := term.evaluate(0.0, 0.0, 0.0, 0.0)) < 0:
            raise fail(f"it is {least:g} with the state and base-cost at 0; an action's cost "
                       "is never negative (a planner could repeat it for ever)")
        low = term.evaluate(0.0, 0.0, 0.0, 1.0)
        for component in range(3):
            k, m, c = (10.0 if i == component else 0.0 for i in range(3))
            if not term.evaluate(k, m, c, 1.0) > low:
                raise fail(f"it does not grow with the agent's {STATE_NAMES[component]} (0 "
                           "is fine, 10 certain failure, so a worse state must cost more)")
    except ZeroDivisionError:
        raise fail("it divides by zero for some state") from None


def classical_twin(source: DurativeSource, terms: Mapping[str, CostTerm],
                   agent_type: str, location_type: str, path: Path) -> str:
    """The classical twin's PDDL text, for the durative domain read from ``path``."""
    # Each once: Fast Downward refuses a requirement given twice (exit 12, at plan time).
    requirements = [r for r in dict.fromkeys(source.requirements) if r not in _TEMPORAL]
    requirements += [r for r in (":action-costs", ":numeric-fluents") if r not in requirements]
    lines = ["; Generated by hrcplan from domain.pddl: the classical twin for planners",
             "; without durative actions (see docs/formats.md). Do not edit: write",
             "; classical.pddl beside domain.pddl to override it.",
             f"(define (domain {source.name}-classical)",
             f"  (:requirements {' '.join(requirements)})"]
    lines += [f"  {show(block)}" for block in source.blocks]
    lines.append("  (:functions")
    for action in source.actions:
        name = str(action[1])
        lines.append(f"    (cost-{name} ?a - {agent_type} ?l - {location_type}) - number")
    lines.append("    (total-cost) - number)")
    types = types_of(source)
    compressed = {str(action[1]): _compressed(action, types, path) for action in source.actions}
    _check_windows(compressed, path)
    for action in source.actions:
        name = str(action[1])
        params = parameters(action)
        agent, where = params[0][0], params[terms[name].location][0]
        twin = compressed[name]
        effects = [*twin.effects, f"(increase (total-cost) (cost-{name} {agent} {where}))"]
        lines += [f"  (:action {name}",
                  f"    :parameters ({' '.join(f'{v} - {t}' for v, t in params)})",
                  f"    :precondition (and {' '.join(twin.precondition)})",
                  f"    :effect (and {' '.join(effects)}))"]
    lines[-1] += ")"
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class _Part:
    """One part of an action's condition or effect: its time point (an instantaneous
    action's conditions are at start, its effects at end), the part as written, and,
    for a literal, its atom and whether it is negated (None: a numeric part)."""

    when: str
    expr: SExpr
    atom: list[SExpr] | None
    negated: bool


def _parts(expr: SExpr | None, point: str | None) -> list[_Part]:
    found = []
    for part in conjuncts(expr):
        when, body = timed(part) if point is None else (point, part)
        for item in conjuncts(body):
            negated = isinstance(item, list) and len(item) == 2 and item[0] == "not"
            atom = item[1] if negated and isinstance(item, list) else item
            literal = isinstance(atom, list) and bool(atom) and atom[0] not in _NOT_FACTS
            found.append(_Part(str(when), item, atom if literal and isinstance(atom, list)
                               else None, negated))
    return found


_NOT_FACTS = ("=", "<", ">", "<=", ">=", "assign", "increase", "decrease", "scale-up",
              "scale-down")
"""Heads of what no effect of a literal changes: equality, comparisons, numeric effects."""


@dataclass(frozen=True)
class _Aliasing:
    """Which two atoms of one action may be the same fact once the action is grounded:
    their arguments pairwise the same term, or variables that one object can bind
    (of types on one line of the hierarchy, not declared different by a
    ``(not (= ?x ?y))``), or a variable and a constant."""

    kinds: Mapping[str, str]
    types: Mapping[str, str]
    distinct: frozenset[frozenset[str]]

    def may_equal(self, a: list[SExpr], b: list[SExpr]) -> bool:
        return len(a) == len(b) and a[0] == b[0] and all(
            self._may_bind(str(x), str(y)) for x, y in zip(a[1:], b[1:], strict=True))

    def _may_bind(self, x: str, y: str) -> bool:
        if x == y:
            return True
        if not (x.startswith("?") or y.startswith("?")) or frozenset((x, y)) in self.distinct:
            return False
        if not (x.startswith("?") and y.startswith("?")):
            return True
        kx, ky = self.kinds.get(x, "object"), self.kinds.get(y, "object")
        return self._below(kx, ky) or self._below(ky, kx)

    def _below(self, kind: str, ancestor: str) -> bool:
        return ancestor == "object" or is_a(self.types, kind, ancestor)  # all are objects


@dataclass(frozen=True)
class _Compressed:
    """A durative action as one instant (see _compressed): its precondition and effects
    as the twin writes them; ``windows``, the predicates of facts it holds true (True)
    or false (False) only while it runs, from its start to its end; ``needs``, the
    predicates its precondition needs true (True) or false (False)."""

    precondition: list[str]
    effects: list[str]
    windows: frozenset[tuple[str, bool]]
    needs: frozenset[tuple[str, bool]]


def _check_windows(actions: Mapping[str, _Compressed], path: Path) -> None:
    """No action needs what only holds while another runs: only running them at once
    (which the twin's one-instant actions cannot) would give it."""
    for name, action in actions.items():
        for other, needing in actions.items():
            for predicate, value in sorted(action.windows & needing.needs):
                fact = f"({predicate} ...)" if value else f"(not ({predicate} ...))"
                raise DomainError(
                    f"{path}: action {name} makes {fact} hold only while it runs, and action "
                    f"{other} needs {fact}: only concurrent actions can do that, which the "
                    "generated classical twin cannot carry (a classical planner would give "
                    "wrong answers); write classical.pddl by hand beside domain.pddl (see "
                    "docs/formats.md), or use a temporal planner")


def _compressed(action: list[SExpr], types: Mapping[str, str], path: Path) -> _Compressed:
    """The precondition and the effects of ``action`` run as one instant: its start's
    effects, then its end's, nothing between.

    A classical plan of such actions is what the scheduler (hrcplan.plan.schedule)
    turns into a parallel one, where an action starts only after every earlier one
    that touches a fact it touches has ended: so a plan is valid with the durative
    actions exactly when it is with these. A condition over all or at end that the
    action's own start makes true is no precondition; a fact its start adds and its
    end deletes ends deleted. What this cannot say exactly (a condition its own
    start may change the other way, which another action would have to undo in
    the meantime; a start effect and an end effect on what may be one fact) is a
    DomainError that names the action.
    """
    name, durative = str(action[1]), action[0] == ":durative-action"
    conditions = _conditions(action, durative, path)
    effects = [e for e in _parts(keyword(action, ":effect"), None if durative else "end")
               if not _is_total_cost(e.expr)]
    params = parameters(action)
    aliasing = _Aliasing(dict(params), types, frozenset(
        frozenset(map(str, c.expr[1][1:])) for c in conditions
        if c.negated and isinstance(c.expr, list) and isinstance(c.expr[1], list)
        and c.expr[1][0] == "="))

    def refuse(what: str) -> DomainError:
        return DomainError(f"{path}: action {name}: {what}, which the generated classical "
                           "twin cannot carry (a classical planner would give wrong "
                           "answers); write classical.pddl by hand beside domain.pddl "
                           "(see docs/formats.md), or use a temporal planner")

    def atoms(when: str, negated: bool) -> list[list[SExpr]]:
        return [e.atom for e in effects if e.when == when and e.negated == negated
                and e.atom is not None]

    start_add, start_del = atoms("start", False), atoms("start", True)
    end_add, end_del = atoms("end", False), atoms("end", True)
    needed = [c for c in conditions if _needed(c, start_add, start_del, aliasing, refuse)]
    for a in start_add:
        for b in end_del:
            if a != b and aliasing.may_equal(a, b):
                raise refuse(f"it adds {show(a)} at start and deletes {show(b)} at end, "
                             "which may be one fact")
    added = {show(a) for a in end_add} | {show(a) for a in start_add if a not in end_del}
    deleted = {show(a) for a in start_del + end_del} - added
    kept = []
    for e in effects:
        if e.atom is None:
            raise DomainError(f"{path}: action {name} has the numeric effect {show(e.expr)}, "
                              "which a classical twin cannot carry; write classical.pddl by "
                              "hand, or use a temporal planner")
        if show(e.atom) in (deleted if e.negated else added):
            kept.append(show(e.expr))
    windows = {(str(a[0]), True) for a in start_add if a in end_del and a not in end_add}
    windows |= {(str(a[0]), False) for a in start_del if a in end_add}
    return _Compressed(list(dict.fromkeys(show(c.expr) for c in needed)),
                       list(dict.fromkeys(kept)), frozenset(windows),
                       frozenset((str(c.atom[0]), not c.negated) for c in needed
                                 if c.atom is not None))


def _conditions(action: list[SExpr], durative: bool, path: Path) -> list[_Part]:
    """The conditions of ``action`` (a plain action's precondition holds at its start);
    a numeric one is a DomainError: a classical twin cannot carry it."""
    conditions = _parts(keyword(action, ":condition" if durative else ":precondition"),
                        None if durative else "start")
    for c in conditions:
        if _numeric(c.expr):
            raise DomainError(f"{path}: action {action[1]} has the numeric condition "
                              f"{show(c.expr)}, which a classical twin cannot carry (Fast "
                              "Downward refuses it); write classical.pddl by hand, or use a "
                              "temporal planner")
    return conditions


def _numeric(condition: SExpr) -> bool:
    """Whether a condition compares numbers (``(= ?x ?y)`` of two objects does not)."""
    if isinstance(condition, list) and len(condition) == 2 and condition[0] == "not":
        condition = condition[1]
    if not isinstance(condition, list) or not condition:
        return False
    head, *args = condition
    return head in ("<", ">", "<=", ">=") or (head == "=" and any(
        isinstance(a, list) or number(a) is not None for a in args))


def _needed(condition: _Part, start_add: list[list[SExpr]], start_del: list[list[SExpr]],
            aliasing: _Aliasing, refuse: Callable[[str], DomainError]) -> bool:
    """Whether a condition is a precondition of the compressed action (see _compressed)."""
    atom = condition.atom
    if atom is None or condition.when == "start":
        return True
    made = start_del if condition.negated else start_add  # what makes it hold
    if atom in made and not any(aliasing.may_equal(atom, a) for a in
                                (start_add if condition.negated else [])):
        return False  # the action's own start makes it hold
    changed = [a for a in start_add + start_del if aliasing.may_equal(atom, a)]
    if changed:
        when = "over all" if condition.when == "over" else "at end"
        raise refuse(f"it needs {show(condition.expr)} {when}, and its own start changes "
                     f"{show(changed[0])}, which may be that fact")
    return True


NUMERIC_OPS = ("assign", "increase", "decrease")
"""The numeric effects on agent-state functions that the simulator applies."""


@dataclass(frozen=True)
class StateEffect:
    """An action's numeric effect on an agent's state: ``(OP (FUNCTION ?x [?l]) VALUE)``.

    ``arguments`` are the indices of the action's parameters that the function
    takes (the agent, and for capacity the location); ``value`` is a number.
    """

    action: str
    operation: str
    function: str
    arguments: tuple[int, ...]
    value: float

    def apply(self, current: float) -> float:
        if self.operation == "assign":
            return self.value
        return current + self.value if self.operation == "increase" else current - self.value


class DurativeText(Protocol):
    """What state effects are read from: a loaded domain (hrcplan.domain.Domain)."""

    @property
    def directory(self) -> Path: ...

    @property
    def durative_text(self) -> str: ...


def domain_state_effects(domain: DurativeText) -> dict[str, tuple[StateEffect, ...]]:
    """The state effects of a loaded domain's actions (read once per domain text)."""
    return _state_effects(domain.durative_text, domain.directory)


@cache
def _state_effects(text: str, directory: Path) -> dict[str, tuple[StateEffect, ...]]:
    path = directory / "domain.pddl"
    return state_effects(read_durative(text, path), path)


def state_effects(source: DurativeSource, path: Path) -> dict[str, tuple[StateEffect, ...]]:
    """Each action's numeric effects on knowledge, motivation or capacity (a DomainError
    for one the simulator cannot apply: a value that is not a number)."""
    found: dict[str, tuple[StateEffect, ...]] = {}
    for action in source.actions:
        name = str(action[1]) if len(action) > 1 else "?"
        variables = [v for v, _ in parameters(action)]
        effects = []
        for effect in (untimed(e) for e in conjuncts(keyword(action, ":effect"))):
            if not (isinstance(effect, list) and len(effect) == 3 and effect[0] in NUMERIC_OPS
                    and isinstance(effect[1], list) and effect[1]
                    and effect[1][0] in ("knowledge", "motivation", "capacity")):
                continue
            function, *args = effect[1]
            if any(a not in variables for a in args) or \
                    len(args) != STATE_TERMS[str(function)]:
                raise DomainError(f"{path}: action {name}: {show(effect)}: the function's "
                                  "arguments must be parameters of the action")
            value = number(effect[2])
            if value is None:
                raise DomainError(f"{path}: action {name}: {show(effect)}: the simulator "
                                  f"applies numeric effects by a number; give {NUMBERS}")
            effects.append(StateEffect(name, str(effect[0]), str(function),
                                       tuple(variables.index(str(a)) for a in args), value))
        if effects:
            found[name] = tuple(effects)
    return found
