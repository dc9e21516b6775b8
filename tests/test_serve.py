"""hrcplan serve: the console's server over HTTP and /ws, as a real process on a free port."""

from __future__ import annotations

import asyncio
import json
import os
import re
import selectors
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from websockets.exceptions import ConnectionClosed, InvalidStatus
from websockets.sync.client import ClientConnection, connect
from websockets.typing import Origin

from hrcplan.errors import WorldError
from tests.conftest import CONSOLE_ENV, PAPER

START_S = 30.0  # to start the server: imports and reading the domain, on a busy machine


@dataclass
class Server:
    url: str
    process: subprocess.Popen[str]
    stderr: str = ""

    @property
    def ws(self) -> str:
        return self.url.replace("http://", "ws://") + "ws"

    def get(self, path: str, **headers: str) -> Any:
        request = urllib.request.Request(self.url + path.lstrip("/"), headers=headers)
        with urllib.request.urlopen(request, timeout=10) as response:
            body = response.read().decode("utf-8")
        return json.loads(body) if path.endswith("json") or path.startswith("/api") else body


@contextmanager
def served(*args: str | Path, scenario: Path = PAPER, ending: signal.Signals = signal.SIGINT,
           code: int = 130) -> Iterator[Server]:
    """``hrcplan serve SCENARIO --port 0 ARGS``; on the way out Ctrl-C (or ``ending``), which
    must end it with exit code 130 (``code``) and no traceback."""
    command = [sys.executable, "-m", "hrcplan", "serve", str(scenario), "--port", "0",
               *map(str, args)]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, env={**os.environ, **CONSOLE_ENV})
    assert process.stdout is not None
    selector = selectors.DefaultSelector()
    selector.register(process.stdout, selectors.EVENT_READ)
    line = ""
    if selector.select(START_S):
        line = process.stdout.readline()
    selector.close()
    found = re.search(r"http://[0-9.]+:\d+/", line)
    if found is None:
        process.kill()
        _, err = process.communicate(timeout=10)
        raise AssertionError(f"hrcplan serve did not start: {line!r} {err}")
    server = Server(found.group(0), process)
    try:
        yield server
    finally:
        process.send_signal(ending)
        _, server.stderr = process.communicate(timeout=20)
        assert "Traceback" not in server.stderr, server.stderr
        assert process.returncode == code, server.stderr


START = json.dumps({"type": "start"})
"""The operator's Start (or a bridge's): the run starts on it, not on a connection."""


def receive(ws: ClientConnection, until: str, timeout: float = 10.0,
            accept: Any = None) -> list[dict[str, Any]]:
    """Messages up to and including the first of type ``until`` (that ``accept`` accepts)."""
    seen: list[dict[str, Any]] = []
    deadline = time.monotonic() + timeout
    while True:
        left = deadline - time.monotonic()
        assert left > 0, f"no {until!r} within {timeout} s; got {seen}"
        try:
            message = json.loads(ws.recv(timeout=left))
        except TimeoutError:
            continue
        seen.append(message)
        if message["type"] == until and (accept is None or accept(message)):
            return seen


def complete(ws: ClientConnection, agents: set[str], timeout: float = 30.0) -> list[
        dict[str, Any]]:
    """Report every dispatched action of ``agents`` as succeeded, until the end."""
    seen: list[dict[str, Any]] = []
    deadline = time.monotonic() + timeout
    while not seen or seen[-1]["type"] != "end":
        assert time.monotonic() < deadline, f"the run did not end: {seen}"
        seen.append(json.loads(ws.recv(timeout=timeout)))
        if seen[-1]["type"] == "dispatch" and seen[-1]["agent"] in agents:
            ws.send(json.dumps({"type": "done", "id": seen[-1]["id"], "outcome": "succeeded"}))
    return seen


def test_page_console_and_a_plan_on_start() -> None:
    with served("--time-scale", "10") as server:
        page = server.get("/")
        assert "<title>hrcplan console</title>" in page
        assert not re.search(r"""(src|href)=["']?(https?:)?//""", page), \
            "the page loads nothing from elsewhere"
        info = server.get("/api/console")
        assert info["started"] is False and info["robot"] == "simulated"
        assert [(a["name"], a["kind"]) for a in info["agents"]] == [("robot", "robot"),
                                                                  ("human", "human")]
        assert info["agents"][1]["state"]["knowledge"] == 1.0
        with connect(server.ws) as ws:
            time.sleep(0.3)
            assert server.get("/api/console")["started"] is False, "a connection starts nothing"
            ws.send(START)
            assert json.loads(ws.recv(timeout=10)) == {"type": "start", "time": 0.0}
            first = json.loads(ws.recv(timeout=10))
            assert first["type"] == "plan" and first["index"] == 0
            assert first["reason"] == "initial"
            lanes = {a["agent"] for a in first["actions"]}
            assert lanes == {"robot", "human"} and len(first["actions"]) == 7
            dispatched = receive(ws, "dispatch", accept=lambda m: m["agent"] == "human")
            assert dispatched[-1]["name"] == "grasp"
        assert server.get("/api/console")["started"] is True
        run = server.get("/run.json")
        assert run["plans"][0]["reason"] == "initial" and run["ended"] == "not ended"


def test_bad_messages_are_answered_to_their_sender_only() -> None:
    bad = [
        "garbage",
        json.dumps({"type": "state", "agent": "nobody", "knowledge": 1}),
        json.dumps({"type": "state", "agent": "human", "knowledge": 11}),
        json.dumps({"type": "state", "agent": "human", "capacity": {"wp9": 3}}),
        json.dumps({"type": "state", "agent": "human", "knowledge": "3"}),
        json.dumps({"type": "done", "id": "p7-1", "outcome": "succeeded"}),
        json.dumps({"type": "done", "id": "p0-0", "outcome": "maybe"}),
        json.dumps({"type": "advance", "time": 5}),
        json.dumps({"type": "facts", "add": [["at", "blue", "mars"]]}),
        json.dumps([1, 2]),
        # Each would end the run for every tab if the planner got it.
        json.dumps({"type": "facts", "add": [["at", "wp1", "wp2"]]}),
        json.dumps({"type": "state", "agent": "human", "knowledge": 1e-300}),
    ]
    with served("--time-scale", "10") as server, connect(server.ws) as a, \
            connect(server.ws) as b:
        a.send(START)
        receive(a, "plan")
        receive(b, "plan")
        for line in bad:
            a.send(line)
        a.send(b"\xff\xfe")  # not UTF-8
        errors: list[dict[str, Any]] = []
        while len(errors) < len(bad) + 1:  # those the controller rejects come a little later
            errors += [m for m in receive(a, "error") if m["type"] == "error"]
        assert sorted(e["line"] for e in errors) == list(range(2, len(bad) + 3))  # 1: start
        text = " | ".join(e["error"] for e in errors)
        for expected in ("nobody", "outside", "wp9", "valid number", "p7-1", "outcome", "advance",
                         "mars", "UTF-8", "argument 1 of at", "too small"):
            assert expected in text
        time.sleep(0.3)
        others = []
        while True:
            try:
                others.append(json.loads(b.recv(timeout=0.1)))
            except TimeoutError:
                break
        assert not [m for m in others if m["type"] in ("error", "state", "facts")]
        run = server.get("/run.json")
        assert run["state_changes"] == [] and run["failed"] == 0
        # Too large a message closes that connection, and only that one.
        with pytest.raises(ConnectionClosed):
            a.send("x" * 100_000)
            a.recv(timeout=5)
        b.send(json.dumps({"type": "state", "agent": "human", "motivation": 2}))
        assert receive(b, "state")[-1]["motivation"] == 2


def test_every_tab_sees_the_same_run() -> None:
    with served("--time-scale", "10") as server, connect(server.ws) as a, \
            connect(server.ws) as b:
        a.send(START)
        seen_a = receive(a, "dispatch", accept=lambda m: m["agent"] == "human")
        a.send(json.dumps({"type": "state", "agent": "human", "capacity": {"wp5": 10}}))
        seen_a += receive(a, "cancel")
        seen_b = receive(b, "cancel")
        state = [m for m in seen_b if m["type"] == "state"]
        assert len(state) == 1 and state[0]["capacity"] == {"wp5": 10.0}
        assert state[0]["time"] == seen_b[-1]["time"], "the state's time is the controller's"
        assert seen_a == seen_b
        with connect(server.ws) as late:
            replay = receive(late, "cancel")
        assert replay == seen_a, "a tab that connects later gets the run so far"


def test_a_robot_bridge_runs_the_paper_example_to_its_end(tmp_path: Path) -> None:
    out = tmp_path / "out"
    with served("--robot", "bridge", "--time-scale", "200", "--out", out) as server, \
            connect(server.ws) as bridge:
        bridge.send(START)
        seen = complete(bridge, {"robot", "human"})
        end = seen[-1]
        assert end["success"] is True and end["replans"] == 0 and end["executed"] == 7
        assert end["assigned"] == {"robot": 4, "human": 3}
        dones = [m for m in seen if m["type"] == "done"]
        assert len(dones) == 7 and all(not (m.get("why") or "").startswith("the simulated")
                                       for m in dones)
        run = server.get("/run.json")
        assert run["success"] is True and run["ended"] == "goal reached"
    kept = json.loads((out / "session-001" / "run.json").read_text(encoding="utf-8"))
    assert kept == run
    assert set(kept) >= {"success", "ended", "replans", "executed", "failed", "assigned",
                         "succeeded", "makespan", "plans", "actions", "state_changes"}


def test_simulated_robots_complete_after_their_duration() -> None:
    scale = 100.0
    with served("--time-scale", str(scale)) as server, connect(server.ws) as ws:
        ws.send(START)
        seen = complete(ws, {"human"})
        assert seen[-1]["success"] is True
        robot = [m for m in seen if m["type"] == "done" and m["id"] in
                 {d["id"] for d in seen if d["type"] == "dispatch" and d["agent"] == "robot"}]
        assert len(robot) == 4
        assert all("simulated robot" in m["why"] for m in robot)
        starts = {m["id"]: m for m in seen if m["type"] == "dispatch"}
        for done in robot:  # never before its duration is over (later on a busy machine)
            dispatch = starts[done["id"]]
            assert done["time"] >= dispatch["time"] + dispatch["duration"] - 0.02 * scale
        assert seen[-1]["time"] >= 120, "the robot's four actions take 120 time units"
        run = server.get("/run.json")
        assert run["success"] is True and run["assigned"] == {"robot": 4, "human": 3}


def test_only_this_site_and_this_machine() -> None:
    with served() as server:
        with pytest.raises(InvalidStatus):
            connect(server.ws, origin=Origin("http://evil.example"), open_timeout=5)
        with pytest.raises(urllib.error.HTTPError) as refused:
            server.get("/", Host="evil.example:8765")
        assert refused.value.code == 400
        with connect(server.ws, origin=Origin(server.url.rstrip("/"))) as ws:
            ws.send(START)
            assert json.loads(ws.recv(timeout=10))["type"] == "start"


def _handshake(port: int, host: str) -> bytes:
    """The status line of a WebSocket handshake to /ws with ``host`` as its Host."""
    with socket.create_connection(("127.0.0.1", port), timeout=10) as conn:
        conn.sendall(f"GET /ws HTTP/1.1\r\nHost: {host}\r\nUpgrade: websocket\r\n"
                     "Connection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
                     "Sec-WebSocket-Version: 13\r\n\r\n".encode())
        return conn.recv(200).split(b"\r\n", 1)[0]


def test_on_every_address_only_this_machines_names() -> None:
    """Listening on all addresses, the console still answers only its own names (and those
    allowed): a page cannot rebind its name to the console's address."""
    with served("--host", "0.0.0.0", "--allow-host", "console.test") as server:
        port = int(server.url.rstrip("/").rsplit(":", 1)[1])
        for host in ("evil.example", "evil.example.", "127.0.0.1.evil.example"):
            with pytest.raises(urllib.error.HTTPError) as refused:
                server.get("/api/console", Host=f"{host}:{port}")
            assert refused.value.code == 400
            assert "--allow-host" in refused.value.read().decode()
            assert _handshake(port, f"{host}:{port}") == b"HTTP/1.1 403 Forbidden"
        for host in ("console.test", "localhost", "127.0.0.1", socket.gethostname()):
            assert server.get("/api/console", Host=f"{host}:{port}")["scenario"] == "paper"
        assert _handshake(port, f"localhost:{port}") == b"HTTP/1.1 101 Switching Protocols"
        with pytest.raises(InvalidStatus):  # this machine, another port: another site
            connect(f"ws://127.0.0.1:{port}/ws", origin=Origin("http://127.0.0.1:1"),
                    open_timeout=5)


def test_a_port_in_use_is_a_clear_error() -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen(1)
        port = taken.getsockname()[1]
        done = subprocess.run([sys.executable, "-m", "hrcplan", "serve", str(PAPER), "--port",
                               str(port)], capture_output=True, text=True, timeout=60,
                              env={**os.environ, **CONSOLE_ENV})
    assert done.returncode == WorldError.exit_code, done.stderr
    assert f"--port {port}" in done.stderr and "Traceback" not in done.stderr


def test_stop_from_the_page_ends_the_run() -> None:
    with served("--time-scale", "10") as server, connect(server.ws) as ws:
        ws.send(START)
        receive(ws, "plan")
        ws.send(json.dumps({"type": "stop", "why": "the operator stopped the run"}))
        end = receive(ws, "end")[-1]
        assert end["success"] is False and "operator" in end["why"]
        ws.send(json.dumps({"type": "state", "agent": "human", "motivation": 2}))
        assert "has ended" in receive(ws, "error")[-1]["error"]
        assert server.get("/api/console")["ended"] is True


@pytest.mark.parametrize("sensing", ["none", "estimated"])
def test_sensing_decides_what_a_report_does(sensing: str) -> None:
    with served("--time-scale", "10", "--sensing", sensing) as server, \
            connect(server.ws) as ws:
        ws.send(START)
        receive(ws, "plan")
        ws.send(json.dumps({"type": "state", "agent": "human", "capacity": {"wp5": 10}}))
        assert receive(ws, "state")[-1]["capacity"] == {"wp5": 10.0}
        time.sleep(0.5)
        run = server.get("/run.json")
        change = run["state_changes"][0]
        assert change["event"] == "human: capacity at wp5 = 10"
        # The baseline records the report and senses nothing; the estimator takes it as
        # an observation of its belief.
        assert change["sensed"] is (sensing == "estimated")
        if sensing == "none":
            assert change["replan"] is False
        assert server.get("/api/console")["sensing"] == sensing


def test_a_human_action_waits_for_the_operator_however_late() -> None:
    """The wall clock's overdue rule (2 s past the planned end) is not the console's."""
    with served("--time-scale", "100") as server, connect(server.ws) as ws:
        ws.send(START)
        grasp = receive(ws, "dispatch", accept=lambda m: m["agent"] == "human")[-1]
        time.sleep(3.0)  # 300 time units after a 10-unit grasp was due to end
        assert not [a for a in server.get("/run.json")["actions"] if a["outcome"] == "failed"]
        ws.send(json.dumps({"type": "done", "id": grasp["id"], "outcome": "succeeded"}))
        done = receive(ws, "done", accept=lambda m: m["id"] == grasp["id"])[-1]
        assert done["time"] >= 300


# -- in process: the console's world, its controller and a fake operator ------------------


async def _console_with_a_slow_chef(dispatch: str, scale: float, until: Any
                                    ) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """The kitchen in the console (its robot simulated), with an operator who reports each
    of the chef's actions done 1.5 times its planned duration after its dispatch; the
    messages every tab gets up to the first that ``until`` accepts, and the run."""
    from hrcplan.clock import DispatchMode
    from hrcplan.controller import Controller, Settings
    from hrcplan.pipeline import planner_named
    from hrcplan.planners import Options
    from hrcplan.scenario import load_scenario
    from hrcplan.serve import ConsoleWorld, Robots
    from hrcplan.session import OperatorClock

    controller = Controller(load_scenario(KITCHEN), planner_named("kairos", Options(timeout_s=30)),
                            Settings(dispatch=DispatchMode(dispatch)), clock=OperatorClock(scale))
    world = ConsoleWorld(controller, Robots.SIMULATED)
    client = world.join()
    world.hear(client, START)
    loop = asyncio.get_running_loop()
    seen: list[dict[str, Any]] = []
    assert json.loads(await client.outbox.get())["type"] == "start"
    try:
        while not seen or not until(seen[-1]):
            seen.append(json.loads(await asyncio.wait_for(client.outbox.get(), 30)))
            if seen[-1]["type"] == "dispatch" and seen[-1]["agent"] == "chef":
                late = seen[-1]["time"] + 1.5 * seen[-1]["duration"] - world.wall()
                done = json.dumps({"type": "done", "id": seen[-1]["id"], "outcome": "succeeded"})
                loop.call_later(max(late, 0.0) / scale, world.hear, client, done)
    finally:
        world.stop("the test has seen enough", wait_s=10)
    return seen, world.snapshot()


KITCHEN = PAPER.parent / "kitchen.yaml"


def test_the_console_waits_for_a_slow_chef_by_links() -> None:
    seen, run = asyncio.run(_console_with_a_slow_chef("links", 200.0,
                                                      lambda m: m["type"] == "end"))
    assert seen[-1]["success"] is True and seen[-1]["failed"] == 0 and run["replans"] == 0
    plan = {a["id"]: a for a in seen[0]["actions"]}
    name = {f"({' '.join([a['name'], *a['args']])})": a["id"] for a in plan.values()}
    chop, put = name["(chop arm carrot board)"], name["(put chef carrot board)"]
    assert plan[chop]["after"][put] == "end", "the page shows what the chop waits for"
    times = {m["id"]: m["time"] for m in seen if m["type"] in ("dispatch", "done")
             and m["id"] in (chop, put) and (m["type"] == "dispatch") == (m["id"] == chop)}
    assert times[chop] >= times[put], "the robot's chop started after the chef's put was done"
    # The chef's walk ends 20 late (0.1 s): with the put to come, 24 late, less the chop's
    # 14 of slack, the plan ends 10 later. (A robot's done may be a busy machine's wake-up
    # late, which is no lateness below 0.05 s.)
    walk = name["(walk chef pantry board)"]
    forecast = next(m for m in seen if m["type"] == "forecast" and m["id"] == walk)
    assert forecast["makespan"] > max(a["start"] + a["duration"] for a in plan.values()) + 9.9


def test_the_console_fails_the_robot_on_a_slow_chef_by_the_timetable() -> None:
    seen, run = asyncio.run(_console_with_a_slow_chef(
        "time", 50.0, lambda m: m["type"] == "cancel" and "did not hold" in m["why"]))
    failed = [a for a in run["actions"] if a["outcome"] == "failed"]
    assert [f"({' '.join([a['name'], *a['args']])})" for a in failed] == \
        ["(chop arm carrot board)"]
    assert failed[0]["why"].startswith("conditions did not hold at its start")
    chop = next(a["id"] for a in seen[0]["actions"] if a["name"] == "chop" and
                a["args"][1] == "carrot")
    assert seen[-1]["ids"] == [chop], "every tab is told"


def test_replan_now_a_bridge_that_says_hello_notes_and_the_log_csv(tmp_path: Path) -> None:
    out = tmp_path / "out"
    with served("--robot", "bridge", "--time-scale", "200", "--out", out) as server, \
            connect(server.ws) as tab, connect(server.ws) as bridge:
        assert server.get("/api/console")["bridges"] == 0
        bridge.send(json.dumps({"type": "hello", "role": "bridge"}))
        assert receive(tab, "bridges")[-1] == {"type": "bridges", "connected": 1}
        assert server.get("/api/console")["bridges"] == 1
        tab.send(START)
        seen = receive(bridge, "dispatch", accept=lambda m: m["agent"] == "human")
        tab.send(json.dumps({"type": "replan", "why": "the participant asked to swap"}))
        tab.send(json.dumps({"type": "replan"}))
        assert "already due" in receive(tab, "error")[-1]["error"]
        seen += receive(bridge, "cancel")
        assert seen[-1]["why"] == "the participant asked to swap"
        for running in (m for m in seen if m["type"] == "dispatch"):  # done: then the replan
            bridge.send(json.dumps({"type": "done", "id": running["id"], "outcome": "succeeded"}))
        tab.send(json.dumps({"type": "note", "text": "P07 asks a question"}))
        note = receive(bridge, "note")[-1]
        assert note["source"] == "connection 1" and note["text"] == "P07 asks a question"
        seen = complete(bridge, {"robot", "human"})
        plans = [m for m in seen if m["type"] == "plan"]
        assert plans[0]["reason"] == "requested", "replanned once the running actions ended"
        assert seen[-1]["success"] is True
        log = server.get("/log.csv")
    bridge_left = [line for line in log.splitlines() if ",bridges," in line]
    assert bridge_left and "connection 2" in bridge_left[0]
    assert ",connection 1,note,P07 asks a question" in log
    assert ",connection 1,replan," in log
    folder = out / "session-001"
    kept = (folder / "log.csv").read_text("utf-8")
    assert kept.splitlines()[0] == "wall_clock,run_time,source,type,summary"
    assert kept.count("\n") >= log.count("\n"), "the bridge's leaving is kept too"
    run = json.loads((folder / "run.json").read_text("utf-8"))
    assert [p["reason"] for p in run["plans"]] == ["initial", "requested"]
    # The journal has the replan: a rebuild makes the same run.
    from hrcplan.session import rebuild

    (folder / "run.json").rename(tmp_path / "kept.json")
    rebuild(folder)
    again = json.loads((folder / "run.json").read_text("utf-8"))
    assert again["plans"] == run["plans"] and again["actions"] == run["actions"]

    # The session again, read-only: what its tabs were sent, its run.json, its log.
    with served("--replay", scenario=folder) as replay:
        info = replay.get("/api/console")
        assert info["replay"] == {"run": True} and info["agents"][0]["name"] == "robot"
        played = replay.get("/api/replay")
        kinds = [e["message"]["type"] for e in played]
        assert kinds[:2] == ["bridges", "start"] and {"note", "replan", "end"} <= set(kinds)
        assert "planned" not in kinds and "advance" not in kinds
        assert replay.get("/run.json") == again
        with pytest.raises((InvalidStatus, OSError)):
            connect(replay.ws, open_timeout=5)


def test_the_world_change_example_is_the_scenarios_and_ctrl_c_tells_every_tab_the_end(
        ) -> None:
    """The form's placeholders are facts of this scenario (the kitchen's, not the paper's),
    which the console takes; on Ctrl-C every open tab gets the run's ``end`` before its
    connection closes."""
    with served("--time-scale", "10", scenario=PAPER.parent / "kitchen.yaml") as server:
        example = server.get("/api/console")["facts_example"]
        assert example == {"add": "item-at onion pantry", "delete": "item-at onion board"}
        with connect(server.ws) as ws, connect(server.ws) as other:
            ws.send(START)
            receive(ws, "plan")
            ws.send(json.dumps({"type": "facts", "add": [example["add"].split()],
                                "delete": [example["delete"].split()]}))
            assert receive(ws, "facts")[-1]["add"] == [["item-at", "onion", "pantry"]]
            server.process.send_signal(signal.SIGINT)
            for tab in (ws, other):
                end = receive(tab, "end")[-1]
                assert end["why"] == "stopped by the world: the console server stopped"
                assert end["success"] is False
            server.process.wait(20)
