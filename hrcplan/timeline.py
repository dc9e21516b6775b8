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
from typing import Annotated

from hrcplan.examples import Kind, locate
from hrcplan.inputs import Flag, Name, Shape, StateValues, Word, between, whole
from hrcplan.reading import MAX_VALUE, Document, Loc, listing, read_document
from hrcplan.scenario import Scenario
from hrcplan.state import AgentState
from hrcplan.state import Change as Change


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


class AfterEntry(Shape):
    """``after: {agent: A, action: X, count: N}`` of an event."""

    agent: Name
    action: Word
    count: Annotated[int, whole(1, 10**6)] = 1


class EventEntry(StateValues):
    """An event as a timeline file gives it: when, whose, and the state it sets."""

    at: Annotated[float, between(0, MAX_VALUE)] | None = None
    after: AfterEntry | None = None
    agent: Name
    drop: Flag = False


class TimelineFile(Shape):
    events: tuple[EventEntry, ...]


def load_timeline(path: str | Path, scenario: Scenario,
                  actions: Iterable[str]) -> Timeline:
    """Load a timeline (a path, or a shipped timeline's name); check agents, locations,
    values and action names (the domain's)."""
    path = locate(path, Kind.TIMELINE)
    doc = read_document(path)
    shape = doc.validate(TimelineFile, context={"max_cost": scenario.state.max_cost})
    known = set(actions)
    events = []
    for i, entry in enumerate(shape.events):
        at = ("events", i)
        _check_event(doc, at, entry, scenario)
        if entry.after is not None and entry.after.action not in known:
            raise doc.fail((*at, "after", "action"), f"{entry.after.action!r} is not an "
                           f"action of the domain; its actions: {listing(sorted(known))}")
        after = None if entry.after is None else \
            After(entry.after.agent, entry.after.action, entry.after.count)
        events.append(Event(entry.agent, entry.changes(), at=entry.at, after=after,
                            drop=entry.drop))
    return Timeline(tuple(events), path)


def _check_event(doc: Document, at: Loc, entry: EventEntry, scenario: Scenario) -> None:
    """What an event's shape does not say: its agents and locations are the scenario's,
    it changes something, and fires once."""
    agents = [a.name for a in scenario.agents]
    for where, agent in (((*at, "agent"), entry.agent),
                         ((*at, "after", "agent"), entry.after and entry.after.agent)):
        if agent is not None and agent not in agents:
            raise doc.fail(where, f"unknown agent {agent!r}; known: {listing(sorted(agents))}")
    unknown = entry.unknown_location(scenario.locations)
    if unknown:
        raise doc.fail((*at, *unknown[0]), unknown[1])
    if not entry.changes() and not entry.drop:
        raise doc.fail(at, "an event must set knowledge, motivation or capacity, or drop")
    if (entry.at is None) == (entry.after is None):
        raise doc.fail(at, "give exactly one of 'at: TIME' or 'after: {agent: A, action: X}'")
