"""``hrcplan serve``: the operator console, a world of the plan controller in the browser.

One page (``static/console.html``) and, on ``/ws``, the JSON protocol of
``hrcplan run`` (hrcplan.messages), one message per WebSocket text frame. The
server is the controller's world on the wall clock (hrcplan.live): the page
reports the humans' outcomes (``done``) and their state (``state``), robot
actions complete by themselves after their duration (``Robots.SIMULATED``) or
come from a robot bridge connected to ``/ws`` (``Robots.BRIDGE``).

Every client (each tab, a bridge) receives every message of the run: the
controller's commands, and the world's messages the controller accepted, each
once; one that connects later first receives the run so far, so every tab
shows the same run. A message the controller cannot use is answered, to its
sender only, with an ``error`` naming its number on that connection. A client
that leaves more than MAX_UNREAD messages unread is disconnected. The run
starts when the first client connects and ends with the controller's ``end``;
the server then keeps serving the page and ``/run.json`` (the run as
``hrcplan simulate --json`` writes it) until it is stopped.
"""

from __future__ import annotations

import asyncio
import contextlib
import errno
import heapq
import logging
import math
import queue
import socket
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from enum import Enum
from importlib import resources
from typing import TYPE_CHECKING, Any

from hrcplan.clock import WallClock
from hrcplan.controller import Controller, Run
from hrcplan.errors import HrcplanError, WorldError
from hrcplan.live import drive
from hrcplan.messages import (
    Command,
    Dispatch,
    Done,
    End,
    Error,
    Event,
    Message,
    Outcome,
    Stop,
    dump,
    parse_event,
)
from hrcplan.netguard import HostCheck, Once, guarded_http, loop_errors, own_names
from hrcplan.report import run_json
from hrcplan.scenario import AgentKind, Scenario

if TYPE_CHECKING:
    from starlette.websockets import WebSocket

MAX_MESSAGE = 64 * 1024
"""The largest WebSocket message read, in bytes (a protocol message is far smaller)."""
MAX_QUEUED = 1000
"""World messages waiting for the controller at most; more are answered with an error."""
MAX_UNREAD = 1000
"""Messages a client may leave unread, besides the run so far it is sent on joining; one
more disconnects it (a tab that never reads would otherwise hold them all)."""
MAX_REPORTS_KEPT = 10_000
"""The world's state and facts messages kept for clients that join later; the rest reach
the clients connected then, and are counted (a tab may report for ever)."""


class Robots(str, Enum):
    """Where the robots' outcomes come from."""

    SIMULATED = "simulated"  # each robot action succeeds after its duration
    BRIDGE = "bridge"  # a robot bridge connected to /ws sends their done messages


@dataclass(frozen=True)
class Address:
    host: str = "127.0.0.1"
    port: int = 8765

    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}/"


class OperatorClock(WallClock):
    """The console's wall clock: planning takes its time, and no action is ever overdue.

    The operator reports the humans' outcomes, however late; a robot bridge that
    goes away leaves its action running until it is back or the run is stopped.
    """

    def least_margin(self, units: float, seconds: float) -> float:
        return math.inf


class _Client:
    """One connection: its outgoing messages, how many messages it has sent, and
    whether it left too many unread (``dropped``: it is disconnected)."""

    def __init__(self) -> None:
        self.outbox: asyncio.Queue[str] = asyncio.Queue()
        self.lines = 0
        self.replay = 0  # messages of the run so far, given on joining, not read yet
        self.dropped = asyncio.Event()

    async def next(self) -> str:
        """The next message to send it."""
        line = await self.outbox.get()
        self.replay = max(self.replay - 1, 0)
        return line


class ConsoleWorld:
    """The console as the controller's world (hrcplan.worlds.World).

    ``receive``, ``send`` and ``reject`` run in the controller's thread; the
    rest in the server's event loop. Messages cross over through ``inbox`` (to
    the controller) and ``loop.call_soon_threadsafe`` (to the clients).
    """

    def __init__(self, controller: Controller, robots: Robots,
                 note: Callable[[str], None] = lambda text: None) -> None:
        """``controller`` runs on the wall clock (an OperatorClock); ``note`` tells the
        person who started the server how the run ends (or breaks)."""
        if controller.clock is None:
            raise ValueError("the console's controller runs on the wall clock")
        self.controller, self.robots, self.note = controller, robots, note
        self.wall: WallClock = controller.clock  # the driver's, and the robots'
        self.scale = self.wall.scale
        scenario = controller.scenario
        self.robot_agents = {a.name for a in scenario.agents if a.kind is AgentKind.ROBOT}
        self.inbox: queue.Queue[tuple[Event, _Client | None, int]] = queue.Queue(MAX_QUEUED)
        self.loop: asyncio.AbstractEventLoop | None = None
        self.clients: set[_Client] = set()
        self.log: list[str] = []  # every message sent to the clients so far, in order
        self.thread: threading.Thread | None = None
        # The run as of the controller's last step, built into run.json only when asked for:
        # building it on every message would make each message cost more than the last.
        self.view: Run = controller.so_far()
        self._json: tuple[Run, dict[str, object]] | None = None
        # the controller's thread only:
        self._last: tuple[Event, _Client | None, int] | None = None
        self._completions: list[tuple[float, str]] = []  # (time.monotonic() it ends, action id)
        self._dropped_said = False
        self.reports_kept = self.reports_cut = 0  # the server's side only

    # -- the server's side ------------------------------------------------------------------

    def now(self) -> float:
        """The run's time: seconds since it started, times the scale (0 before it starts)."""
        end = self.controller.end
        if end is not None:
            return end.time
        if self.wall.began is None:
            return 0.0
        return max(self.wall(), self.controller.time)

    def join(self) -> _Client:
        """A new client: it first gets the run so far; the first one starts the run."""
        self.loop = asyncio.get_running_loop()
        client = _Client()
        for line in self.log:
            client.outbox.put_nowait(line)
        client.replay = len(self.log)
        self.clients.add(client)
        if self.thread is None:
            self.thread = threading.Thread(target=self._run, name="hrcplan-controller",
                                           daemon=True)
            self.thread.start()
        return client

    def leave(self, client: _Client) -> None:
        self.clients.discard(client)

    def hear(self, client: _Client, text: str) -> None:
        """One message from a client, for the controller (or an error back to it)."""
        try:
            event = parse_event(text)
        except ValueError as e:
            self.refuse(client, str(e))
            return
        if self.controller.end is not None:
            self.refuse(client, f"the run has ended ({self.controller.end.why}); nothing "
                        "more is read")
            return
        client.lines += 1
        try:
            self.inbox.put_nowait((event, client, client.lines))
        except queue.Full:
            self._tell(client, Error(line=client.lines, error=f"more than {MAX_QUEUED} messages "
                                     "are waiting for the controller; send this one again later"))

    def refuse(self, client: _Client, why: str) -> None:
        """The client's next message cannot be used: the error names its number."""
        client.lines += 1
        self._tell(client, Error(line=client.lines, error=why))

    def stop(self, why: str, wait_s: float) -> None:
        """End the run (if it runs) and wait up to ``wait_s`` for its end."""
        if self.thread is None:
            return
        with contextlib.suppress(queue.Full):
            self.inbox.put((Stop(why=why), None, 0), timeout=wait_s)
        self.thread.join(wait_s)

    def _tell(self, client: _Client, message: Message) -> None:
        self._put(client, dump(message))

    def _publish(self, line: str, report: bool = False) -> None:
        if report and self.reports_kept >= MAX_REPORTS_KEPT:
            if not self.reports_cut:
                self.note(f"more than {MAX_REPORTS_KEPT} state and facts messages: the later "
                          "ones are not kept for pages that join later (said once)")
            self.reports_cut += 1
        else:
            self.log.append(line)
            self.reports_kept += report
        for client in list(self.clients):
            self._put(client, line)

    def _put(self, client: _Client, line: str) -> None:
        """Queue ``line`` for ``client``, or disconnect it if it leaves too many unread."""
        if client.dropped.is_set():
            return
        if client.outbox.qsize() < MAX_UNREAD + client.replay:
            client.outbox.put_nowait(line)
            return
        self.leave(client)
        client.outbox = asyncio.Queue()  # what it did not read is let go at once
        client.dropped.set()
        if not self._dropped_said:
            self._dropped_said = True
            self.note(f"a client left more than {MAX_UNREAD} messages unread: it was "
                      "disconnected (said once)")

    # -- the controller's side (hrcplan.worlds.World) ---------------------------------------------

    def _run(self) -> None:
        try:
            drive(self.controller, self, self.wall)
        except Exception as e:  # e.g. the planner vanished: the run ends, the server stays
            why = str(e) if isinstance(e, HrcplanError) else f"internal error: {e!r}"
            out: list[Command] = []
            self.controller.stop(f"error: {why}", out)
            for command in out:
                self.send(command)
        finally:
            self._accepted()
            self.view = self.controller.so_far()
        end = self.controller.end
        if end is not None:
            how = "success" if end.success else "failure"
            self.note(f"the run ended at t={end.time:.1f}: {how}: {end.why}")

    def receive(self, timeout: float | None) -> Event | None:
        self._accepted()
        self.view = self.controller.so_far()
        if timeout is not None and not math.isfinite(timeout):
            timeout = None  # waiting for an action that is never overdue
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            due = self._completions[0][0] if self._completions else None
            wake = min((t for t in (deadline, due) if t is not None), default=None)
            if due is not None and due <= time.monotonic():
                _, action_id = heapq.heappop(self._completions)
                self._last = (Done(id=action_id, outcome=Outcome.SUCCEEDED,
                                   why="simulated robot: done after its duration"), None, 0)
                return self._last[0]
            try:
                wait = None if wake is None else max(wake - time.monotonic(), 0.0)
                event, client, line = self.inbox.get(timeout=wait)
            except queue.Empty:
                if deadline is not None and time.monotonic() >= deadline:
                    return None
                continue
            if isinstance(event, Done):
                self._completions = [c for c in self._completions if c[1] != event.id]
                heapq.heapify(self._completions)
            self._last = (event, client, line)
            return event

    def send(self, command: Command) -> None:
        self._accepted()
        self.view = self.controller.so_far()
        if isinstance(command, Dispatch) and self.robots is Robots.SIMULATED and \
                command.agent in self.robot_agents:
            # The robot starts it as it gets it: after the planning that preceded it.
            heapq.heappush(self._completions,
                           (time.monotonic() + command.duration / self.scale, command.id))
        if isinstance(command, End):
            self._completions.clear()
        self._call(self._publish, dump(command))

    def reject(self, why: str) -> None:
        last, self._last = self._last, None
        if last is not None and last[1] is not None:
            client = last[1]
            self._call(self._tell, client, Error(line=last[2], error=why))

    def _accepted(self) -> None:
        """The last event was used (not rejected): every client sees it.

        With the time the controller gave it (its driver stamps what the world
        sends): the controller's time as the event's commands go out, or as it next
        asks the world for something.
        """
        if self._last is not None:
            event = self._last[0]
            self._last = None
            if event.type != "stop":
                event = event.model_copy(update={"time": self.controller.time})
            self._call(self._publish, dump(event), event.type in ("state", "facts"))

    def _call(self, function: Callable[..., None], *args: Any) -> None:
        if self.loop is not None and not self.loop.is_closed():
            self.loop.call_soon_threadsafe(function, *args)

    # -- what the page reads -------------------------------------------------------------------

    def snapshot(self) -> dict[str, object]:
        """The run so far as ``hrcplan simulate --json`` writes it (``/run.json``)."""
        view, built = self.view, self._json
        if built is None or built[0] is not view:
            built = self._json = (view, run_json(view))
        return built[1]

    def info(self) -> dict[str, object]:
        """The scenario and settings the page is built from, and the run's time now."""
        scenario: Scenario = self.controller.scenario
        locations = list(scenario.locations)

        def state(agent: str) -> dict[str, object]:
            s = scenario.state.of(agent)
            return {"knowledge": s.knowledge, "motivation": s.motivation,
                    "capacity": dict(s.capacities(locations))}

        return {
            "scenario": scenario.name,
            "planner": self.controller.planner.name,
            "model": self.controller.settings.model,
            "sensing": self.controller.settings.sensing.value,
            "robot": self.robots.value,
            "time_scale": self.scale,
            "max_cost": scenario.state.max_cost,
            "locations": locations,
            "agents": [{"name": a.name, "kind": a.kind.value, "state": state(a.name)}
                       for a in scenario.agents],
            "started": self.wall.began is not None,
            "ended": self.controller.end is not None,
            "now": self.now(),
        }


def page() -> str:
    return resources.files("hrcplan").joinpath("static/console.html").read_text("utf-8")


async def _hear(websocket: WebSocket, world: ConsoleWorld, client: _Client) -> None:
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


def app(world: ConsoleWorld, names: frozenset[str]) -> Any:
    """The console's ASGI application: ``/``, ``/api/console``, ``/run.json``, ``/ws``,
    for requests to ``names`` only (hrcplan.netguard)."""
    from starlette.applications import Starlette
    from starlette.middleware import Middleware
    from starlette.requests import Request
    from starlette.responses import HTMLResponse, JSONResponse, Response
    from starlette.routing import Route, WebSocketRoute
    from starlette.websockets import WebSocketDisconnect

    html = page()

    async def index(request: Request) -> Response:
        return HTMLResponse(html, headers={"Cache-Control": "no-store"})

    async def console(request: Request) -> Response:
        return JSONResponse(world.info(), headers={"Cache-Control": "no-store"})

    async def run(request: Request) -> Response:
        return JSONResponse(world.snapshot(), headers={"Cache-Control": "no-store"})

    async def ws(websocket: WebSocket) -> None:
        await websocket.accept()  # its Host and Origin checked (hrcplan.netguard)
        client = world.join()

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
                WebSocketRoute("/ws", ws)],
        middleware=[Middleware(HostCheck, names=names)],
    )


def bind(address: Address) -> socket.socket:
    """The listening socket (port 0: any free port); WorldError if it cannot be had."""
    family = socket.AF_INET6 if ":" in address.host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind((address.host, address.port))
        sock.listen(128)
    except OSError as e:
        sock.close()
        advice = {
            errno.EADDRINUSE: "something else listens there: choose another --port (0: any "
                              "free one) or stop it",
            errno.EADDRNOTAVAIL: "that is not an address of this machine: give one of its "
                                 "own (127.0.0.1, the default; 0.0.0.0 for all)",
            errno.EACCES: "ports below 1024 need more rights: choose a --port from 1024 on",
        }.get(e.errno or 0, "check --host and --port")
        what = e.strerror or str(e)
        if isinstance(e, socket.gaierror):
            advice = "no such host name: give an address of this machine, e.g. 127.0.0.1"
        raise WorldError(f"--host {address.host} --port {address.port}: cannot listen there "
                         f"({what}); {advice}") from None
    return sock


def serve(world: ConsoleWorld, sock: socket.socket, host: str,
          started: Callable[[Address], None], allowed: Iterable[str] = ()) -> None:
    """Serve the console on ``sock`` (listening on ``host``) until interrupted, to this
    machine's names and ``allowed``; the run is stopped on the way out."""
    import uvicorn

    port = sock.getsockname()[1]
    config = uvicorn.Config(app(world, own_names(host, allowed)), log_level="warning",
                            lifespan="off", http=guarded_http(), ws="websockets-sansio",
                            ws_max_size=MAX_MESSAGE, access_log=False,
                            timeout_keep_alive=5)
    logging.getLogger("uvicorn.error").addFilter(Once())
    server = uvicorn.Server(config)

    async def main() -> None:
        asyncio.get_running_loop().set_exception_handler(loop_errors(world.note))
        await server.serve(sockets=[sock])

    started(Address(host, port))
    try:
        asyncio.run(main())
    finally:
        world.stop("the console server stopped", wait_s=5.0)
        sock.close()
