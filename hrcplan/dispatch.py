"""A plan as a partial order with timing: the links between its actions, and when each
may start.

From a plan, the domain's conditions and effects (hrcplan.durative, by time point)
and the agents' sequences, ``derive`` finds what orders the plan's happenings (each
action's start and end):

- **agent**: an action follows the same agent's previous one;
- **causal**: a condition (at start, over all, at end) holds because the last
  earlier happening that makes it true did so (a fact the scenario starts with
  needs none);
- **threat**: a happening that would undo a condition comes before its
  achiever or after the condition's last instant;
- **order**: a happening that adds a fact and one that deletes it keep their
  planned order (the later state, the goal, depends on it);
- **state**: an action with a numeric effect on an agent's state (an
  interaction) keeps its planned order with that agent's actions, whose
  numeric conditions (``(< (motivation ?a) 5)``) read it. Numeric conditions
  are the planner's, not this reader's, so every action of the agent counts.

The controller can only choose when an action starts; its end is the world's.
A constraint that something must come before an action's end is therefore
kept as one before its start (stronger, so still sound). The result is a link
from a predecessor's start or end to an action's start; if the links form a
cycle, or the plan's order of two interfering happenings rests on their exact
times (planned at the same instant, or a condition undone while it is needed),
the plan's links cannot be derived: ``Underivable`` says why, and the
controller keeps the plan's timetable.

**Timing** is a simple temporal network: a link says its action starts at least
``gap`` after the predecessor's happening, ``gap`` being the planned gap, but
no more than SEPARATION (the planner's separation of dependent happenings; more
is the planner's slack, not a constraint); an action without predecessors starts
no earlier than its plan. An action's earliest consistent start is then the
latest of its predecessors' actual times plus their gaps, computed as its
planned start shifted by how late (or early) its predecessors were, less the
slack: when everything goes as planned, the earliest start is the planned one
exactly (the timetable's, bit for bit).
"""

from __future__ import annotations

import weakref
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from enum import Enum

from hrcplan.clock import DispatchMode
from hrcplan.domain import Domain
from hrcplan.durative import GroundAction
from hrcplan.memo import Recent
from hrcplan.plan import SEPARATION, PlanAction
from hrcplan.scenario import Atom

START, END = 0, 1
Node = tuple[int, int]
"""A happening: an action's index in the plan, and START or END."""
_POINTS = {"start": (START, START), "over": (START, END), "end": (END, END)}
"""A condition's time point: the happenings from and to which it must hold."""


class LinkKind(str, Enum):
    """Why one action waits for another."""

    AGENT = "agent"
    CAUSAL = "causal"
    THREAT = "threat"
    ORDER = "order"
    STATE = "state"


TOLERANCE = 1e-6
"""Planned times this close are the same instant: a plan's times are sums of decimals
(25.001 + 30 is not 55.001 in floating point); VAL's own tolerance is far coarser."""
_Require = Callable[[Node, Node, LinkKind, str], None]
"""Records that one happening must come before another, of what kind and why."""
_When = Callable[[Node], float]


class Underivable(ValueError):
    """The plan's links cannot be derived soundly; the message says why."""


@dataclass(frozen=True)
class Link:
    """``after`` may start only once ``before`` has started (``on_end`` False) or ended,
    and ``gap`` later; ``slack``: how much later than that the plan has it start."""

    kind: LinkKind
    before: int
    on_end: bool
    after: int
    gap: float
    slack: float
    why: str

    @property
    def source(self) -> Node:
        return (self.before, END if self.on_end else START)


@dataclass(frozen=True)
class Links:
    """A plan's actions, the links between them, and an order in which each action's
    predecessors come before it."""

    actions: tuple[PlanAction, ...]
    links: tuple[Link, ...]
    order: tuple[int, ...]

    def into(self, index: int) -> tuple[Link, ...]:
        """The links action ``index`` waits on."""
        return tuple(link for link in self.links if link.after == index)

    def planned(self, node: Node) -> float:
        action = self.actions[node[0]]
        return action.start if node[1] == START else action.end

    def earliest(self, index: int, times: Mapping[Node, float]) -> float | None:
        """The earliest consistent start of action ``index`` given the happenings'
        ``times`` so far; None while one of its predecessors has not happened."""
        planned = self.actions[index].start
        shift = None
        for link in self.into(index):
            if link.source not in times:
                return None
            late = times[link.source] - self.planned(link.source) - link.slack
            shift = late if shift is None else max(shift, late)
        return planned if shift is None else planned + shift

    def forecast(self, times: Mapping[Node, float], now: float) -> tuple[float, ...]:
        """Each action's forecast end: what happened, the planned durations for the rest,
        and nothing before ``now`` that has not happened."""
        known = dict(times)
        ends = [0.0] * len(self.actions)
        for i in self.order:
            action = self.actions[i]
            if (i, START) not in known:
                earliest = self.earliest(i, known)
                known[(i, START)] = max(now, action.start if earliest is None else earliest)
            start = known[(i, START)]
            ends[i] = known.get((i, END), max(start + action.duration,
                                              now if (i, START) in times else start))
            known.setdefault((i, END), ends[i])
        return tuple(ends)


DERIVED_KEPT = 256
"""Links (or why there are none) kept per process: a sweep's runs derive the same plans in
the same worlds again and again (every run's first plan, many of its replans)."""
_Derived = tuple["weakref.ref[Domain]", "Links | str"]
_derived: Recent[tuple[int, tuple[PlanAction, ...], frozenset[Atom]], _Derived] = \
    Recent(DERIVED_KEPT)


def derive(actions: Sequence[PlanAction], domain: Domain, facts: Iterable[Atom]) -> Links:
    """The links of the plan ``actions`` (in start order) in the world ``facts`` (what
    holds when it starts). Underivable if they cannot be.

    Kept per process for the same actions, facts and domain object (a domain is frozen;
    the entry keeps a weak reference to it, so another domain given the same ``id`` after
    the first is gone never meets the first one's links)."""
    actions = tuple(actions)
    key = (id(domain), actions, frozenset(facts))
    known = _derived.get(key)
    if known is None or known[0]() is not domain:
        try:
            result: Links | str = _derive(actions, domain, key[2])
        except Underivable as e:
            result = str(e)
        known = (weakref.ref(domain), result)
        _derived.put(key, known)
    if isinstance(known[1], str):
        raise Underivable(known[1])
    return known[1]


def _derive(actions: tuple[PlanAction, ...], domain: Domain, facts: frozenset[Atom]
            ) -> Links:
    ground = [domain.ground(a.name, a.args) for a in actions]
    need: dict[tuple[Node, int], tuple[LinkKind, str]] = {}

    def when(node: Node) -> float:
        action = actions[node[0]]
        return action.start if node[1] == START else action.end

    def require(before: Node, after: Node, kind: LinkKind, why: str) -> None:
        if before[0] != after[0]:
            need.setdefault((before, after[0]), (kind, why))

    _agents(actions, require)
    _conditions(actions, ground, facts, when, require)
    _interference(actions, ground, when, require)
    _state(actions, domain, require)
    links = []
    for (source, index), (kind, why) in sorted(need.items()):
        planned_gap = actions[index].start - when(source)
        gap = max(0.0, min(planned_gap, SEPARATION))
        if planned_gap < 0:  # a constraint on an end, kept on the start instead
            gap = SEPARATION
        links.append(Link(kind, source[0], source[1] == END, index, gap, planned_gap - gap,
                          why))
    return Links(actions, tuple(links), _topological(actions, links))


def _agents(actions: Sequence[PlanAction], require: _Require) -> None:
    last: dict[str, int] = {}
    for i, action in enumerate(actions):
        if action.agent in last:
            require((last[action.agent], END), (i, START), LinkKind.AGENT,
                    f"{action.agent}'s previous action")
        last[action.agent] = i


def _fact(atom: Atom, positive: bool = True) -> str:
    text = f"({' '.join(atom)})"
    return text if positive else f"(not {text})"


def _happenings(ground: Sequence[GroundAction]) -> list[tuple[Node, frozenset[Atom],
                                                              frozenset[Atom]]]:
    """Each happening with what it adds and deletes."""
    return [((i, point), g.add[name], g.delete[name]) for i, g in enumerate(ground)
            for point, name in ((START, "start"), (END, "end"))]


def _conditions(actions: Sequence[PlanAction], ground: Sequence[GroundAction],
                facts: frozenset[Atom], when: _When, require: _Require) -> None:
    """Causal links and threats, for every condition of every action."""
    happenings = _happenings(ground)
    for j, g in enumerate(ground):
        for name, (first, last) in _POINTS.items():
            for positive, literals in ((True, g.cond_pos[name]), (False, g.cond_neg[name])):
                for atom in sorted(literals):
                    _condition(actions, happenings, facts, when, require,
                               (j, first), (j, last), atom, positive, name == "over")


def _condition(actions: Sequence[PlanAction],
               happenings: list[tuple[Node, frozenset[Atom], frozenset[Atom]]],
               facts: frozenset[Atom], when: _When, require: _Require, first: Node, last: Node,
               atom: Atom, positive: bool, open_interval: bool) -> None:
    """One condition of action ``first[0]``, to hold from ``first`` to ``last``; over all
    (``open_interval``) it need not hold at the two instants themselves, as in VAL."""
    j, start, end = first[0], when(first), when(last)
    fact = _fact(atom, positive)
    makes = [(when(n), n) for n, add, delete in happenings
             if atom in (add if positive else delete) and (n[0] != j or n < first)
             and (when(n) < start - TOLERANCE
                  or (open_interval and when(n) <= start + TOLERANCE))]
    achiever = max(makes)[1] if makes else None
    action = actions[j].pddl()
    if achiever is None and (atom in facts) != positive:
        raise Underivable(f"{action} needs {fact}, which no earlier action makes true and "
                          "which does not hold when the plan starts")
    if achiever is not None:
        require(achiever, first, LinkKind.CAUSAL, f"needs {fact}")
    for node, add, delete in happenings:
        if node[0] == j or atom not in (delete if positive else add):
            continue
        t = when(node)
        if achiever is not None and t < when(achiever) - TOLERANCE:
            require(node, achiever, LinkKind.THREAT, f"would undo {fact}, which "
                    f"{actions[achiever[0]].pddl()} makes true")
        elif t > end + TOLERANCE or (open_interval and t >= end - TOLERANCE):
            require(last, node, LinkKind.THREAT, f"would undo {fact}, which {action} needs")
        else:
            raise Underivable(f"{actions[node[0]].pddl()} undoes {fact} at t={t:g} while "
                              f"{action} needs it: the plan holds only by its exact timing")


def _interference(actions: Sequence[PlanAction], ground: Sequence[GroundAction],
                  when: _When, require: _Require) -> None:
    """A happening that adds a fact and one that deletes it keep their planned order."""
    happenings = _happenings(ground)
    for u, u_add, u_delete in happenings:
        for v, v_add, v_delete in happenings:
            if u[0] >= v[0]:
                continue
            clash = (u_add & v_delete) | (u_delete & v_add)
            if not clash:
                continue
            fact = _fact(min(clash))
            if abs(when(u) - when(v)) <= TOLERANCE:
                raise Underivable(f"{actions[u[0]].pddl()} and {actions[v[0]].pddl()} change "
                                  f"{fact} at the same time t={when(u):g}: their order is "
                                  "not in the plan")
            first, second = (u, v) if when(u) < when(v) else (v, u)
            require(first, second, LinkKind.ORDER, f"both change {fact}")


def _state(actions: Sequence[PlanAction], domain: Domain, require: _Require) -> None:
    """Interactions keep their planned order with the actions of the agents they affect."""
    from hrcplan.twin import domain_state_effects

    effects = domain_state_effects(domain)
    for i, action in enumerate(actions):
        for effect in effects.get(action.name, ()):
            agent = action.args[effect.arguments[0]]
            for k, other in enumerate(actions):
                if k == i or other.agent != agent:
                    continue
                why = f"{agent}'s state, which {action.pddl()} sets"
                if other.start > action.end:
                    require((i, END), (k, START), LinkKind.STATE, why)
                else:
                    require((k, START), (i, END), LinkKind.STATE, why)


def _topological(actions: Sequence[PlanAction], links: Sequence[Link]) -> tuple[int, ...]:
    """The actions in an order in which every link's predecessor comes first, the plan's
    order among the free; Underivable if the links form a cycle."""
    waiting = {i: {link.before for link in links if link.after == i} for i in
               range(len(actions))}
    order: list[int] = []
    while len(order) < len(actions):
        ready = [i for i, before in waiting.items() if not before]
        if not ready:
            cycle = ", ".join(actions[i].pddl() for i in sorted(waiting))
            raise Underivable(f"the links between {cycle} form a cycle: each would wait "
                              "for another")
        for i in ready:
            order.append(i)
            del waiting[i]
        for before in waiting.values():
            before.difference_update(ready)
    return tuple(order)


OVERDUE_FRACTION = 0.5
"""Wall clock, timetable: an action whose done has not come half its duration after its
planned end (and at least the controller's margin) counts as failed."""
LATE_LIMIT_FRACTION = 2.0
"""Wall clock, links: a late action is waited for until it has taken three times its
planned duration (and at least the controller's margin); then it counts as failed."""


class Timetable:
    """``--dispatch time``: each action is due at its planned time."""

    overdue_fraction = OVERDUE_FRACTION

    def __init__(self, ids: Sequence[str], actions: Sequence[PlanAction], note: str = ""
                 ) -> None:
        self.index = {action_id: i for i, action_id in enumerate(ids)}
        self.actions = tuple(actions)
        self.note = note
        """Why a plan is dispatched by its timetable although links were asked for."""
        self.times: dict[Node, float] = {}

    def due(self, action_id: str, planned: PlanAction) -> float | None:
        """When the ``planned`` action may start; None: not before a predecessor's next
        happening."""
        return planned.start

    def waits_for(self, index: int) -> dict[int, int]:
        """What action ``index`` waits for: each action it follows, and whether its START
        or its END. By the timetable, only its agent's previous action (to end)."""
        agent = self.actions[index].agent
        before = [i for i in range(index) if self.actions[i].agent == agent]
        return {before[-1]: END} if before else {}

    def happened(self, action_id: str, point: int, time: float) -> None:
        """The action started (START) or ended successfully (END) at ``time``."""
        if action_id in self.index:
            self.times[(self.index[action_id], point)] = time

    def forecast(self, now: float) -> float:
        """When the plan's last action is forecast to end."""
        ends = []
        for i, action in enumerate(self.actions):
            start = self.times.get((i, START))
            ends.append(self.times.get((i, END), max(start + action.duration, now)
                                       if start is not None
                                       else max(action.start, now) + action.duration))
        return max(ends, default=now)


class ByLinks(Timetable):
    """``--dispatch links``: each action is due once its links allow it."""

    overdue_fraction = LATE_LIMIT_FRACTION

    def __init__(self, ids: Sequence[str], links: Links) -> None:
        super().__init__(ids, links.actions)
        self.links = links

    def due(self, action_id: str, planned: PlanAction) -> float | None:
        return self.links.earliest(self.index[action_id], self.times)

    def waits_for(self, index: int) -> dict[int, int]:
        waits: dict[int, int] = {}
        for link in self.links.into(index):
            waits[link.before] = max(waits.get(link.before, START), link.source[1])
        return dict(sorted(waits.items()))

    def forecast(self, now: float) -> float:
        return max(self.links.forecast(self.times, now), default=now)


def schedule(mode: DispatchMode, ids: Sequence[str], actions: Sequence[PlanAction],
             domain: Domain, facts: Iterable[Atom]) -> Timetable:
    """How a new plan's actions are dispatched: by ``mode``, or, when its links cannot
    be derived, by its timetable with a note that says why."""
    if mode is DispatchMode.TIME:
        return Timetable(ids, actions)
    try:
        return ByLinks(ids, derive(actions, domain, facts))
    except Underivable as e:
        return Timetable(ids, actions, f"dispatched by its timetable: its links cannot be "
                                       f"derived ({e})")
