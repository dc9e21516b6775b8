"""Running the plan controller against a world, on a virtual or a wall clock.

Virtual: time moves only through the world's messages (``advance``); the
controller answers each with its commands for that time and one ``waiting``.
Wall: time is seconds since the start times ``scale``; the controller acts on
its own timers (planned starts, overdue deadlines) and on each message,
stamped with the time it was read; ``advance`` and ``waiting`` are not used.
Either way the run ends with the controller's ``end``; a world that closes,
or an interrupt, ends it at once as a failure (the ``end`` is still sent).
"""

from __future__ import annotations

from collections.abc import Iterable
from contextlib import suppress

from hrcplan.clock import WallClock
from hrcplan.controller import Controller, Rejected
from hrcplan.errors import HrcplanError
from hrcplan.messages import Advance, Command, Waiting
from hrcplan.worlds import World


def drive(controller: Controller, world: World, wall: WallClock | None = None) -> None:
    """Run until the controller ends. A closed world, a planner or input error that
    stops the program, or an interrupt ends the run too (the world still gets the
    ``end``), and the error goes on."""
    try:
        if wall is None:
            _virtual(controller, world)
        else:
            _wall(controller, world, wall)
    except (HrcplanError, KeyboardInterrupt) as e:
        out: list[Command] = []
        why = "interrupted" if isinstance(e, KeyboardInterrupt) else str(e)
        controller.stop(why, out)
        for command in out:
            with suppress(HrcplanError):  # a world that is gone gets what it can
                world.send(command)
        raise


def _send(world: World, commands: Iterable[Command]) -> None:
    for command in commands:
        world.send(command)


def _virtual(controller: Controller, world: World) -> None:
    while controller.end is None:
        event = world.receive(None)
        if event is None:
            continue
        try:
            commands = controller.handle(event)
        except Rejected as e:
            world.reject(str(e))
            continue
        _send(world, commands)


def _wall(controller: Controller, world: World, clock: WallClock) -> None:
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
            if event.type != "stop":
                event = event.model_copy(update={"time": now()})
            try:
                _send(world, controller.handle(event))
            except Rejected as e:
                world.reject(str(e))
                continue
        if controller.end is None:
            until = act()
