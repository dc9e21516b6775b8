"""The live surfaces against what a careless or hostile peer sends: a world's and a tab's
messages, a controller's commands to ``hrcplan world``, the console's connections,
and text meant for the operator's terminal. In process, except where a real server is
the thing under test."""

from __future__ import annotations

import asyncio
import json
import logging
import os
import socket
import threading
import time
from collections.abc import Iterator
from typing import Any

import pytest

from hrcplan import netguard
from hrcplan.command_line import untrusted_note
from hrcplan.controller import Controller, Run, Settings
from hrcplan.live import drive
from hrcplan.messages import (
    MAX_WHY,
    Command,
    Event,
    Stop,
    Waiting,
    keep,
    parse_event,
    visible,
)
from hrcplan.pipeline import planner_named
from hrcplan.planners import Options
from hrcplan.scenario import load_scenario
from hrcplan.serve import ConsoleWorld, OperatorClock, Robots
from hrcplan.timeline import Timeline
from hrcplan.worlds.remote import serve as serve_world
from hrcplan.worlds.simulated import SimulatedWorld
from tests.conftest import PAPER

# -- a world's messages -----------------------------------------------------------------


@pytest.mark.parametrize(("line", "expected"), [
    ({"type": "state", "agent": "human", "time": 1, "knowledge": 1e-300}, "too small"),
    ({"type": "state", "agent": "human", "time": 1, "capacity": {"wp1": 2e-13}}, "too small"),
    ({"type": "state", "agent": "human", "time": 1, "motivation": 2e6},
     "outside [0, 1e+06]"),
    ({"type": "done", "id": "p0-0", "outcome": "failed", "time": 1e13}, "outside [0, 1e+12]"),
    ({"type": "done", "id": "p0-0", "outcome": "failed", "time": 1e-200}, "too small"),
    ({"type": "advance", "time": int("9" * 400)}, "finite"),
    ({"type": "done", "id": "p" * 65, "outcome": "failed"}, "at most 64 characters"),
    ({"type": "state", "agent": "h" * 65, "knowledge": 1}, "at most 64 characters"),
    ({"type": "facts", "add": [["at", "x" * 65, "wp1"]]}, "at most 64 characters"),
    ({"type": "state", "agent": "human", "capacity": {"w" * 65: 1}}, "at most 64 characters"),
])
def test_world_numbers_and_names_follow_the_input_files_rules(line: dict[str, Any],
                                                             expected: str) -> None:
    with pytest.raises(ValueError, match=expected.replace("[", r"\[").replace("+", r"\+")):
        parse_event(json.dumps(line))


def test_a_field_given_twice_is_refused() -> None:
    for line in ('{"type": "stop", "type": "advance", "time": 0}',
                 '{"type": "done", "id": "p0-1", "outcome": "failed", "outcome": "succeeded"}'):
        with pytest.raises(ValueError, match="is given twice; give each field once"):
            parse_event(line)


def test_free_text_is_kept_cut_with_a_count() -> None:
    why = "é" * (MAX_WHY + 4321)
    event = parse_event(json.dumps({"type": "stop", "why": why}))
    assert isinstance(event, Stop) and event.why == keep(why) and event.why is not None
    assert event.why.startswith("é" * MAX_WHY) and event.why.endswith(
        "[4321 more characters cut]")
    assert keep("short") == "short"


def test_visible_escapes_what_a_terminal_would_obey() -> None:
    assert visible("plain text, ünïcödé") == "plain text, ünïcödé"
    shown = visible("a\x1b]0;title\x07b\x1b[2J\nc\r\u202ed\x9b\x7f")
    assert shown == "a\\x1b]0;title\\x07b\\x1b[2J\\nc\\r\\u202ed\\x9b\\x7f"
    assert not any(ord(c) < 32 or 0x7f <= ord(c) <= 0x9f for c in shown)


def test_untrusted_text_reaches_stderr_escaped(capsys: pytest.CaptureFixture[str]) -> None:
    untrusted_note("stopped by the world: \x1b]0;owned\x07\x1b[31mred")
    err = capsys.readouterr().err
    assert "\x1b" not in err and "\x07" not in err
    assert "\\x1b]0;owned\\x07\\x1b[31mred" in err


class Scripted:
    """A world that sends given lines (as the wire would) and keeps what comes back."""

    def __init__(self, lines: list[dict[str, Any]]) -> None:
        self.lines = [json.dumps(line) for line in lines]
        self.commands: list[Command] = []
        self.rejected: list[str] = []

    def receive(self, timeout: float | None) -> Event | None:
        return parse_event(self.lines.pop(0))

    def send(self, command: Command) -> None:
        self.commands.append(command)

    def reject(self, why: str) -> None:
        self.rejected.append(why)


def test_wrongly_typed_facts_are_refused_and_the_run_goes_on() -> None:
    scenario = load_scenario(PAPER)
    controller = Controller(scenario, planner_named("kairos", Options(timeout_s=30)),
                            Settings())
    world = Scripted([
        {"type": "advance", "time": 0},
        {"type": "facts", "time": 1, "add": [["at", "wp1", "wp2"]]},  # a location as locatable
        {"type": "facts", "time": 1, "delete": [["holding", "blue", "human"]]},
        {"type": "facts", "time": 1, "add": [["at", "blue", "wp9"]]},
        {"type": "facts", "time": 1, "add": [["at", *["wp1"] * 500]]},
        {"type": "facts", "time": 1, "add": [["hand-free", "human"], ["at", "blue", "wp2"]],
         "delete": [["at", "blue", "wp2"]]},
        {"type": "stop", "why": "enough"},
    ])
    drive(controller, world)
    assert world.rejected[:2] == [
        "facts.add[0]: (at wp1 wp2): argument 1 of at must be of type locatable; wp1 is a "
        "location",
        "facts.delete[0]: (holding blue human): argument 1 of holding must be of type agent; "
        "blue is a box"]
    assert "'wp9' is not an agent, location or object" in world.rejected[2]
    assert "is not a fact of domain" in world.rejected[3] and len(world.rejected[3]) < 400
    assert world.rejected[4] == ("facts: (at blue wp2) is both added and deleted; send the "
                                 "two changes as two messages, in the order they happened")
    assert controller.changes == []  # none of them was taken in
    end = controller.result()
    assert end.ended == "stopped by the world: enough" and len(end.plans) == 1


class Hangup(Scripted):
    """A world whose run the process's end (SIGHUP: the terminal closed) cuts short."""

    def receive(self, timeout: float | None) -> Event | None:
        if not self.lines:
            raise SystemExit(129)
        return super().receive(timeout)


def test_a_run_cut_short_by_a_hangup_still_tells_its_world_the_end() -> None:
    controller = Controller(load_scenario(PAPER), planner_named("kairos", Options()),
                            Settings())
    world = Hangup([{"type": "advance", "time": 0}])
    with pytest.raises(SystemExit):
        drive(controller, world)
    assert world.commands[-1].type == "end" and controller.result().ended == "interrupted"


# -- what hrcplan world takes from its controller ---------------------------------------------


def test_world_answers_a_bad_dispatch_as_a_protocol_error() -> None:
    scenario = load_scenario(PAPER)
    move = {"type": "dispatch", "id": "p0-0", "agent": "robot", "name": "move",
            "args": ["robot", "wp1", "wp3"], "time": 0}
    commands = [{**move, "duration": "NaN"}, {**move, "duration": -5},
                {**move, "duration": "Infinity"}, {**move, "duration": 1e308, "time": 1e308},
                {"type": "waiting", "time": 0, "until": "Infinity"},
                {"type": "error", "line": 1, "error": "\x1b[2J" + "x" * 5000},
                {"type": "end", "time": 0, "success": False, "why": "", "replans": 0,
                 "executed": 0, "failed": 0, "assigned": {}, "succeeded": {}}]
    text = "\n".join(json.dumps(c) for c in commands).replace('"NaN"', "NaN")
    text = text.replace('"Infinity"', "Infinity") + "\n"
    source, feed = os.pipe()
    out, sink = os.pipe()
    os.write(feed, text.encode())
    os.close(feed)
    notes: list[str] = []
    try:
        serve_world(SimulatedWorld(scenario, Timeline(()), 1), source, sink, notes.append)
    finally:
        for fd in (source, out, sink):
            os.close(fd)
    assert [n.split(": ", 1)[1].split(":")[0] for n in notes[:4]] == [
        "dispatch.duration", "dispatch.duration", "dispatch.duration", "dispatch.time"]
    assert "the controller could not use line 1" in notes[4]
    assert notes[4].endswith("more characters cut]") and len(notes[4]) < 1200
    assert len(notes) == 5


def test_world_refuses_commands_for_an_earlier_time() -> None:
    scenario = load_scenario(PAPER)
    move = {"type": "dispatch", "id": "p0-1", "agent": "robot", "name": "move",
            "args": ["robot", "wp1", "wp3"], "duration": 50}
    commands = [{**move, "time": 0}, {"type": "waiting", "time": 0, "until": None},
                {**move, "id": "p0-2", "args": ["robot", "wp3", "wp1"], "time": 10},
                {"type": "waiting", "time": 50, "until": 20},
                {"type": "waiting", "time": 40, "until": None},
                {"type": "end", "time": 50, "success": False, "why": "", "replans": 0,
                 "executed": 1, "failed": 0, "assigned": {}, "succeeded": {}}]
    source, feed = os.pipe()
    out, sink = os.pipe()
    os.write(feed, ("\n".join(json.dumps(c) for c in commands) + "\n").encode())
    os.close(feed)
    notes: list[str] = []
    try:
        serve_world(SimulatedWorld(scenario, Timeline(()), 1), source, sink, notes.append)
        sent = os.read(out, 1 << 16).decode().splitlines()
    finally:
        for fd in (source, out, sink):
            os.close(fd)
    # After the move's done at 50: a dispatch at 10, a wake at 20, a waiting at 40.
    assert [n.split(": ")[1] for n in notes] == ["dispatch.time", "waiting.until",
                                                  "waiting.time"]
    assert all("before the world's time 50" in n for n in notes)
    assert [json.loads(line).get("time") for line in sent] == [0.0, 50.0, 50.0]


# -- the console --------------------------------------------------------------------------------


def test_the_console_builds_run_json_only_when_asked(monkeypatch: pytest.MonkeyPatch) -> None:
    import hrcplan.serve
    from hrcplan.report import run_json

    built: list[Run] = []

    def counted(run: Run) -> dict[str, object]:
        built.append(run)
        return run_json(run)

    monkeypatch.setattr(hrcplan.serve, "run_json", counted)
    scenario = load_scenario(PAPER)
    controller = Controller(scenario, planner_named("kairos", Options(timeout_s=30)),
                            Settings(), clock=OperatorClock(10.0))
    world = ConsoleWorld(controller, Robots.SIMULATED)
    for i in range(200):
        world.send(Waiting(time=float(i), until=None))
    assert built == []
    first = world.snapshot()
    assert world.snapshot() is first and len(built) == 1
    world.send(Waiting(time=201.0, until=None))
    assert world.snapshot()["success"] is False and len(built) == 2


def test_a_client_that_leaves_too_many_messages_unread_is_disconnected(
        monkeypatch: pytest.MonkeyPatch) -> None:
    import hrcplan.serve

    monkeypatch.setattr(hrcplan.serve, "MAX_UNREAD", 3)
    notes: list[str] = []
    controller = Controller(load_scenario(PAPER), planner_named("kairos", Options()),
                            Settings(), clock=OperatorClock(10.0))
    world = ConsoleWorld(controller, Robots.SIMULATED, note=notes.append)
    world.thread = threading.Thread(target=lambda: None)  # no run: only its clients
    world.log = [f"earlier {i}" for i in range(10)]

    async def session() -> None:
        idle, reader = world.join(), world.join()
        assert [await reader.next() for _ in range(10)] == world.log  # the run so far
        for i in range(3):  # three unread are fine, besides the run so far
            world._publish(f"new {i}")
        assert not idle.dropped.is_set() and not reader.dropped.is_set()
        for _ in range(3):
            await reader.next()
        world._publish("new 3")
        world._publish("new 4")
        assert idle.dropped.is_set() and idle not in world.clients
        assert idle.outbox.qsize() == 0  # what it left unread is let go
        assert not reader.dropped.is_set() and reader.outbox.qsize() == 2

    asyncio.run(session())
    assert notes == ["a client left more than 3 messages unread: it was disconnected "
                     "(said once)"]


def test_host_names_and_origins() -> None:
    names = netguard.own_names("0.0.0.0", ["Console.Test"])
    assert {"127.0.0.1", "localhost", "::1", "0.0.0.0", "console.test",
            socket.gethostname().lower()} <= names
    assert netguard.host_of("[::1]:8765") == "::1"
    assert netguard.host_of("LOCALHOST.:8765") == "localhost"
    for bad in ("[::1", "[::1]x", "a:b", ":80", ""):
        assert netguard.host_of(bad) is None, bad

    def refused(*headers: tuple[str, str], websocket: bool = True) -> str | None:
        return netguard.refusal([(k.encode(), v.encode()) for k, v in headers], names,
                                websocket)

    assert refused(("host", "localhost:8765"), ("origin", "http://localhost:8765")) is None
    assert refused(("host", "console.test:80")) is None
    assert "--allow-host" in (refused(("host", "evil.example:8765")) or "")
    assert "--allow-host" in (refused(("host", "127.0.0.1.evil.example")) or "")
    assert refused() == refused(("host", "a"), ("host", "a")) == "a request needs one Host header"
    for origin in ("http://evil.example", "http://localhost:9999", "null", "file://",
                   "http://localhost:8765.evil.example"):
        assert refused(("host", "localhost:8765"), ("origin", origin)), origin
    # A plain page load carries no Origin check (a rebinding page fails on Host already).
    assert refused(("host", "localhost:8765"), ("origin", "http://x"), websocket=False) is None


@pytest.fixture
def guarded(monkeypatch: pytest.MonkeyPatch) -> Iterator[int]:
    """A server with the console's HTTP protocol, at most 4 connections, 0.3 s a request;
    its port."""
    import uvicorn

    monkeypatch.setattr(netguard, "MAX_CONNECTIONS", 4)
    monkeypatch.setattr(netguard, "REQUEST_S", 0.3)

    async def hello(scope: Any, receive: Any, send: Any) -> None:
        await send({"type": "http.response.start", "status": 200, "headers": []})
        await send({"type": "http.response.body", "body": b"hello"})

    sock = socket.create_server(("127.0.0.1", 0))
    server = uvicorn.Server(uvicorn.Config(hello, http=netguard.guarded_http(),
                                           lifespan="off", log_level="critical"))
    thread = threading.Thread(target=lambda: asyncio.run(server.serve(sockets=[sock])))
    thread.start()
    while not server.started:
        time.sleep(0.01)
    yield sock.getsockname()[1]
    server.should_exit = True
    thread.join(10)
    sock.close()


def _closed(conn: socket.socket) -> bool:
    """Whether the server closed ``conn`` (within a generous 10 s)."""
    conn.settimeout(10)
    try:
        return conn.recv(100) == b""
    except ConnectionResetError:
        return True


def test_connections_that_send_nothing_or_trickle_are_closed(guarded: int) -> None:
    idle = socket.create_connection(("127.0.0.1", guarded))
    trickle = socket.create_connection(("127.0.0.1", guarded))
    trickle.sendall(b"GET / HTTP/1.1\r\nHost: x\r\n")  # and never the end of its head
    assert _closed(idle) and _closed(trickle)
    with socket.create_connection(("127.0.0.1", guarded)) as fine:
        fine.sendall(b"GET / HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n")
        fine.settimeout(10)
        assert fine.recv(100).startswith(b"HTTP/1.1 200")
    idle.close()
    trickle.close()


def test_one_connection_too_many_closes_the_oldest_idle_one(
        guarded: int, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(netguard, "REQUEST_S", 60.0)
    held = [socket.create_connection(("127.0.0.1", guarded)) for _ in range(4)]
    time.sleep(0.2)  # the server has taken them
    with socket.create_connection(("127.0.0.1", guarded)) as fine:
        assert _closed(held[0])  # idle connections cannot lock the others out
        fine.sendall(b"GET / HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n")
        fine.settimeout(10)
        assert fine.recv(100).startswith(b"HTTP/1.1 200")
    for conn in held:
        conn.close()


def test_a_peer_that_never_reads_cannot_hold_its_connection(
        monkeypatch: pytest.MonkeyPatch) -> None:
    import uvicorn

    monkeypatch.setattr(netguard, "CLOSE_S", 0.3)
    body = b"x" * (16 << 20)  # more than the kernel's buffers hold

    async def big(scope: Any, receive: Any, send: Any) -> None:
        await send({"type": "http.response.start", "status": 200, "headers": []})
        await send({"type": "http.response.body", "body": body})

    sock = socket.create_server(("127.0.0.1", 0))
    server = uvicorn.Server(uvicorn.Config(big, http=netguard.guarded_http(),
                                           lifespan="off", log_level="critical"))
    thread = threading.Thread(target=lambda: asyncio.run(server.serve(sockets=[sock])))
    thread.start()
    try:
        while not server.started:
            time.sleep(0.01)
        conn = socket.socket()
        conn.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        conn.connect(sock.getsockname())
        conn.sendall(b"GET / HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n")
        for held in (True, False):  # the server takes it, closes it, and it is gone
            for _ in range(1000):
                if bool(server.server_state.connections) == held:
                    break
                time.sleep(0.01)
        assert not server.server_state.connections  # though the peer never read
        conn.close()
    finally:
        server.should_exit = True
        thread.join(10)
        sock.close()


def test_server_errors_are_told_once() -> None:
    notes: list[str] = []
    handle = netguard.loop_errors(notes.append)
    loop = asyncio.new_event_loop()
    try:
        for _ in range(100):
            handle(loop, {"message": "socket.accept() out of system resource",
                          "exception": OSError(24, "Too many open files")})
    finally:
        loop.close()
    assert notes == ["hrcplan serve: socket.accept() out of system resource: [Errno 24] Too "
                     "many open files (said once)"]
    records = [logging.LogRecord("uvicorn.error", logging.WARNING, "", 0, "Invalid HTTP "
                                 "request received.", None, None) for _ in range(100)]
    once = netguard.Once()
    assert sum(once.filter(r) for r in records) == 1



def test_the_record_of_changes_is_bounded_with_a_count(monkeypatch: pytest.MonkeyPatch) -> None:
    # A world that reports for ever (a fact already true, again and again) grew the run's
    # record without bound; replans are always kept (there are few of them).
    import hrcplan.controller

    monkeypatch.setattr(hrcplan.controller, "MAX_CHANGES", 3)
    controller = Controller(load_scenario(PAPER), planner_named("kairos", Options(timeout_s=30)),
                            Settings())
    again = {"type": "facts", "time": 1, "add": [["hand-free", "robot"]], "why": "again"}
    world = Scripted([{"type": "advance", "time": 0}, *[again] * 8,
                      {"type": "facts", "time": 2, "delete": [["hand-free", "robot"]]},
                      {"type": "stop", "why": "enough"}])
    drive(controller, world)
    changes = controller.result().state_changes
    assert [c.event for c in changes[:3]] == ["again"] * 3
    assert changes[3].replan and changes[3].event == "-(hand-free robot)"
    assert changes[4].event == "5 more changes that replanned nothing, not kept (the record " \
        "keeps 3)" and not changes[4].replan and len(changes) == 5


def test_the_console_keeps_a_bounded_history_of_reports(monkeypatch: pytest.MonkeyPatch) -> None:
    import hrcplan.serve

    monkeypatch.setattr(hrcplan.serve, "MAX_REPORTS_KEPT", 2)
    notes: list[str] = []
    controller = Controller(load_scenario(PAPER), planner_named("kairos", Options()),
                            Settings(), clock=OperatorClock(10.0))
    world = ConsoleWorld(controller, Robots.SIMULATED, note=notes.append)
    for i in range(5):
        world._publish(f"state {i}", report=True)
        world._publish(f"dispatch {i}")
    # Commands (bounded by the plans) are all kept, reports up to the bound.
    assert world.log == ["state 0", "dispatch 0", "state 1", *[f"dispatch {i}" for i in
                                                                 range(1, 5)]]
    assert world.reports_cut == 3
    assert notes == ["more than 2 state and facts messages: the later ones are not kept for "
                     "pages that join later (said once)"]
