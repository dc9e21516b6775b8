"""Timeline files: events that change an agent's true state during a simulation.

An event fires at a simulated time (``at: 65.0``) or right after an agent's
N-th successful completion of a named action (``after: {agent: human,
action: grasp}``, N = ``count``, default 1), and sets one or more of the
agent's state components. ``drop: true`` also has the agent put down what it
holds where it stands, once its current action ends.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hrcplan.examples import Kind, locate
from hrcplan.scenario import (
    COMPONENTS,
    MAX_VALUE,
    AgentState,
    Fields,
    Scenario,
    cut,
    listing,
    read_yaml,
)


@dataclass(frozen=True)
class Change:
    """Set ``component`` to ``value``; for capacity, at ``location`` (None: everywhere)."""

    component: str
    value: float
    location: str | None = None

    def __post_init__(self) -> None:
        if self.component not in COMPONENTS:
            raise ValueError(f"unknown state component {self.component!r}")
        if self.location is not None and self.component != "capacity":
            raise ValueError("only capacity is per location")

    def apply(self, state: AgentState) -> AgentState:
        return state.with_component(self.component, self.value, self.location)

    def describe(self) -> str:
        where = f" at {self.location}" if self.location else ""
        return f"{self.component}{where} = {self.value:g}"


@dataclass(frozen=True)
class After:
    """Right after ``agent``'s ``count``-th successful ``action``."""

    agent: str
    action: str
    count: int = 1

    def __post_init__(self) -> None:
        if self.count < 1:
            raise ValueError("count starts at 1")


@dataclass(frozen=True)
class Event:
    """A change of an agent's true state; with ``drop`` the agent also puts down
    what it holds where it stands (as a human who stops contributing would)."""

    agent: str
    changes: tuple[Change, ...]
    at: float | None = None
    after: After | None = None
    drop: bool = False

    def __post_init__(self) -> None:
        if (self.at is None) == (self.after is None):
            raise ValueError("an event fires either at a time or after an action")
        if not self.changes and not self.drop:
            raise ValueError("an event changes at least one component, or drops")

    def apply(self, state: AgentState) -> AgentState:
        for change in self.changes:
            state = change.apply(state)
        return state

    def describe(self) -> str:
        changes = ", ".join(c.describe() for c in self.changes) or "no state change"
        if self.after is not None:
            nth = "" if self.after.count == 1 else f" #{self.after.count}"
            when = f"after {self.after.agent}'s {self.after.action}{nth}"
        else:
            when = f"at t={self.at:g}"
        drop = ", puts down what it holds" if self.drop else ""
        return f"{self.agent}: {changes}{drop} ({when})"


@dataclass(frozen=True)
class Timeline:
    events: tuple[Event, ...] = ()
    path: Path | None = None


def load_timeline(path: Path, scenario: Scenario, actions: Iterable[str]) -> Timeline:
    """Load a timeline (a path, or a shipped timeline's name); check agents, locations,
    values and action names (the domain's)."""
    path = locate(path, Kind.TIMELINE)
    f = Fields(path)
    data = f.mapping(read_yaml(path), "top level")
    f.only(data, ("events",), "")
    agents = {a.name for a in scenario.agents}
    max_cost = scenario.state.max_cost
    known_actions = set(actions)
    events = []
    for i, entry in enumerate(f.items(f.required(data, "events", ""), "events")):
        at = f"events[{i}]"
        entry = f.mapping(entry, at)
        f.only(entry, ("at", "after", "agent", "drop", *COMPONENTS), at)
        agent = _agent(f, f.required(entry, "agent", at), f"{at}.agent", agents)
        changes = _changes(f, entry, at, scenario, max_cost)
        drop = entry.get("drop", False)
        if not isinstance(drop, bool):
            raise f.fail(f"{at}.drop", f"expected true or false, got {cut(drop)}")
        if not changes and not drop:
            raise f.fail(at, "an event must set knowledge, motivation or capacity, or drop")
        if ("at" in entry) == ("after" in entry):
            raise f.fail(at, "give exactly one of 'at: TIME' or 'after: {agent: A, action: X}'")
        if "at" in entry:
            time = f.number(entry["at"], f"{at}.at", 0, MAX_VALUE)
            events.append(Event(agent, changes, at=time, drop=drop))
        else:
            after = _after(f, entry["after"], f"{at}.after", agents)
            if after.action not in known_actions:
                raise f.fail(f"{at}.after.action", f"{after.action!r} is not an action of the "
                             f"domain; its actions: {listing(sorted(known_actions))}")
            events.append(Event(agent, changes, after=after, drop=drop))
    return Timeline(tuple(events), path)


def _agent(f: Fields, value: Any, where: str, agents: set[str]) -> str:
    name = f.name(value, where)
    if name not in agents:
        raise f.fail(where, f"unknown agent {name!r}; known: {listing(sorted(agents))}")
    return name


def _after(f: Fields, value: Any, where: str, agents: set[str]) -> After:
    entry = f.mapping(value, where)
    f.only(entry, ("agent", "action", "count"), where)
    count = f.whole(entry.get("count", 1), f"{where}.count", 1, 10**6)
    return After(_agent(f, f.required(entry, "agent", where), f"{where}.agent", agents),
                 f.word(f.required(entry, "action", where), f"{where}.action"), count)


def _changes(f: Fields, entry: dict[str, Any], where: str, scenario: Scenario,
             max_cost: float) -> tuple[Change, ...]:
    changes = []
    for component in ("knowledge", "motivation"):
        if component in entry:
            value = f.number(entry[component], f"{where}.{component}", 0, max_cost)
            changes.append(Change(component, value))
    capacity = entry.get("capacity")
    if isinstance(capacity, dict):
        # The default first: setting it clears the per-location values.
        for loc, value in sorted(capacity.items(), key=lambda item: item[0] != "default"):
            at = f"{where}.capacity.{loc}"
            if loc == "default":
                changes.append(Change("capacity", f.number(value, at, 0, max_cost)))
                continue
            if loc not in scenario.locations:
                raise f.fail(at, f"unknown location {cut(loc)}; known: "
                             f"{listing(scenario.locations)}")
            changes.append(Change("capacity", f.number(value, at, 0, max_cost), loc))
    elif capacity is not None:
        changes.append(Change("capacity", f.number(capacity, f"{where}.capacity", 0, max_cost)))
    return tuple(changes)
