"""Running the plan controller against a world, on a virtual or a wall clock.

Virtual: time moves only through the world's messages (``advance``); the
controller answers each with its commands for that time and one ``waiting``.
Wall: time is seconds since the start times ``scale``; the controller acts on
its own timers (planned starts, overdue deadlines) and on each message,
stamped with the time it was read; ``advance`` and ``waiting`` are not used.
Either way the run ends with the controller's ``end``; a world that closes,
or an interrupt, ends it at once as a failure (the ``end`` is still sent). On
the wall clock a stop or an interrupt ends the run at the clock's time then,
not at the last message's: the run lasted until it was stopped.

A world's facts are checked as strictly as the scenario's own (``Gate``): a
fact the planner would refuse is answered with an error, not planned with.
"""

from __future__ import annotations

from collections.abc import Iterable
from contextlib import suppress

from hrcplan.clock import WallClock
from hrcplan.controller import Controller, Rejected
from hrcplan.durative import is_a
from hrcplan.errors import HrcplanError
from hrcplan.messages import Advance, Command, Event, Facts, Stop, Waiting
from hrcplan.reading import ECHO_CHARS, Atom, listing
from hrcplan.worlds import World


class Gate:
    """What a world may say of the world: facts of the domain's predicates, with the
    scenario's agents, locations and objects as arguments of the types the predicate
    takes (as hrcplan.domain.check_scenario checks the scenario's own facts)."""

    def __init__(self, controller: Controller) -> None:
        scenario, self.domain = controller.scenario, controller.domain
        self.kinds: dict[str, str] = {a.name: a.kind.value for a in scenario.agents}
        self.kinds |= {loc: self.domain.roles.location for loc in scenario.locations}
        self.kinds |= {o.name: o.type for o in scenario.objects}

    def admit(self, event: Event) -> Event:
        """``event`` if the controller may take it; Rejected says why not."""
        if isinstance(event, Facts):
            for side, facts in (("add", event.add), ("delete", event.delete)):
                for i, fact in enumerate(facts):
                    why = self._wrong(fact)
                    if why:
                        raise Rejected(f"facts.{side}[{i}]: {why}")
            both = next((f for f in event.delete if f in set(event.add)), None)
            if both is not None:
                raise Rejected(f"facts: ({_shown(both)}) is both added and deleted; send "
                               "the two changes as two messages, in the order they happened")
        return event

    def _wrong(self, fact: Atom) -> str | None:
        """What is wrong with ``fact`` (None: nothing)."""
        domain = self.domain
        shown = _shown(fact)
        arity = domain.predicates.get(fact[0])
        if arity is None or arity != len(fact) - 1:
            return (f"({shown}) is not a fact of domain {domain.name}: its predicates are "
                    + listing(f"{p}/{n}" for p, n in sorted(domain.predicates.items())))
        unknown = [a for a in fact[1:] if a not in self.kinds]
        if unknown:
            return f"{unknown[0]!r} is not an agent, location or object of the scenario"
        for n, (arg, allowed) in enumerate(zip(fact[1:], domain.signatures.get(fact[0], ()),
                                               strict=False), 1):
            kind = self.kinds[arg]
            if allowed and "object" not in allowed and \
                    not any(is_a(domain.types, kind, t) for t in allowed):
                return (f"({shown}): argument {n} of {fact[0]} must be of type "
                        f"{' or '.join(sorted(allowed))}; {arg} is a {kind}")
        return None


def _shown(fact: Atom) -> str:
    text = " ".join(fact)
    return text if len(text) <= ECHO_CHARS else text[:ECHO_CHARS - 3] + "..."


def drive(controller: Controller, world: World, wall: WallClock | None = None) -> None:
    """Run until the controller ends. A closed world, a planner or input error that
    stops the program, or an interrupt ends the run too (the world still gets the
    ``end``), and the error goes on."""
    gate = Gate(controller)
    try:
        if wall is None:
            _virtual(controller, world, gate)
        else:
            _wall(controller, world, wall, gate)
    except (HrcplanError, KeyboardInterrupt, SystemExit) as e:
        # SystemExit: the process ends on a signal (SIGHUP, the terminal closed); its
        # world still hears that the run is over.
        out: list[Command] = []
        why = str(e) if isinstance(e, HrcplanError) else "interrupted"
        # An interrupt on the wall clock ends the run at the clock's time; an error ends
        # it where the controller was (a journal replays that).
        at = wall() if wall is not None and not isinstance(e, HrcplanError) else None
        controller.stop(why, out, at)
        for command in out:
            with suppress(HrcplanError):  # a world that is gone gets what it can
                world.send(command)
        raise


def _send(world: World, commands: Iterable[Command]) -> None:
    for command in commands:
        world.send(command)


def _virtual(controller: Controller, world: World, gate: Gate) -> None:
    while controller.end is None:
        event = world.receive(None)
        if event is None:
            continue
        try:
            commands = controller.handle(gate.admit(event))
        except Rejected as e:
            world.reject(str(e))
            continue
        _send(world, commands)


def _wall(controller: Controller, world: World, clock: WallClock, gate: Gate) -> None:
    def now() -> float:
        return max(clock(), controller.time)

    def act() -> float | None:
        commands = controller.handle(Advance(time=now()))
        _send(world, (c for c in commands if not isinstance(c, Waiting)))
        return next((c.until for c in commands if isinstance(c, Waiting)), None)

    until = act()
    while controller.end is None:
        timeout = None if until is None else max(until - now(), 0.0) / clock.scale
        event = world.receive(timeout)
        if event is not None:
            if isinstance(event, Advance):
                world.reject("advance: the controller runs on the wall clock (--clock wall); "
                             "advance is for --clock virtual")
                continue
            if isinstance(event, Stop):
                # A stop has no time: the controller's clock comes up to now first, so
                # that the run ends when it was stopped, not at the last message.
                act()
            else:
                event = event.model_copy(update={"time": now()})
            try:
                _send(world, controller.handle(gate.admit(event)))
            except Rejected as e:
                world.reject(str(e))
                continue
        if controller.end is None:
            until = act()
