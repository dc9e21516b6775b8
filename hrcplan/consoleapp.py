"""The console's web side: the page, and the ASGI applications that serve it.

``app`` serves a live run (hrcplan.serve.ConsoleWorld) on ``/`` (the page),
``/api/console`` (what the page is built from), ``/run.json``, ``/log.csv`` and
``/ws`` (the protocol). ``replay_app`` serves a saved session read-only
(``hrcplan serve SESSION --replay``): the same page, ``/api/console`` saying it is
a replay, ``/api/replay`` (what the tabs were sent, in order, with its wall-clock
time and who sent it), and the session's ``/run.json`` and ``/log.csv``; no
``/ws``, so nothing can be sent.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from hrcplan.errors import InputError
from hrcplan.netguard import HostCheck
from hrcplan.roles import Roles
from hrcplan.scenario import Scenario
from hrcplan.session import JOURNAL, RUN, entries, fingerprint, session_header
from hrcplan.sessionlog import log_csv, shown

if TYPE_CHECKING:
    from starlette.responses import Response
    from starlette.websockets import WebSocket

    from hrcplan.session import Log


class Client(Protocol):
    """One connection to a live console, as its application sees it."""

    dropped: asyncio.Event  # set: it is disconnected (it left too many messages unread)

    async def next(self) -> str: ...


class Live(Protocol):
    """A live console (hrcplan.serve.ConsoleWorld), as its application sees it."""

    book: Log  # what log.csv is made of

    def join(self) -> Any: ...
    def leave(self, client: Any) -> None: ...
    def hear(self, client: Any, text: str) -> None: ...
    def refuse(self, client: Any, why: str) -> None: ...
    def info(self) -> dict[str, object]: ...
    def snapshot(self) -> dict[str, object]: ...


def describe(scenario: Scenario) -> dict[str, object]:
    """What the page draws of a scenario: its locations, agents and their nominal state."""
    locations = list(scenario.locations)

    def state(agent: str) -> dict[str, object]:
        s = scenario.state.of(agent)
        return {"knowledge": s.knowledge, "motivation": s.motivation,
                "capacity": dict(s.capacities(locations))}

    return {"scenario": scenario.name, "max_cost": scenario.state.max_cost,
            "locations": locations,
            "agents": [{"name": a.name, "kind": a.kind.value, "state": state(a.name)}
                       for a in scenario.agents]}


def facts_example(scenario: Scenario, roles: Roles) -> dict[str, str]:
    """The world-change form's placeholders, in the scenario's own facts (as the form
    reads them: a predicate and its arguments, ``;`` between facts): something that was
    somewhere at the start and is now at another location (none to add if there is no
    other location)."""
    where = [(roles.object_at, o.name, o.location) for o in scenario.objects
             if roles.object_at is not None and o.location]
    where += [(roles.agent_at, a.name, a.location) for a in scenario.agents]
    predicate, thing, there = where[0]  # a scenario has an agent
    elsewhere = next((loc for loc in scenario.locations if loc != there), None)
    return {"add": "" if elsewhere is None else f"{predicate} {thing} {elsewhere}",
            "delete": f"{predicate} {thing} {there}"}


def _csv(text: str) -> Response:
    from starlette.responses import Response

    return Response(text, media_type="text/csv; charset=utf-8",
                    headers={"Cache-Control": "no-store",
                             "Content-Disposition": 'attachment; filename="log.csv"'})


def page() -> str:
    return resources.files("hrcplan").joinpath("static/console.html").read_text("utf-8")


async def _hear(websocket: WebSocket, world: Live, client: Client) -> None:
    """Hand each message of ``client``'s connection to the world, until it closes."""
    while True:
        message = await websocket.receive()
        if message["type"] == "websocket.disconnect":
            return
        text = message.get("text")
        if text is None:
            try:
                text = (message.get("bytes") or b"").decode("utf-8")
            except UnicodeDecodeError:
                world.refuse(client, "the message is not UTF-8 text")
                continue
        world.hear(client, text)


def app(world: Live, names: frozenset[str]) -> Any:
    """The console's ASGI application: ``/``, ``/api/console``, ``/run.json``, ``/log.csv``,
    ``/ws``, for requests to ``names`` only (hrcplan.netguard)."""
    from starlette.applications import Starlette
    from starlette.middleware import Middleware
    from starlette.requests import Request
    from starlette.responses import HTMLResponse, JSONResponse
    from starlette.routing import Route, WebSocketRoute
    from starlette.websockets import WebSocketDisconnect

    html = page()

    async def index(request: Request) -> Response:
        return HTMLResponse(html, headers={"Cache-Control": "no-store"})

    async def console(request: Request) -> Response:
        return JSONResponse(world.info(), headers={"Cache-Control": "no-store"})

    async def run(request: Request) -> Response:
        return JSONResponse(world.snapshot(), headers={"Cache-Control": "no-store"})

    async def log(request: Request) -> Response:
        return _csv(world.book.csv())

    async def ws(websocket: WebSocket) -> None:
        await websocket.accept()  # its Host and Origin checked (hrcplan.netguard)
        client: Client = world.join()

        async def forward() -> None:
            try:
                while True:
                    await websocket.send_text(await client.next())
            except Exception:  # the connection is gone: the receiving loop below ends it
                return

        tasks = (asyncio.create_task(forward()), asyncio.create_task(client.dropped.wait()),
                 hearing := asyncio.create_task(_hear(websocket, world, client)))
        try:
            # Dropped, it is left without a closing handshake: a peer that does not read
            # would not take one (hrcplan.netguard cuts the connection).
            await asyncio.wait(tasks[1:], return_when=asyncio.FIRST_COMPLETED)
            if hearing.done():
                with contextlib.suppress(WebSocketDisconnect):
                    hearing.result()
        finally:
            world.leave(client)
            for task in tasks:
                task.cancel()

    return Starlette(
        routes=[Route("/", index), Route("/api/console", console), Route("/run.json", run),
                Route("/log.csv", log), WebSocketRoute("/ws", ws)],
        middleware=[Middleware(HostCheck, names=names)],
    )


@dataclass(frozen=True)
class Replay:
    """A saved session, to be looked at again: what the page shows of it."""

    info: dict[str, object]
    shown: list[dict[str, Any]]
    """What the tabs were sent, in order (hrcplan.sessionlog.shown)."""
    run: dict[str, object] | None
    """Its run.json (None: it has none, its server died; hrcplan serve --out rebuilds it)."""
    csv: str
    note: Callable[[str], None] = field(default=lambda text: None, compare=False)
    """Tells the person who started the server what went wrong while serving."""


def load_replay(path: Path, note: Callable[[str], None]) -> tuple[Replay, str | None]:
    """The session in folder ``path`` (or of journal ``path``), and a warning, if any;
    InputError if it cannot be read: it is the command's input, not its output."""
    from hrcplan.scenario import load_scenario

    folder = path.parent if path.name == JOURNAL else path
    journal = folder / JOURNAL
    if not journal.is_file():
        raise InputError(f"--replay {path}: no {JOURNAL} there; give a session folder "
                           "(session-001/) or its journal")
    lines = list(entries(journal))
    header = session_header(journal, lines)
    scenario_file = Path(header.scenario_file)
    state_file = None if header.state_file is None else Path(header.state_file)
    try:
        scenario = load_scenario(scenario_file, state_file)
        same = fingerprint(scenario_file, state_file) == header.fingerprint
    except (OSError, ValueError) as e:
        raise InputError(f"{journal}: cannot read the session's scenario {scenario_file} "
                           f"({e}); put it back to replay the session") from None
    warning = None if same else (f"{scenario_file} changed since the session: the lanes are "
                                 "drawn from the scenario as it is now")
    run = None
    if (folder / RUN).is_file():
        with contextlib.suppress(OSError, ValueError):
            run = json.loads((folder / RUN).read_text(encoding="utf-8"))
    info = {**describe(scenario), "planner": header.planner, "model": header.sensing.value
            != "none", "sensing": header.sensing.value, "robot": header.robot,
            "time_scale": header.time_scale, "started": True, "paused": False,
            "ended": True, "now": 0.0, "instance": "replay", "bridges": 0,
            "session": {"folder": folder.name, "participant": header.participant,
                        "condition": header.condition, "opened": header.opened},
            "replay": {"run": run is not None}}
    body = [entry for _, entry in lines[1:]]
    return Replay(info, shown(body), run, log_csv(body), note), warning


def replay_app(replay: Replay, names: frozenset[str]) -> Any:
    """The read-only console of a saved session, for requests to ``names`` only."""
    from starlette.applications import Starlette
    from starlette.middleware import Middleware
    from starlette.requests import Request
    from starlette.responses import HTMLResponse, JSONResponse
    from starlette.routing import Route

    html = page()
    fresh = {"Cache-Control": "no-store"}

    async def index(request: Request) -> Response:
        return HTMLResponse(html, headers=fresh)

    async def console(request: Request) -> Response:
        return JSONResponse(replay.info, headers=fresh)

    async def played(request: Request) -> Response:
        return JSONResponse(replay.shown, headers=fresh)

    async def run(request: Request) -> Response:
        if replay.run is None:
            return JSONResponse({"error": "the session has no run.json (its server died); "
                                 "hrcplan serve --out rebuilds it"}, status_code=404)
        return JSONResponse(replay.run, headers=fresh)

    async def log(request: Request) -> Response:
        return _csv(replay.csv)

    return Starlette(
        routes=[Route("/", index), Route("/api/console", console),
                Route("/api/replay", played), Route("/run.json", run),
                Route("/log.csv", log)],
        middleware=[Middleware(HostCheck, names=names)],
    )
