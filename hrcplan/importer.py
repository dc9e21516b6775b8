"""``hrcplan import``: a scenario from an existing PDDL problem of a domain.

The problem's objects are sorted by type through the domain's roles: objects of the
location type are the locations, robots and humans the agents (each starting where
its ``agent_at`` fact puts it), the others the objects (at their ``object_at``
location); the other facts are ``init``, the goal's facts the goal, and the agent
state is read from ``(= (knowledge a) v)``, ``(= (motivation a) v)`` and
``(= (capacity a l) v)``, the base cost from ``(= (base-cost) v)`` and the metric's
weight of total-time from a metric of the convention's form. What a scenario cannot
carry (another function's value, a goal that is not a fact, another metric, a timed
fact) is reported as a note, never dropped in silence. The scenario written is read
back and checked against the domain before it is written, whole.
"""

from __future__ import annotations

import json
import os
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from hrcplan.domain import Domain, check_scenario, load_domain
from hrcplan.durative import SExpr, is_a, number, show
from hrcplan.errors import InputError
from hrcplan.files import write_whole
from hrcplan.problem_pddl import ProblemSource, read_problem
from hrcplan.reading import NAME, RESERVED, Atom, read_text
from hrcplan.scenario import parse_scenario

DEFAULT_MAX_COST = 10.0
STATE = ("knowledge", "motivation", "capacity")


@dataclass(frozen=True)
class Imported:
    """A scenario made from a problem: its YAML text, and what it could not carry or
    had to assume (a line each)."""

    text: str
    notes: tuple[str, ...]


@dataclass
class _Parts:
    """The scenario being assembled (mutable only while it is)."""

    locations: list[str] = field(default_factory=list)
    agents: list[tuple[str, str]] = field(default_factory=list)
    objects: list[tuple[str, str]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def import_problem(problem_path: Path, domain_dir: Path, out: Path | None = None) -> Imported:
    """The scenario of the problem in ``problem_path``, of the domain in ``domain_dir``,
    written to ``out`` if given (its ``domain`` relative to ``out``, else to the current
    directory)."""
    source = read_problem(read_text(problem_path, "problem"), problem_path)
    domain = load_domain(domain_dir)
    if source.domain not in (domain.name, domain.classical_name):
        raise InputError(f"{problem_path}: a problem of domain {source.domain}, but "
                         f"{domain.directory} holds domain {domain.name}; give --domain the "
                         f"directory of {source.domain}")
    parts = _sorted_objects(source, domain, problem_path)
    placed, init = _placed(source, domain, parts, problem_path)
    state, base_cost = _state(source, parts)
    time_weight = _time_weight(source.metric, parts.notes)
    goal = _goal(source.goal, parts.notes)
    parts.notes += [f"not carried: {item} in :init (a scenario's facts hold from time 0)"
                    for item in source.unread]
    where = out if out is not None else Path.cwd() / "imported.yaml"
    folder = where.resolve().parent
    shared = os.path.commonpath([domain.directory, folder]) != folder.anchor
    relative = os.path.relpath(domain.directory, folder) if shared else str(domain.directory)
    name = source.name if NAME.fullmatch(source.name) and source.name not in RESERVED else None
    text = _yaml(name, relative, base_cost, time_weight, parts, placed, init, goal, state,
                 problem_path)
    try:
        check_scenario(parse_scenario(where, text), domain)
    except InputError as e:  # about a file not yet written: say where it came from
        raise InputError(f"{problem_path}: the scenario made of it would not load: {e}") \
            from None
    if out is not None:
        write_whole(out, text)
    return Imported(text, tuple(parts.notes))


def _sorted_objects(source: ProblemSource, domain: Domain, path: Path) -> _Parts:
    """The problem's objects as locations, agents (robot or human) and objects."""
    parts = _Parts()
    agent_type = domain.types.get("robot", "agent")  # the convention: robot - AGENT
    for name, kind in source.objects:
        if kind not in domain.types:
            raise InputError(f"{path}: (:objects ... {name} - {kind}): {kind} is not a type of "
                             f"domain {domain.name}; its types: {', '.join(sorted(domain.types))}")
        if is_a(domain.types, kind, domain.roles.location):
            parts.locations.append(name)
        elif is_a(domain.types, kind, "robot") or is_a(domain.types, kind, "human"):
            agent = "robot" if is_a(domain.types, kind, "robot") else "human"
            parts.agents.append((name, agent))
            if kind != agent:
                parts.notes.append(f"{name} is a {kind}: a scenario's agents are robots or "
                                   f"humans, so it is a {agent}")
        elif is_a(domain.types, kind, agent_type):
            raise InputError(f"{path}: {name} is a {kind}, an agent but neither a robot nor a "
                             "human; a scenario's agents are robot or human: type it so")
        else:
            parts.objects.append((name, kind))
    # :objects is grouped by type; the numbers keep the order a scenario gives its agents
    # and locations in (hrcplan's renderer writes the state so), which this keeps.
    mentioned: dict[str, int] = {}
    for (_, *args), _value in source.numbers:
        for arg in args:
            mentioned.setdefault(arg, len(mentioned))
    parts.agents.sort(key=lambda a: mentioned.get(a[0], len(mentioned)))
    parts.locations.sort(key=lambda loc: mentioned.get(loc, len(mentioned)))
    return parts


def _placed(source: ProblemSource, domain: Domain, parts: _Parts,
            path: Path) -> tuple[dict[str, str], list[Atom]]:
    """Where each agent and object starts (through the roles), and the other facts."""
    roles, placed, init = domain.roles, {}, []
    agents, things = {a for a, _ in parts.agents}, {o for o, _ in parts.objects}
    for fact in sorted(source.facts):
        role = roles.agent_at if fact[1:2] and fact[1] in agents else \
            roles.object_at if fact[1:2] and fact[1] in things else None
        if role is not None and fact[0] == role and len(fact) == 3 and fact[1] not in placed:
            placed[fact[1]] = fact[2]
        else:
            init.append(fact)
    for agent in sorted(agents - set(placed)):
        raise InputError(f"{path}: no ({roles.agent_at} {agent} LOCATION) in :init; a "
                         "scenario's agents start at a location: add where it starts")
    for agent in sorted(agents):
        more = [f for f in init if f[0] == roles.agent_at and f[1:2] == (agent,)]
        if more:
            raise InputError(f"{path}: {agent} starts at {placed[agent]} and at "
                             f"{', '.join(f[2] for f in more if len(f) > 2)}; an agent "
                             "starts at one location")
    return placed, init


def _state(source: ProblemSource, parts: _Parts) -> tuple[dict[str, dict[str, object]], float]:
    """The agents' state and the base cost, from the problem's numbers."""
    agents = {a for a, _ in parts.agents}
    values: dict[str, dict[str, float]] = {}
    capacities: dict[str, dict[str, float]] = {}
    base_cost, twin_costs = 1.0, 0
    for (function, *args), value in source.numbers:
        if function == "base-cost" and not args:
            base_cost = value
        elif function == "total-cost" and not args and value == 0:
            pass  # the convention's own start
        elif function in ("knowledge", "motivation") and len(args) == 1 and args[0] in agents:
            values.setdefault(args[0], {})[function] = value
        elif function == "capacity" and len(args) == 2 and args[0] in agents \
                and args[1] in parts.locations:
            capacities.setdefault(args[0], {})[args[1]] = value
        elif function.startswith("cost-") and len(args) == 2:
            twin_costs += 1
        else:
            parts.notes.append(f"not carried: (= ({' '.join([function, *args])}) "
                               f"{value:g}), not a value of the agent state")
    if twin_costs:
        parts.notes.append(f"not carried: {twin_costs} classical cost values (= (cost-ACTION "
                           "a l) v), which hrcplan renders from the agent state; import the "
                           "durative problem to carry the state")
    if not values and not capacities:
        parts.notes.append("the problem gives no agent state: every agent's is 0 (fine)")
    state: dict[str, dict[str, object]] = {}
    for agent, _ in parts.agents:
        entry: dict[str, object] = {c: v for c, v in values.get(agent, {}).items() if v}
        per = capacities.get(agent, {})
        if per:
            default = min(Counter(per.values()).most_common(),
                          key=lambda vc: (-vc[1], vc[0]))[0]
            missing = [loc for loc in parts.locations if loc not in per]
            if missing and (values or capacities):
                parts.notes.append(f"no (capacity {agent} L) for {', '.join(missing)}: the "
                                   f"scenario gives {agent} its default there, {default:g}")
            overrides = {loc: v for loc, v in per.items() if v != default}
            if overrides or default:
                entry["capacity"] = {"default": default, **overrides} if overrides else default
        if entry:
            state[agent] = entry
    return state, base_cost


def _time_weight(metric: SExpr | None, notes: list[str]) -> float:
    """The weight of total-time in a metric of the convention's form,
    ``(minimize (total-cost))`` or ``(minimize (+ (total-cost) (* W (total-time))))``."""
    if isinstance(metric, list) and len(metric) == 2 and metric[0] == "minimize":
        expr = metric[1]
        if expr == ["total-cost"]:
            return 0.0
        if isinstance(expr, list) and len(expr) == 3 and expr[0] == "+" and \
                ["total-cost"] in expr[1:]:
            other = expr[2] if expr[1] == ["total-cost"] else expr[1]
            if isinstance(other, list) and len(other) == 3 and other[0] == "*" \
                    and ["total-time"] in other[1:]:
                weight = number(other[2] if other[1] == ["total-time"] else other[1])
                if weight is not None and weight >= 0:
                    return weight
    written = f"the metric {show(metric)}" if metric is not None else "no metric"
    notes.append(f"not carried: {written}; the scenario's is the convention's, "
                 "(minimize (+ (total-cost) (* 0.1 (total-time)))); set time_weight to change "
                 "the weight")
    return 0.1


def _goal(goal: Sequence[SExpr], notes: list[str]) -> list[Atom]:
    facts = []
    for part in goal:
        if isinstance(part, list) and part and all(isinstance(e, str) for e in part) \
                and part[0] not in ("not", "=", "<", ">", "<=", ">="):
            facts.append(tuple(map(str, part)))
        else:
            notes.append(f"not carried: the goal {show(part)} (a scenario's goal is facts "
                         "that must hold)")
    return facts


def _scalar(value: object) -> str:
    """A YAML scalar that reads back as ``value`` (a name YAML would read as something
    else, like ``null`` or ``yes``, is quoted)."""
    if isinstance(value, float):
        return f"{value:g}" if value != int(value) else str(int(value))
    text = str(value)
    return text if yaml.safe_load(text) == text and text.strip() == text else json.dumps(text)


def _flow(entry: Mapping[str, object]) -> str:
    return "{" + ", ".join(f"{k}: {_flow(v) if isinstance(v, Mapping) else _scalar(v)}"
                           for k, v in entry.items()) + "}"


def _yaml(name: str | None, domain: str, base_cost: float, time_weight: float, parts: _Parts,
          placed: Mapping[str, str], init: Sequence[Atom], goal: Sequence[Atom],
          state: Mapping[str, Mapping[str, object]], origin: Path) -> str:
    """The scenario file's text, laid out as the shipped ones are."""
    lines = [f"# Imported by hrcplan from {origin.name}."]
    lines += [f"name: {_scalar(name)}"] if name else []
    lines += [f"domain: {_scalar(domain)}", f"base_cost: {_scalar(base_cost)}",
              f"time_weight: {_scalar(time_weight)}",
              f"locations: [{', '.join(_scalar(loc) for loc in parts.locations)}]", "agents:"]
    lines += [f"  - {_flow({'name': a, 'type': kind, 'at': placed[a]})}"
              for a, kind in parts.agents]
    if parts.objects:
        lines.append("objects:")
        for thing, kind in parts.objects:
            at = {"at": placed[thing]} if thing in placed else {}
            lines.append(f"  - {_flow({'name': thing, 'type': kind, **at})}")
    for section, facts in (("init", init), ("goal", goal)):
        lines += [f"{section}:"] + [f"  - {' '.join(map(_scalar, fact))}" for fact in facts] \
            if facts else [f"{section}: []"]
    if state:
        top = max([DEFAULT_MAX_COST] + [float(v) for s in state.values() for v in _numbers(s)])
        if top > DEFAULT_MAX_COST:
            parts.notes.append(f"the state reaches {top:g}, above the default max_cost "
                               f"{DEFAULT_MAX_COST:g}: the scenario's max_cost is {top:g}")
        lines += ["state:"] + ([f"  max_cost: {_scalar(top)}"] if top > DEFAULT_MAX_COST else [])
        lines += ["  agents:"] + [f"    {a}: {_flow(s)}" for a, s in state.items()]
    return "\n".join(lines) + "\n"


def _numbers(entry: Mapping[str, object]) -> list[float]:
    return [x for v in entry.values()
            for x in (_numbers(v) if isinstance(v, Mapping) else [float(str(v))])]
