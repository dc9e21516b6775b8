"""Worlds: what the plan controller acts in, behind one small interface.

A world produces the controller's events (hrcplan.messages: an action done,
a state sensed, facts observed, time advanced, stop) and carries out its
commands. ``simulated`` is the world of ``hrcplan simulate`` (the outcome
model, the domain's effects, the timeline); ``remote`` is another process
speaking the JSON-lines protocol (``hrcplan run``).
"""

from __future__ import annotations

from typing import Protocol

from hrcplan.messages import Command, Event


class World(Protocol):
    def receive(self, timeout: float | None) -> Event | None:
        """The next event; None if ``timeout`` seconds (of the wall clock) pass first."""

    def send(self, command: Command) -> None:
        """Carry out (or pass on) one of the controller's commands."""

    def reject(self, why: str) -> None:
        """The controller could not use the last event received; it changed nothing."""
