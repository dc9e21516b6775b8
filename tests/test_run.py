"""hrcplan run: the plan controller live, over the JSON-lines protocol.

The controller runs as a real process (``python -m hrcplan run``); the tests
are its world, or start one (``hrcplan world``, the example bridge) with --world.
"""

from __future__ import annotations

import json
import os
import select
import signal
import subprocess
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from hrcplan.cache import PlanCache
from hrcplan.clock import WallClock
from hrcplan.controller import Controller
from hrcplan.domain import load_domain
from hrcplan.errors import WorldError
from hrcplan.experiments import table1_specs
from hrcplan.live import drive
from hrcplan.messages import Cancel, Command, End, Error, Stop
from hrcplan.pipeline import planner_named
from hrcplan.planners import Options
from hrcplan.report import run_json
from hrcplan.scenario import load_scenario
from hrcplan.sensing import sensing_of
from hrcplan.simulate import Settings, simulate
from hrcplan.timeline import Event, Timeline, load_timeline
from hrcplan.worlds.remote import RemoteWorld, serve
from hrcplan.worlds.simulated import SimulatedWorld
from tests.conftest import PAPER, PROBLEMS, ROOT

DISTRACTED = PROBLEMS / "timelines" / "paper-distracted.yaml"
HRCPLAN = [sys.executable, "-m", "hrcplan"]
LIMIT_S = 30.0
"""No test waits longer than this for a line or an exit: every exit is bounded."""
Message = dict[str, Any]


class Session:
    """``hrcplan run`` as a process; the test is its world on stdin/stdout."""

    def __init__(self, *args: str | Path) -> None:
        self.process = subprocess.Popen([*HRCPLAN, "run", *map(str, args)], cwd=ROOT,
                                        stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                        stderr=subprocess.PIPE)
        self.buffer = b""
        self.seen: list[Message] = []
        self.lines = 0  # sent

    def send(self, message: Message | str | bytes) -> None:
        data = message if isinstance(message, bytes) else (
            message if isinstance(message, str) else json.dumps(message)).encode()
        assert self.process.stdin is not None
        self.process.stdin.write(data + b"\n")
        self.process.stdin.flush()
        self.lines += 1

    def read(self, limit_s: float = LIMIT_S) -> Message:
        assert self.process.stdout is not None
        deadline = time.monotonic() + limit_s
        while b"\n" not in self.buffer:
            left = deadline - time.monotonic()
            ready, _, _ = select.select([self.process.stdout], [], [], max(left, 0))
            assert ready, f"no line within {limit_s} s; seen: {self.seen[-3:]}"
            chunk = os.read(self.process.stdout.fileno(), 1 << 16)
            assert chunk, f"the controller closed its output; seen: {self.seen[-3:]}"
            self.buffer += chunk
        line, _, self.buffer = self.buffer.partition(b"\n")
        message: Message = json.loads(line)
        self.seen.append(message)
        return message

    def read_until(self, *types: str) -> list[Message]:
        """Messages up to and including the first of one of ``types``."""
        got = [self.read()]
        while got[-1]["type"] not in types:
            got.append(self.read())
        return got

    def finish(self) -> tuple[int, str]:
        """Its exit code and stderr, once it exits (within LIMIT_S)."""
        assert self.process.stdin is not None and self.process.stderr is not None
        self.process.stdin.close()
        code = self.process.wait(LIMIT_S)
        err = self.process.stderr.read().decode()
        assert "Traceback" not in err, err
        return code, err


class PerfectWorld:
    """A virtual-clock world in which every action succeeds at its planned end (the
    ``slow`` agents' after ``pace`` times their planned durations)."""

    def __init__(self, session: Session, slow: frozenset[str] = frozenset(),
                 pace: float = 1.0) -> None:
        self.session = session
        self.slow, self.pace = slow, pace
        self.running: dict[str, Message] = {}
        self.dispatched: list[Message] = []

    def advance(self, at: float) -> list[Message]:
        self.session.send({"type": "advance", "time": at})
        return self.commands()

    def commands(self) -> list[Message]:
        got = self.session.read_until("waiting", "end")
        for message in got:
            if message["type"] == "dispatch":
                if message["agent"] in self.slow:
                    message = {**message, "duration": message["duration"] * self.pace}
                self.running[message["id"]] = message
                self.dispatched.append(message)
        return got

    def step(self, until: float | None) -> tuple[float, list[Message]]:
        """The next time something happens: the actions that end then are done."""
        ends = [a["time"] + a["duration"] for a in self.running.values()]
        now = min([*ends, *([until] if until is not None else [])])
        done = [a for a in self.running.values() if a["time"] + a["duration"] == now]
        for action in done:
            del self.running[action["id"]]
            self.session.send({"type": "done", "id": action["id"], "outcome": "succeeded",
                               "time": now})
        return now, done


def _run_to_end(world: PerfectWorld, got: list[Message]) -> Message:
    while got[-1]["type"] != "end":
        now, _ = world.step(got[-1]["until"])
        got = world.advance(now)
    return got[-1]


def _until_the_humans_grasp(world: PerfectWorld, got: list[Message]) -> float:
    """Run until the human's grasp is done (not yet advanced past); the time it ends."""
    while True:
        now, done = world.step(got[-1]["until"])
        if any(a["agent"] == "human" and a["name"] == "grasp" for a in done):
            return now
        got = world.advance(now)


Start = Callable[..., Session]


@pytest.fixture
def session() -> Iterator[Start]:
    """Start ``hrcplan run`` with these arguments; killed after the test if still running."""
    sessions: list[Session] = []

    def start(*args: str | Path) -> Session:
        sessions.append(Session(*args))
        return sessions[-1]

    yield start
    for s in sessions:
        if s.process.poll() is None:
            s.process.kill()
            s.process.wait()


# -- the done-criteria -------------------------------------------------------


def test_a_reported_state_change_replans_and_the_human_keeps_away_from_wp5(
        session: Start) -> None:
    run = session(PAPER)
    world = PerfectWorld(run)
    got = world.advance(0.0)
    assert got[0]["type"] == "plan" and got[0]["reason"] == "initial"
    now = _until_the_humans_grasp(world, got)
    run.send({"type": "state", "agent": "human", "time": now, "capacity": {"wp5": 10}})
    run.send("this is not json")
    cancel, error = run.read_until("error")
    assert cancel["type"] == "cancel" and cancel["why"] == "human: capacity at wp5 = 10"
    assert error == {"type": "error", "line": run.lines, "error": error["error"]}
    assert "Invalid JSON" in error["error"]
    dispatched_before = len(world.dispatched)
    got = world.advance(now)
    end = _run_to_end(world, got)
    plans = [m for m in run.seen if m["type"] == "plan"]
    assert [p["reason"] for p in plans] == ["initial", "state-change"]
    assert plans[1]["why"] == "human: capacity at wp5 = 10"
    after = world.dispatched[dispatched_before:]
    assert not [a for a in after if a["agent"] == "human" and "wp5" in a["args"]]
    assert end["success"] is True and end["why"] == "goal reached"
    assert end["replans"] == 1 and end["failed"] == 0
    code, err = run.finish()
    assert code == 0, err


@pytest.mark.parametrize("dispatch", ["links", "time"])
def test_a_chef_slower_than_planned_is_waited_for_by_links(session: Start, dispatch: str
                                                          ) -> None:
    run = session(PROBLEMS / "kitchen.yaml", "--dispatch", dispatch)
    world = PerfectWorld(run, frozenset({"chef"}), 1.5)
    end = _run_to_end(world, world.advance(0.0))
    code, _ = run.finish()
    assert code == 0 and end["success"] is True
    if dispatch == "links":
        assert (end["failed"], end["replans"]) == (0, 0)
    else:  # the robot's chop is due before the chef has put the carrot on the board
        assert end["failed"] >= 1


# -- the same controller: run + the simulated world as a process == simulate ------------


def _masked(data: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in data.items() if k != "planner_time_s"}


@pytest.mark.parametrize("extra", [[], ["--no-model"]])
def test_run_with_the_simulated_world_is_simulate(tmp_path: Path, extra: list[str]) -> None:
    world = f"{sys.executable} -m hrcplan world {PAPER} --timeline {DISTRACTED} --seed 1"
    ran = subprocess.run([*HRCPLAN, "run", str(PAPER), *extra, "--world", world, "--out",
                          str(tmp_path / "run")], capture_output=True, timeout=120, cwd=ROOT)
    assert ran.returncode == 0, ran.stderr.decode()
    simulated = subprocess.run([*HRCPLAN, "simulate", str(PAPER), "--timeline", str(DISTRACTED),
                                "--seed", "1", *extra, "--out", str(tmp_path / "sim")],
                               capture_output=True, timeout=120, cwd=ROOT)
    assert simulated.returncode == 0, simulated.stderr.decode()
    live = json.loads((tmp_path / "run" / "run.json").read_text())
    assert _masked(live) == _masked(json.loads((tmp_path / "sim" / "run.json").read_text()))
    assert live["success"] is (not extra) and live["replans"] == (5 if extra else 1)
    lines = [json.loads(line) for line in ran.stdout.decode().splitlines()]
    assert lines[-1]["type"] == "end" and lines[-1]["replans"] == live["replans"]
    assert [m["reason"] for m in lines if m["type"] == "plan"] == [p["reason"] for p in
                                                                   live["plans"]]


@pytest.mark.parametrize("dispatch", ["links", "time"])
def test_run_with_a_noisy_simulated_world_is_simulate(tmp_path: Path, dispatch: str) -> None:
    kitchen, noise = PROBLEMS / "kitchen.yaml", ["--duration-noise", "0.4", "--seed", "4"]
    world = f"{sys.executable} -m hrcplan world {kitchen} {' '.join(noise)}"
    ran = subprocess.run([*HRCPLAN, "run", str(kitchen), "--seed", "4", "--dispatch", dispatch,
                          "--world", world, "--out", str(tmp_path / "run")],
                         capture_output=True, timeout=120, cwd=ROOT)
    assert ran.returncode == 0, ran.stderr.decode()
    simulated = subprocess.run([*HRCPLAN, "simulate", str(kitchen), *noise, "--dispatch",
                                dispatch, "--out", str(tmp_path / "sim")],
                               capture_output=True, timeout=120, cwd=ROOT)
    assert simulated.returncode == 0, simulated.stderr.decode()
    live = json.loads((tmp_path / "run" / "run.json").read_text())
    assert _masked(live) == _masked(json.loads((tmp_path / "sim" / "run.json").read_text()))
    assert live["failed"] == (0 if dispatch == "links" else 1)


def _timeline_file(path: Path, events: tuple[Event, ...]) -> Path:
    lines = ["events:"]
    for e in events:
        values = ", ".join(f"{c.component}: {c.value!r}" for c in e.changes)
        lines.append(f"  - {{at: {e.at!r}, agent: {e.agent}, {values}, drop: "
                     f"{str(e.drop).lower()}}}")
    path.write_text("\n".join(lines) + "\n")
    return path


class _ThreadWorld:
    """What ``hrcplan world SCENARIO --timeline TIMELINE --seed SEED`` does, served in a
    thread over pipes: ``stdin``, ``stdout`` and ``wait`` as the world's process has them."""

    def __init__(self, path: Path, timeline: Path, seed: int) -> None:
        scenario = load_scenario(path)
        source, stdin = os.pipe()
        stdout, sink = os.pipe()
        self.stdin = os.fdopen(stdin, "wb", buffering=0)
        self.stdout = os.fdopen(stdout, "rb", buffering=0)
        self.failed: list[str] = []  # what the world could not use, or why it stopped
        events = load_timeline(timeline, scenario, load_domain(scenario.domain_dir).actions)
        world = SimulatedWorld(scenario, events, seed)
        self.thread = threading.Thread(target=self._serve, args=(world, source, sink),
                                       daemon=True)
        self.thread.start()

    def _serve(self, world: SimulatedWorld, source: int, sink: int) -> None:
        try:
            serve(world, source, sink, self.failed.append)
        except WorldError as e:
            self.failed.append(str(e))
        finally:
            os.close(source)
            os.close(sink)

    def wait(self, timeout: float) -> int:
        """0 once the world has ended having used every line, as the process would exit."""
        self.thread.join(timeout)
        assert not self.thread.is_alive() and not self.failed, self.failed
        return 0


PROCESS_DRAWS = 1
"""Draws of each Table I case whose world is ``hrcplan world`` as its own process: the
process start-ups were most of the test's time. The other draws' world is the same world
in a thread, over pipes as well."""


def test_twenty_table1_runs_of_each_case_are_the_same_through_the_protocol(
        tmp_path: Path) -> None:
    scenario = load_scenario(PAPER)
    specs = table1_specs(PAPER, 20, 1, "kairos", 30.0)
    assert len(specs) == 80
    cache = PlanCache(tmp_path / "cache")  # each problem is planned once, for both runs
    assert sum(int(spec.key[-4:]) < PROCESS_DRAWS for spec in specs) == 4 * PROCESS_DRAWS

    def start(i: int) -> subprocess.Popen[bytes] | _ThreadWorld:
        timeline = _timeline_file(tmp_path / f"timeline-{i}.yaml", specs[i].events)
        if int(specs[i].key[-4:]) >= PROCESS_DRAWS:
            return _ThreadWorld(PAPER, timeline, specs[i].seed)
        return subprocess.Popen([*HRCPLAN, "world", str(PAPER), "--timeline", str(timeline),
                                 "--seed", str(specs[i].seed)], stdin=subprocess.PIPE,
                                stdout=subprocess.PIPE, cwd=ROOT)

    # A few worlds start ahead: their start-up overlaps the runs before them.
    ahead = deque(start(i) for i in range(min(4, len(specs))))
    for i, spec in enumerate(specs):
        world = ahead.popleft()
        if i + len(ahead) + 1 < len(specs):
            ahead.append(start(i + len(ahead) + 1))
        settings = Settings(sensing=sensing_of(spec.model, spec.sensing),
                            max_replans=spec.max_replans, seed=spec.seed)
        kairos = planner_named("kairos", Options(timeout_s=spec.timeout_s,
                                                 seed=spec.planner_seed), cache=cache)
        expected = simulate(scenario, Timeline(spec.events), kairos, settings)
        assert world.stdin is not None and world.stdout is not None
        controller = Controller(scenario, kairos, settings)
        drive(controller, RemoteWorld(world.stdout.fileno(), world.stdin.fileno()))
        world.stdin.close()
        assert world.wait(LIMIT_S) == 0
        world.stdout.close()
        assert _masked(run_json(controller.result())) == _masked(run_json(expected)), spec.key


# -- protocol faults: an error line for each, nothing changed, bounded exits ----------------


BAD_LINES: list[tuple[bytes, str]] = [
    (b"not json", "Invalid JSON"),
    (b"[1, 2]", "expected a JSON object"),
    (b'{"type": "teleport"}', "does not match any of the expected tags"),
    (b'{"id": "p0-0"}', "no 'type' field"),
    (b'{"type": "done", "id": "p0-1", "outcome": "maybe", "time": 1}', "done.outcome"),
    (b'{"type": "done", "id": "p0-1", "outcome": "succeeded", "time": "5"}',
     "done.time: Input should be a valid number"),
    (b'{"type": "done", "id": "p0-1", "outcome": "succeeded", "time": NaN}', "finite"),
    (b'{"type": "done", "id": "p0-1", "outcome": "succeeded", "time": 1e999}', "finite"),
    (b'{"type": "done", "id": "p0-1", "outcome": "succeeded", "time": -1}',
     "greater than or equal to 0"),
    (b'{"type": "done", "id": "p0-1", "outcome": "succeeded", "time": 1, "colour": "red"}',
     "done.colour: Extra inputs are not permitted"),
    (b'\xff\xfe{"type": "stop"}', "Invalid JSON"),
    (b'{"type": "stop"' + b" " * (1 << 21) + b"}", "longer than"),
    (b'{"type": "done", "id": "nope", "outcome": "succeeded", "time": 1}',
     "action 'nope' is not running: no action has this id"),
    (b'{"type": "done", "id": "p0-3", "outcome": "succeeded", "time": 1}',
     "action 'p0-3' is not running"),
    (b'{"type": "done", "id": "p0-1", "outcome": "succeeded"}', "done: no 'time'"),
    (b'{"type": "state", "agent": "alien", "time": 1, "motivation": 3}',
     "unknown agent 'alien'; known: robot, human"),
    (b'{"type": "state", "agent": "human", "time": 1, "capacity": {"wp9": 3}}',
     "state.capacity.wp9: unknown location"),
    (b'{"type": "state", "agent": "human", "time": 1, "knowledge": 11}',
     "state.knowledge: 11 is outside [0, 10]"),
    (b'{"type": "state", "agent": "human", "time": 1}', "give at least one of"),
    (b'{"type": "facts", "time": 1, "add": [["flying", "blue"]]}',
     "facts.add[0]: (flying blue) is not a fact of domain"),
    (b'{"type": "facts", "time": 1, "delete": [["at", "pink", "wp1"]]}',
     "facts.delete[0]: 'pink' is not an agent, location or object"),
    (b'{"type": "facts", "time": 1, "add": [[]]}', "at least 1 item"),
]


def test_bad_lines_get_an_error_line_each_and_change_nothing(session: Start) -> None:
    run = session(PAPER)
    world = PerfectWorld(run)
    run.send(b'\xef\xbb\xbf{"type": "advance", "time": 0}\r')  # a BOM, a CRLF: fine
    got = world.commands()
    for line, expected in BAD_LINES:
        run.send(line)
        error = run.read()
        assert error["type"] == "error" and error["line"] == run.lines, (line[:60], error)
        assert expected in error["error"], (line[:60], error)
    run.send(b"   ")  # a blank line is skipped, not an error
    now, _ = world.step(got[-1]["until"])  # t=10: the human's grasp ends
    got = world.advance(now)
    run.send({"type": "done", "id": "p0-1", "outcome": "succeeded", "time": 5})
    backwards = run.read()
    assert backwards["type"] == "error" and "times must not go backwards" in backwards["error"]
    end = _run_to_end(world, got)
    # The nominal run, as if none of those lines had come.
    assert end == {"type": "end", "time": 120.0, "success": True, "why": "goal reached",
                   "replans": 0, "executed": 7, "failed": 0,
                   "assigned": {"robot": 4, "human": 3}, "succeeded": {"robot": 4, "human": 3}}
    assert [m["reason"] for m in run.seen if m["type"] == "plan"] == ["initial"]
    code, err = run.finish()
    assert code == 0 and err.count("not used") == len(BAD_LINES) + 1


def test_a_world_that_closes_mid_run_ends_it_as_a_failure(session: Start) -> None:
    run = session(PAPER)
    PerfectWorld(run).advance(0.0)
    began = time.monotonic()
    assert run.process.stdin is not None
    run.process.stdin.close()
    cancel, end = run.read_until("end")
    assert cancel["type"] == "cancel" and set(cancel["ids"]) >= {"p0-0", "p0-1"}
    assert end["success"] is False and "the world closed its end" in end["why"]
    code, err = run.finish()
    assert code == WorldError.exit_code and "error: the world closed its end" in err
    assert time.monotonic() - began < 5


def test_a_world_that_never_answers_wall_clock_overdue_actions_fail(session: Start) -> None:
    began = time.monotonic()
    run = session(PAPER, "--clock", "wall", "--time-scale", "100", "--max-replans",
                           "0")
    got = run.read_until("end")
    assert "waiting" not in {m["type"] for m in got}  # the wall clock has its own timers
    dispatched = [m["id"] for m in got if m["type"] == "dispatch"]
    overdue = [m for m in got if m["type"] == "cancel" and "overdue" in m["why"]]
    assert sorted(dispatched) == ["p0-0", "p0-1"]
    assert sorted(i for m in overdue for i in m["ids"]) == ["p0-0", "p0-1"]
    # The grasp (10) is overdue at 15 and the move (50) at 75 (half its duration late).
    deadlines = {m["ids"][0]: m["time"] for m in overdue}
    assert deadlines["p0-0"] >= 15 and deadlines["p0-1"] >= 75
    end = got[-1]
    assert end["success"] is False and "replan limit reached" in end["why"]
    assert end["executed"] == 2 and end["failed"] == 2
    assert run.finish()[0] == 0
    assert time.monotonic() - began < 10


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupt_ends_the_run_with_an_end_line(session: Start, signum: int) -> None:
    run = session(PAPER)
    PerfectWorld(run).advance(0.0)
    run.process.send_signal(signum)
    got = run.read_until("end")
    assert got[-1]["success"] is False and got[-1]["why"] == "interrupted"
    code, err = run.finish()
    assert code == 130 and "interrupted" in err


def test_stop_ends_the_run(session: Start) -> None:
    run = session(PAPER)
    PerfectWorld(run).advance(0.0)
    run.send({"type": "stop", "why": "the operator pressed stop"})
    end = run.read_until("end")[-1]
    assert end["success"] is False
    assert end["why"] == "stopped by the world: the operator pressed stop"
    assert run.finish()[0] == 0


def test_advance_on_the_wall_clock_is_an_error(session: Start) -> None:
    run = session(PAPER, "--clock", "wall", "--time-scale", "1")
    run.read_until("dispatch")
    run.send({"type": "advance", "time": 5})
    error = next(m for m in run.read_until("error") if m["type"] == "error")
    assert error["line"] == 1 and "advance is for --clock virtual" in error["error"]
    run.send({"type": "stop"})
    assert run.read_until("end")[-1]["success"] is False
    assert run.finish()[0] == 0


@pytest.mark.parametrize(("world", "expected"), [
    ("no-such-world-binary --x", "--world: cannot start 'no-such-world-binary'"),
    ("'unclosed", "--world: \"'unclosed\": No closing quotation"),
    (f"{sys.executable} -c 'import sys; sys.exit(3)'", "the world closed its end after 0 lines"),
])
def test_a_world_command_that_fails(world: str, expected: str) -> None:
    began = time.monotonic()
    ran = subprocess.run([*HRCPLAN, "run", str(PAPER), "--world", world], capture_output=True,
                         timeout=LIMIT_S, cwd=ROOT)
    err = ran.stderr.decode()
    assert ran.returncode == WorldError.exit_code and expected in err and "Traceback" not in err
    assert time.monotonic() - began < 10


def test_the_simulated_world_without_its_controller_exits_cleanly() -> None:
    world = subprocess.Popen([*HRCPLAN, "world", str(PAPER)], stdin=subprocess.PIPE,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=ROOT)
    out, err = world.communicate(b'garbage\n{"type": "waiting", "time": 0, "until": null}\n'
                                 b'{"type": "end", "time": 0, "success": false, "why": "x", '
                                 b'"replans": 0, "executed": 0, "failed": 0, "assigned": {}, '
                                 b'"succeeded": {}}\n', timeout=LIMIT_S)
    assert world.returncode == 0 and b"controller line 1: Invalid JSON" in err
    assert json.loads(out.splitlines()[0]) == {"type": "advance", "time": 0.0}
    closed = subprocess.run([*HRCPLAN, "world", str(PAPER)], input=b"", capture_output=True,
                            timeout=LIMIT_S, cwd=ROOT)
    assert closed.returncode == WorldError.exit_code
    assert b"the controller closed its end" in closed.stderr
    assert b"Traceback" not in closed.stderr


def test_the_bridge_example_runs_the_paper_example_on_the_wall_clock(tmp_path: Path) -> None:
    bridge = f"{sys.executable} {ROOT / 'examples' / 'bridge_world.py'} --time-scale 20 --yes"
    ran = subprocess.run([*HRCPLAN, "run", str(PAPER), "--clock", "wall", "--time-scale", "20",
                          "--world", bridge, "--out", str(tmp_path)], capture_output=True,
                         timeout=120, cwd=ROOT)
    assert ran.returncode == 0, ran.stderr.decode()
    lines = [json.loads(line) for line in ran.stdout.decode().splitlines()]
    assert lines[-1]["type"] == "end" and lines[-1]["success"] is True
    assert (lines[-1]["replans"], lines[-1]["executed"], lines[-1]["failed"]) == (0, 7, 0)
    run = json.loads((tmp_path / "run.json").read_text())
    # Actions take their time on the wall clock: the nominal plan's 120, and a little more.
    assert 120 <= run["makespan"] < 120 + 5 * 10
    assert all(a["outcome"] == "succeeded" for a in run["actions"])


def test_a_world_that_never_reads_counts_as_gone() -> None:
    reader, writer = os.pipe()
    source, unused = os.pipe()
    world = RemoteWorld(source, writer, write_wait_s=0.2)
    began = time.monotonic()
    with pytest.raises(WorldError, match=r"left its input unread for 0\.2 s"):
        for _ in range(10_000):  # far more than a pipe holds
            world.send(Error(line=1, error="x" * 100))
    assert time.monotonic() - began < 5
    for fd in (reader, writer, source, unused):
        os.close(fd)


def test_a_planner_that_stops_the_program_still_ends_the_run(session: Start) -> None:
    run = session(PAPER, "--planner-cmd", "no-such-planner DOMAIN PROBLEM")
    run.send({"type": "advance", "time": 0})
    end = run.read_until("end")[-1]
    assert end["success"] is False and "no-such-planner" in end["why"]
    code, err = run.finish()
    assert code == 4 and "error:" in err


def test_a_world_that_will_not_exit_is_stopped() -> None:
    began = time.monotonic()
    stubborn = f"{sys.executable} -c 'import time; time.sleep(60)'"  # and never reads
    ran = subprocess.run([*HRCPLAN, "run", str(PAPER), "--clock", "wall", "--time-scale",
                          "100", "--max-replans", "0", "--world", stubborn],
                         capture_output=True, timeout=LIMIT_S, cwd=ROOT)
    assert ran.returncode == 0, ran.stderr.decode()
    assert json.loads(ran.stdout.splitlines()[-1])["type"] == "end"
    # The run takes about a second; then the world has 5 s to exit before SIGTERM.
    assert time.monotonic() - began < 15


def test_without_the_model_a_reported_state_is_recorded_not_sensed(session: Start,
                                                                    tmp_path: Path) -> None:
    run = session(PAPER, "--no-model", "--out", tmp_path)
    world = PerfectWorld(run)
    world.advance(0.0)
    run.send({"type": "state", "agent": "human", "time": 0, "capacity": {"wp5": 10}})
    end = _run_to_end(world, world.advance(0.0))
    assert end["success"] is True and end["replans"] == 0  # the world never failed it
    assert "cancel" not in {m["type"] for m in run.seen}
    assert run.finish()[0] == 0
    (change,) = json.loads((tmp_path / "run.json").read_text())["state_changes"]
    assert change == {"time": 0.0, "event": "human: capacity at wp5 = 10", "sensed": False,
                      "replan": False}


def test_on_the_wall_clock_a_plan_starts_when_it_is_ready(session: Start) -> None:
    kairos = Path(sys.executable).parent / "kairos"
    slow = f"sh -c 'sleep 0.5; exec {kairos} \"$0\" \"$1\" --format popf' DOMAIN PROBLEM"
    run = session(PAPER, "--clock", "wall", "--time-scale", "100", "--planner-cmd", slow)
    plan, dispatch = run.read_until("dispatch")
    # Half a second of planning is 50 time units at this scale.
    assert plan["type"] == "plan" and plan["time"] >= 50
    assert min(a["start"] for a in plan["actions"]) == plan["time"] == dispatch["time"]
    run.send({"type": "stop"})
    assert run.read_until("end")[-1]["why"] == "stopped by the world"
    assert run.finish()[0] == 0


# -- sensing over the protocol ---------------------------------------------------------


def test_run_noisy_with_the_sensing_world_is_simulate_noisy(tmp_path: Path) -> None:
    """The world's sensor reads the state; the controller filters what it reports."""
    world = (f"{sys.executable} -m hrcplan world {PAPER} --timeline {DISTRACTED} --seed 3 "
             "--sensor --sensor-sigma 1 --sensor-delay 5 --sensor-drop 0.1")
    ran = subprocess.run([*HRCPLAN, "run", str(PAPER), "--sensing", "noisy", "--seed", "3",
                          "--world", world, "--out", str(tmp_path / "run")],
                         capture_output=True, timeout=120, cwd=ROOT)
    assert ran.returncode == 0, ran.stderr.decode()
    simulated = subprocess.run([*HRCPLAN, "simulate", str(PAPER), "--timeline", str(DISTRACTED),
                                "--seed", "3", "--sensing", "noisy", "--out",
                                str(tmp_path / "sim")], capture_output=True, timeout=120, cwd=ROOT)
    assert simulated.returncode == 0, simulated.stderr.decode()
    live = json.loads((tmp_path / "run" / "run.json").read_text())
    assert _masked(live) == _masked(json.loads((tmp_path / "sim" / "run.json").read_text()))
    assert live["sensing"] == "noisy" and live["success"]
    assert live["plans"][1]["belief"].startswith("human: knowledge")


def test_run_estimated_takes_reported_states_as_observations(session: Start) -> None:
    """In run a state message is an observation: the estimator believes capacity 10 at wp5."""
    run = session(PAPER, "--sensing", "estimated")
    world = PerfectWorld(run)
    got = world.advance(0.0)
    now = _until_the_humans_grasp(world, got)
    run.send({"type": "state", "agent": "human", "time": now, "capacity": {"wp5": 10}})
    dispatched_before = len(world.dispatched)
    end = _run_to_end(world, world.advance(now))
    plans = [m for m in run.seen if m["type"] == "plan"]
    assert [p["reason"] for p in plans] == ["initial", "state-change"]
    after = world.dispatched[dispatched_before:]
    assert not [a for a in after if a["agent"] == "human" and "wp5" in a["args"]]
    assert end["success"] is True and end["failed"] == 0
    code, err = run.finish()
    assert code == 0, err


# -- a stop ends the run at the clock's time -------------------------------------------


class _SetClock(WallClock):
    """A wall clock that reads what the test sets: time passes only when it says so."""

    now = 0.0

    def __call__(self) -> float:
        return self.now


class _Stopping:
    """A world that says nothing while the clock runs to ``at``, then stops the run (or is
    interrupted, as by Ctrl-C)."""

    def __init__(self, clock: _SetClock, at: float, interrupt: bool) -> None:
        self.clock, self.at, self.interrupt = clock, at, interrupt
        self.got: list[Command] = []

    def receive(self, timeout: float | None) -> Stop | None:
        self.clock.now = self.at
        if self.interrupt:
            raise KeyboardInterrupt
        return Stop(why="the operator pressed stop")

    def send(self, command: Command) -> None:
        self.got.append(command)

    def reject(self, why: str) -> None:
        raise AssertionError(why)


@pytest.mark.parametrize("interrupt", [False, True])
def test_on_the_wall_clock_a_stop_ends_the_run_when_it_came(interrupt: bool) -> None:
    """Not at the controller's last event (the plan at 0): the run lasted until 30."""
    clock = _SetClock()
    controller = Controller(load_scenario(PAPER), planner_named("kairos", Options()),
                            Settings(), clock=clock)
    world = _Stopping(clock, 30.0, interrupt)
    if interrupt:
        with pytest.raises(KeyboardInterrupt):
            drive(controller, world, clock)
    else:
        drive(controller, world, clock)
    end = world.got[-1]
    assert isinstance(end, End) and end.time == 30.0 == controller.result().makespan
    assert end.why == ("interrupted" if interrupt else
                       "stopped by the world: the operator pressed stop")
    cancel = next(c for c in world.got if isinstance(c, Cancel))
    assert cancel.time == 30.0 and cancel.ids
