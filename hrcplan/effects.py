"""What an action needs and does to a set of facts, by the domain's time points.

The controller keeps the world it believes this way and the simulated world
the true one: both apply the same domain semantics (at start, over all, at end).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from hrcplan.durative import GroundAction
from hrcplan.scenario import Atom


@dataclass(frozen=True)
class Started:
    """An action under way: what its start changed, so that a failure can undo it."""

    ground: GroundAction
    added: frozenset[Atom]
    removed: frozenset[Atom]


def unmet(ground: GroundAction, facts: set[Atom], when: Iterable[str]) -> str:
    """The conditions of ``ground`` at the time points ``when`` that ``facts`` miss, as PDDL."""
    when = tuple(when)
    if all(ground.cond_pos[w] <= facts and ground.cond_neg[w].isdisjoint(facts) for w in when):
        return ""  # the usual case, without sorting anything
    missing = [f"({' '.join(a)})" for w in when for a in sorted(ground.cond_pos[w])
               if a not in facts]
    missing += [f"(not ({' '.join(a)}))" for w in when for a in sorted(ground.cond_neg[w])
                if a in facts]
    return " ".join(missing)


def start(ground: GroundAction, facts: set[Atom]) -> Started:
    """Apply the action's start effects to ``facts``."""
    removed = frozenset(ground.delete["start"] & facts)
    added = frozenset(ground.add["start"] - facts)
    facts -= removed
    facts |= added
    return Started(ground, added, removed)


def finish(started: Started, facts: set[Atom], success: bool) -> None:
    """End the action: its end effects if it succeeded, else the undoing of its start.

    Undoing restores the facts its start removed and removes those it added:
    this assumes no other agent changed them meanwhile, which a valid plan of
    a domain whose start effects guard shared facts (the shipped ones) ensures.
    """
    if success:
        facts -= started.ground.delete["end"]
        facts |= started.ground.add["end"]
    else:
        facts -= started.added
        facts |= started.removed
