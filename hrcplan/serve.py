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
starts when a client sends ``start`` (the operator's Start button, or a bridge);
``pause`` and ``resume`` stop and run the clock again; ``note`` is the operator's
note, to every tab; ``hello`` with role ``bridge`` says a client is a robot bridge
(every tab is told how many are connected: ``bridges``). It ends with the
controller's ``end``; the server then keeps serving the page, ``/run.json`` (the
run as ``hrcplan simulate --json`` writes it) and ``/log.csv`` until it is
stopped. Every message the controller uses or sends, and the operator's controls,
are kept (hrcplan.session.Log); with a session, in its journal as they happen. A
journal that cannot be written is said once, on stderr and to every tab
(``notice``); the run goes on.
"""

from __future__ import annotations

import asyncio
import contextlib
import heapq
import json
import logging
import math
import queue
import secrets
import signal
import socket
import threading
import time
from collections.abc import Callable, Iterable
from enum import Enum
from typing import Any

from hrcplan.consoleapp import Replay, app, describe, facts_example, replay_app
from hrcplan.controller import Controller, Run
from hrcplan.errors import HrcplanError
from hrcplan.live import drive
from hrcplan.messages import (
    CONTROLS,
    Advance,
    Bridges,
    Command,
    Control,
    Dispatch,
    Done,
    End,
    Error,
    Event,
    Hello,
    Message,
    Note,
    Notice,
    Outcome,
    Pause,
    Pending,
    Start,
    Stop,
    Waiting,
    dump,
    parse_control,
    parse_event,
)
from hrcplan.netguard import Address as Address  # where the console listens, named here too
from hrcplan.netguard import Once, guarded_http, loop_errors, own_names
from hrcplan.netguard import bind as bind
from hrcplan.report import run_json
from hrcplan.scenario import AgentKind
from hrcplan.session import COMMANDS, Journaled, Log, Session
from hrcplan.session import OperatorClock as OperatorClock  # the console's clock, named here too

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
TAKE_END_S = 2.0
"""On the way out, how long the clients have to take what they were sent (the run's
``end``) before the server closes their connections."""
STOP_S = 5.0
"""On the way out, how long the controller has to end the run (it may be planning)."""
STOPPED = "the console server stopped"


class Robots(str, Enum):
    """Where the robots' outcomes come from."""

    SIMULATED = "simulated"  # each robot action succeeds after its duration
    BRIDGE = "bridge"  # a robot bridge connected to /ws sends their done messages


class _Client:
    """One connection: its outgoing messages, how many messages it has sent, its name
    in the journal (``connection N``, in the order they came), what it said it is
    (``hello``), and whether it left too many unread (``dropped``: it is disconnected)."""

    def __init__(self, number: int) -> None:
        self.outbox: asyncio.Queue[str] = asyncio.Queue()
        self.lines = 0
        self.name = f"connection {number}"
        self.role = "tab"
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
                 note: Callable[[str], None] = lambda text: None,
                 session: Session | None = None) -> None:
        """``controller`` runs on the wall clock (an OperatorClock); ``note`` tells the
        person who started the server how the run ends (or breaks); ``session`` keeps
        the journal (its controller Journaled)."""
        if not isinstance(controller.clock, OperatorClock):
            raise ValueError("the console's controller runs on an OperatorClock")
        self.controller, self.robots, self.note = controller, robots, note
        self.wall: OperatorClock = controller.clock  # the driver's, and the robots'
        self.session = session
        self.book: Log = Log() if session is None else session  # what log.csv is made of
        if session is not None:
            session.journal.broken = self._journal_broken
        if isinstance(controller, Journaled):  # the events as it used them, to every tab
            controller.used = self._used
        elif session is not None:
            raise ValueError("a session's controller is Journaled")
        self.instance = secrets.token_hex(6)  # a page knows a restarted server by it
        self.connections = 0
        self.bridges = 0  # clients that said they are robot bridges, connected now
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
        self._completions: list[tuple[float, str]] = []  # (the run's time it ends, action id)
        self._pending: object = None  # the replan due and what it waits for, as last told
        self._dropped_said = False
        self.reports_kept = self.reports_cut = 0  # the server's side only

    # -- the server's side ------------------------------------------------------------------

    def now(self) -> float:
        """The run's time: seconds since it started, times the scale (0 before it starts)."""
        end = self.controller.end
        if end is not None:
            return end.time
        if self.thread is None:
            return 0.0
        return max(self.wall(), self.controller.time)

    def join(self) -> _Client:
        """A new client: it first gets the run so far."""
        self.loop = asyncio.get_running_loop()
        self.connections += 1
        client = _Client(self.connections)
        for line in self.log:
            client.outbox.put_nowait(line)
        client.replay = len(self.log)
        self.clients.add(client)
        return client

    def leave(self, client: _Client) -> None:
        if client in self.clients and client.role == "bridge":
            self.bridges -= 1
            self._bridged(client, "left")
        self.clients.discard(client)

    def _bridged(self, client: _Client, how: str) -> None:
        """Every tab is told how many robot bridges are connected now."""
        self.book.record(client.name, {"type": "bridges", "connected": self.bridges,
                                       "why": f"a robot bridge {how}"})
        self._publish(dump(Bridges(connected=self.bridges)))

    def _journal_broken(self, why: str) -> None:
        """The journal cannot be written (said once): on stderr, and in every tab."""
        self.note(why)
        self._call(self._publish, dump(Notice(text=why)))

    def hear(self, client: _Client, text: str) -> None:
        """One message from a client, for the controller (or an error back to it)."""
        if _kind(text) in CONTROLS:
            try:
                control = parse_control(text)
            except ValueError as e:
                self.refuse(client, str(e))
                return
            self.control(client, control)
            return
        try:
            event = parse_event(text)
        except ValueError as e:
            self.refuse(client, str(e))
            return
        if self.controller.end is not None:
            self.refuse(client, f"the run has ended ({self.controller.end.why}); nothing "
                        "more is read")
            return
        if self.thread is None:
            self.refuse(client, f"{event.type}: the run has not started; press Start (or "
                        "send start) first")
            return
        client.lines += 1
        try:
            self.inbox.put_nowait((event, client, client.lines))
        except queue.Full:
            self._tell(client, Error(line=client.lines, error=f"more than {MAX_QUEUED} messages "
                                     "are waiting for the controller; send this one again later"))

    def control(self, client: _Client | None, message: Control) -> None:
        """The operator starts, pauses or resumes the run, or notes something; a client says
        what it is (or is told why not)."""
        why = self._cannot(message)
        if why is not None:
            if client is not None:
                self.refuse(client, why)
            return
        if client is not None:
            client.lines += 1
        source = "server" if client is None else client.name
        if isinstance(message, Hello | Note):
            self._said(client, source, message)
            return
        if isinstance(message, Start):
            self.book.start(source)
            self.thread = threading.Thread(target=self._run, name="hrcplan-controller",
                                           daemon=True)
            self.thread.start()
            self._publish(dump(Start(time=0.0)))
            return
        if isinstance(message, Pause):
            self.wall.pause()
        at = self.now()  # a resume's: the time the clock stood still at
        if not isinstance(message, Pause):
            self.wall.resume()
        line = dump(message.model_copy(update={"time": at}))
        self.book.record(source, json.loads(line))
        self._publish(line)  # the controller's timers wake early after a pause, never late

    def _said(self, client: _Client | None, source: str, message: Hello | Note) -> None:
        """A note, to every tab with the run's time and its sender; or a client's hello."""
        if isinstance(message, Note):
            line = dump(message.model_copy(update={"time": self.now(), "source": source}))
            self.book.record(source, json.loads(line))
            self._publish(line)
        elif client is not None and message.role != client.role:
            client.role = message.role
            self.bridges += 1 if message.role == "bridge" else -1
            self._bridged(client, "connected" if message.role == "bridge" else "left")

    def _cannot(self, message: Control) -> str | None:
        """Why ``message`` cannot be done now (None: it can)."""
        if isinstance(message, Hello | Note):
            return None  # at any time, even after the end: a debriefing note
        if isinstance(message, Start):
            return None if self.thread is None else "start: the run has already started"
        if self.thread is None:
            return f"{message.type}: the run has not started; press Start first"
        if self.controller.end is not None:
            return f"{message.type}: the run has ended ({self.controller.end.why})"
        if isinstance(message, Pause) == self.wall.paused:
            return f"{message.type}: the run is {'' if self.wall.paused else 'not '}paused"
        return None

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

    async def ending(self, why: str) -> None:
        """On the way out, while the connections are still open: end the run (if it runs)
        and give every client up to TAKE_END_S to take what it was sent, so that every
        tab learns how the run ended before it learns that the server stopped."""
        loop = asyncio.get_running_loop()
        await loop.run_in_executor(None, self.stop, why, STOP_S)
        deadline = loop.time() + TAKE_END_S
        while loop.time() < deadline and any(
                not c.outbox.empty() for c in self.clients if not c.dropped.is_set()):
            await asyncio.sleep(0.02)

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
        self._tell_pending()
        self.view = self.controller.so_far()
        if timeout is not None and not math.isfinite(timeout):
            timeout = None  # waiting for an action that is never overdue
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            # A simulated robot's action ends at a time of the run: it waits out a pause.
            due = None
            if self._completions:
                due = time.monotonic() + (self._completions[0][0] - self.wall()) / self.scale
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
            heapq.heappush(self._completions, (self.wall() + command.duration, command.id))
        if isinstance(command, End):
            self._completions.clear()
        self._tell_pending()
        line = dump(command)
        if command.type in COMMANDS:
            self.book.record("controller", json.loads(line))
        self._call(self._publish, line)

    def _tell_pending(self) -> None:
        """Every tab is told when a replan is due and what the controller waits for."""
        controller = self.controller
        waits = tuple(sorted(r.id for r in controller.running.values()))
        pending = None if controller.pending is None or controller.end is not None else \
            (controller.pending, waits)
        if pending == self._pending:
            return
        self._pending = pending
        if pending is not None and waits:
            reason, why = pending[0]
            self._call(self._publish, dump(Pending(time=controller.time, reason=reason,
                                                   why=why, ids=waits)))

    def _used(self, event: Event, before: float, out: list[Command]) -> None:
        """The controller used ``event`` (with the time it gave it): to every tab, and into
        the journal (an ``advance`` of its own clock only if it did something then)."""
        if isinstance(event, Advance):
            if not all(isinstance(c, Waiting) for c in out):
                self.book.record("clock", json.loads(dump(event)))
            return
        client = self._last[1] if self._last is not None else None
        self._last = None
        line = dump(event)
        source = client.name if client is not None else \
            "simulated robot" if isinstance(event, Done) else "server"
        extra = {"before": before} if isinstance(event, Stop) else {}
        self.book.record(source, json.loads(line), **extra)
        self._call(self._publish, line)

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
            data = run_json(view)
            if self.session is not None:
                data["session"] = self.session.meta()
            built = self._json = (view, data)
        return built[1]

    def info(self) -> dict[str, object]:
        """The scenario and settings the page is built from, and the run's time now."""
        return {
            **describe(self.controller.scenario),
            "facts_example": facts_example(self.controller.scenario,
                                           self.controller.domain.roles),
            "planner": self.controller.planner.name,
            "model": self.controller.settings.model,
            "sensing": self.controller.settings.sensing.value,
            "robot": self.robots.value,
            "time_scale": self.scale,
            "bridges": self.bridges,
            "replay": None,
            "started": self.thread is not None,
            "paused": self.wall.paused,
            "ended": self.controller.end is not None,
            "now": self.now(),
            "instance": self.instance,
            "session": None if self.session is None else {
                "folder": self.session.folder.name, **self.session.meta()},
        }


def _kind(text: str) -> object:
    """The ``type`` of a message, if it is a JSON object with one."""
    try:
        message = json.loads(text)
    except (ValueError, RecursionError):  # the protocol's parser says what is wrong
        return None
    return message.get("type") if isinstance(message, dict) else None


def serve(world: ConsoleWorld | Replay, sock: socket.socket, host: str,
          started: Callable[[Address], None], allowed: Iterable[str] = ()) -> None:
    """Serve the console on ``sock`` (listening on ``host``) until interrupted, to this
    machine's names and ``allowed``: a live run (stopped on the way out), or a saved
    session's replay."""
    import uvicorn

    port = sock.getsockname()[1]
    names = own_names(host, allowed)
    live = world if isinstance(world, ConsoleWorld) else None
    note = world.note
    application = app(world, names) if isinstance(world, ConsoleWorld) else \
        replay_app(world, names)
    config = uvicorn.Config(application, log_level="warning",
                            lifespan="off", http=guarded_http(), ws="websockets-sansio",
                            ws_max_size=MAX_MESSAGE, access_log=False,
                            timeout_keep_alive=5)
    logging.getLogger("uvicorn.error").addFilter(Once())

    class Server(uvicorn.Server):
        async def shutdown(self, sockets: list[socket.socket] | None = None) -> None:
            if live is not None:  # before uvicorn closes the connections
                await live.ending(STOPPED)
            await super().shutdown(sockets)

    server = Server(config)

    async def main() -> None:
        asyncio.get_running_loop().set_exception_handler(loop_errors(note))
        await server.serve(sockets=[sock])

    hung_up: list[int] = []

    def hang_up() -> None:
        hung_up.append(1)
        server.should_exit = True  # as uvicorn does on SIGTERM

    previous = _on_hangup(hang_up)
    started(Address(host, port))
    try:
        asyncio.run(main())
    finally:
        if previous is not None:
            signal.signal(signal.SIGHUP, previous)
        if live is not None:
            live.stop(STOPPED, wait_s=STOP_S)  # if the server did not shut down
        sock.close()
    if hung_up:  # stopped as SIGTERM stops it; now the program's own SIGHUP handling
        signal.raise_signal(signal.SIGHUP)


def _on_hangup(stop: Callable[[], None]) -> Any:
    """SIGHUP (the terminal closed) stops the server as SIGTERM does, not in the middle
    of a request; the handler it replaced (None: none replaced)."""
    if not hasattr(signal, "SIGHUP") or threading.current_thread() is not threading.main_thread():
        return None
    return signal.signal(signal.SIGHUP, lambda signum, frame: stop())
