"""A console session kept so that it cannot be lost: a numbered folder, a journal, run.json.

``hrcplan serve --out DIR`` keeps each session in a folder of its own, numbered
inside DIR (``session-001/``, ``session-002/``, ...): a folder once used is never
written into again. Its ``events.jsonl`` (the journal) is written as the run
happens, one JSON object a line, each flushed as it is written, so a server that
is killed keeps everything up to its last line:

- first a ``session`` line (``Header``): the study's metadata (participant,
  condition), the scenario file and its fingerprint, the controller's settings,
  the planner, the clock's scale;
- then one line per message the controller used (``done``, ``state``, ``facts``,
  ``stop``, and ``advance``: a moment its own clock made it act), per message it
  sent (``plan``, ``dispatch``, ``cancel``, ``forecast``, ``end``), per planner
  answer (``planned``), and the operator's ``start``, ``pause``, ``resume``; each
  with the wall-clock time it was written (``wall``) and who sent it (``source``).

run.json and log.csv (hrcplan.sessionlog) are written at the end. A session whose
server died before it has none: the next ``hrcplan serve --out DIR`` rebuilds them
(``rebuild``) by replaying the journal through the controller, with the journaled
planner answers in place of the planner, and checks that the controller says again
exactly what it said.

A journal that cannot be written (the disk full, the folder removed) does not end
the run: it says so once (``Journal.broken``) and writes no more; the session keeps
every entry in memory too, and at the end writes the journal again, whole, with
run.json and log.csv (making the folder again if it was removed).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any

from pydantic import BaseModel, ConfigDict, ValidationError

from hrcplan.clock import DispatchMode, WallClock
from hrcplan.controller import Controller, Run, Settings
from hrcplan.errors import HrcplanError, OutputError
from hrcplan.files import write_whole
from hrcplan.messages import Advance, Command, Event, Stop, Waiting, dump, parse_event
from hrcplan.pipeline import Found, Planner, PlanRequest, PlanResult, PlanStatus
from hrcplan.plan import Plan, PlanAction
from hrcplan.report import dumps, run_json
from hrcplan.sensing import Sensing
from hrcplan.sessionlog import LOG, log_csv, wall_clock
from hrcplan.validate import Validation

JOURNAL = "events.jsonl"
RUN = "run.json"
PREFIX = "session-"
COMMANDS = frozenset({"plan", "dispatch", "cancel", "forecast", "end"})
"""The controller's messages a journal holds (``waiting`` is the driver's, ``error``
goes to one tab and changes nothing)."""
INPUTS = frozenset({"done", "state", "facts", "stop", "advance", "replan"})


class SessionError(OutputError):
    """A session folder cannot be made, or a journal cannot be read back."""


class Header(BaseModel):
    """The journal's first line: what the session is, and what it needs to be rebuilt."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    type: str = "session"
    version: int = 1
    participant: str | None = None
    condition: str | None = None
    scenario: str
    scenario_file: str
    state_file: str | None = None
    fingerprint: str
    """sha256 of the scenario file's bytes, then the state file's (if any)."""
    planner: str
    sensing: Sensing
    dispatch: DispatchMode
    seed: int
    max_replans: int
    time_scale: float
    robot: str
    opened: str
    """When the server opened the session: wall clock, ISO 8601 with its offset."""


def fingerprint(scenario_file: Path, state_file: Path | None) -> str:
    digest = hashlib.sha256(scenario_file.read_bytes())
    if state_file is not None:
        digest.update(state_file.read_bytes())
    return digest.hexdigest()


def numbered(out: Path) -> Path:
    """A new session folder inside ``out`` (made, with ``out`` if need be): the next number
    after the highest there. Made with mkdir, so two servers never share one."""
    if out.exists() and not out.is_dir():
        raise SessionError(f"--out {out}: is a file, not a directory; give a directory (its "
                           "sessions are kept in numbered folders inside it)")
    try:
        out.mkdir(parents=True, exist_ok=True)
        taken = [int(p.name[len(PREFIX):]) for p in out.iterdir()
                 if p.name.startswith(PREFIX) and p.name[len(PREFIX):].isdigit()]
        n = max(taken, default=0) + 1
        while True:
            folder = out / f"{PREFIX}{n:03d}"
            try:
                folder.mkdir()
                return folder
            except FileExistsError:
                n += 1
    except OSError as e:
        raise SessionError(f"--out {out}: cannot make a session folder there "
                           f"({e.strerror or e}); give a directory you can write") from None


def unfinished(out: Path) -> list[Path]:
    """The session folders in ``out`` whose server stopped before writing run.json."""
    if not out.is_dir():
        return []
    return sorted(p for p in out.iterdir() if p.name.startswith(PREFIX)
                  and (p / JOURNAL).is_file() and not (p / RUN).exists())


class OperatorClock(WallClock):
    """The console's wall clock: planning takes its time, and no action is ever overdue;
    the operator can pause it (a break), and it then stands still until resumed.

    The operator reports the humans' outcomes, however late; a robot bridge that
    goes away leaves its action running until it is back or the run is stopped.
    """

    def __init__(self, scale: float = 1.0) -> None:
        super().__init__(scale)
        self.lock = threading.Lock()  # read by the controller, paused by the server
        self.paused_at: float | None = None  # time.monotonic() of the pause

    def __call__(self) -> float:
        with self.lock:
            wall = time.monotonic()
            if self.began is None:
                self.began = wall
            return ((self.paused_at or wall) - self.began) * self.scale

    @property
    def paused(self) -> bool:
        return self.paused_at is not None

    def pause(self) -> None:
        self()
        with self.lock:
            if self.paused_at is None:
                self.paused_at = time.monotonic()

    def resume(self) -> None:
        with self.lock:
            if self.began is not None and self.paused_at is not None:
                self.began += time.monotonic() - self.paused_at
            self.paused_at = None

    def least_margin(self, units: float, seconds: float) -> float:
        return math.inf


class Journal:
    """``events.jsonl``, appended to from any thread, each line flushed as written.

    A line that cannot be written (``failure`` then says why) ends the writing: ``broken``
    is told once, from the thread that wrote; the run goes on."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.lock = threading.Lock()
        self.failure: str | None = None
        self.broken: Callable[[str], None] = lambda why: None
        try:
            self.file: IO[str] | None = path.open("a", encoding="utf-8")
        except OSError as e:
            raise SessionError(f"{path}: cannot write the session's journal "
                               f"({e.strerror or e})") from None

    def write(self, entry: dict[str, Any]) -> None:
        line = json.dumps(entry, ensure_ascii=False, allow_nan=False) + "\n"
        with self.lock:
            if self.file is None:
                return
            try:
                # Removed with its folder, the file would take every line and keep none.
                if os.fstat(self.file.fileno()).st_nlink == 0:
                    raise OSError(f"{self.path.name} was removed (its folder too?)")
                self.file.write(line)
                self.file.flush()  # a killed server keeps every line written so far
                return
            except OSError as e:
                self.failure = (f"{self.path}: cannot write the session's journal "
                                f"({e.strerror or e}); the run goes on, kept in memory, and "
                                "its journal, run.json and log.csv are written again at the "
                                "end")
                with contextlib.suppress(OSError):
                    self.file.close()
                self.file = None
        self.broken(self.failure)

    def close(self) -> None:
        with self.lock:
            if self.file is not None:
                self.file.close()
                self.file = None


class Log:
    """What a run said and was told, as it happened (the journal's entries), in memory."""

    def __init__(self) -> None:
        self.entries: list[dict[str, Any]] = []
        self.started: str | None = None
        """When the run started: wall clock, ISO 8601 (None: not yet)."""

    def record(self, source: str, message: dict[str, Any], **extra: Any) -> float:
        """One entry: ``message`` as ``source`` sent it, now; its wall-clock time."""
        wall = round(time.time(), 3)
        entry = {"wall": wall, "source": source, "message": message, **extra}
        self.entries.append(entry)
        self.write(entry)
        return wall

    def start(self, source: str) -> None:
        """The run starts now, as ``source`` said."""
        self.started = wall_clock(self.record(source, {"type": "start"}))

    def write(self, entry: dict[str, Any]) -> None:
        """Keep ``entry`` beyond memory (a session: in its journal)."""

    def csv(self) -> str:
        """The entries so far as log.csv (hrcplan.sessionlog)."""
        return log_csv(list(self.entries))


class Session(Log):
    """One session folder: its journal as the run happens, run.json and log.csv at its end."""

    def __init__(self, folder: Path, header: Header) -> None:
        super().__init__()
        self.folder, self.header = folder, header
        self.journal = Journal(folder / JOURNAL)
        self.journal.write(header.model_dump(mode="json"))

    def write(self, entry: dict[str, Any]) -> None:
        self.journal.write(entry)

    def meta(self) -> dict[str, object]:
        """What run.json says of the session (``session``)."""
        return meta(self.header, self.started, rebuilt=False)

    def finish(self, run: Run | None) -> str:
        """Close the journal and write run.json whole; what became of the session, in words.

        ``run`` None: the run did not end. Never started, the folder (its header only)
        is removed; started, the journal stays for the next server to rebuild run.json.
        """
        self.journal.close()
        if run is None and self.started is None:
            with contextlib.suppress(OSError):  # a planner's files, or the user's: kept
                (self.folder / JOURNAL).unlink(missing_ok=True)
                self.folder.rmdir()
            return f"no run was started: nothing kept in {self.folder}"
        try:
            if self.journal.failure is not None:  # written again whole, from memory
                lines = [self.header.model_dump(mode="json"), *self.entries]
                write_whole(self.folder / JOURNAL, "".join(
                    json.dumps(e, ensure_ascii=False, allow_nan=False) + "\n" for e in lines))
            if run is None:
                return (f"the run did not end: {self.folder / JOURNAL} is kept; the next "
                        f"hrcplan serve --out {self.folder.parent} rebuilds {RUN} from it")
            write_whole(self.folder / RUN,
                        dumps({**run_json(run), "session": self.meta()}) + "\n")
            write_whole(self.folder / LOG, self.csv())
        except (OutputError, OSError) as e:
            return f"the session could not be kept: {e}"
        return f"the session is kept in {self.folder}"


def meta(header: Header, started: str | None, rebuilt: bool) -> dict[str, object]:
    return {"participant": header.participant, "condition": header.condition,
            "started": started, "opened": header.opened, "time_scale": header.time_scale,
            "sensing": header.sensing.value, "dispatch": header.dispatch.value,
            "planner": header.planner, "robot": header.robot, "scenario": header.scenario,
            "scenario_file": header.scenario_file, "rebuilt": rebuilt}


class Journaled(Controller):
    """The controller, telling ``used`` of each event it used (not rejected), with the
    time it had before it and the commands it answered."""

    used: Callable[[Event, float, list[Command]], None] | None = None

    def handle(self, event: Event) -> list[Command]:
        before = self.time
        out = super().handle(event)
        if self.used is not None:
            self.used(event, before, out)
        return out


class Recorded:
    """A planner whose every answer goes into the session's journal (``planned``): the
    plan as the planner gave it (from its own time 0), its cost and time, or its error."""

    def __init__(self, planner: Planner, session: Session) -> None:
        self.planner, self.session = planner, session

    @property
    def name(self) -> str:
        return self.planner.name

    def key(self, request: PlanRequest) -> tuple[object, ...]:
        return self.planner.key(request)

    def solve(self, request: PlanRequest) -> PlanResult:
        result = self.planner.solve(request)
        answer: dict[str, Any] = {"type": "planned", "status": result.status.value,
                                  "planner_time_s": result.planner_time_s}
        if result.found is not None:
            answer["cost"] = result.cost
            answer["actions"] = [[a.start, a.duration, a.name, list(a.args)]
                                 for a in result.plan.actions]
        else:
            answer["error"] = str(result.error)
        self.session.record("planner", answer)
        return result


# -- reading a journal back ------------------------------------------------------------------


def entries(path: Path) -> Iterator[tuple[int, dict[str, Any]]]:
    """The journal's lines, numbered from 1; a last line cut short (the server killed
    as it wrote it) is left out."""
    try:
        lines = path.read_text(encoding="utf-8").split("\n")
    except (OSError, UnicodeDecodeError) as e:
        raise SessionError(f"{path}: cannot read the journal ({e})") from None
    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            entry = json.loads(line)
        except json.JSONDecodeError:
            if n == len(lines):  # no newline after it: cut short
                return
            raise SessionError(f"{path}, line {n}: not JSON; the journal is damaged "
                               "there") from None
        if not isinstance(entry, dict):
            raise SessionError(f"{path}, line {n}: not a JSON object")
        yield n, entry


class _Replayed:
    """The journal's planner answers, in order, as a planner."""

    def __init__(self, name: str, answers: deque[dict[str, Any]]) -> None:
        self._name, self.answers = name, answers

    @property
    def name(self) -> str:
        return self._name

    def key(self, request: PlanRequest) -> tuple[object, ...]:
        return (self._name, len(self.answers))

    def solve(self, request: PlanRequest) -> PlanResult:
        if not self.answers:
            raise SessionError("the journal has no planner answer for a plan the controller "
                               "asks for")
        answer = self.answers.popleft()
        status = PlanStatus(answer["status"])
        if status is not PlanStatus.SOLVED:
            return PlanResult(status, self._name, "", answer["planner_time_s"],
                              error=HrcplanError(answer["error"]))
        actions = tuple(PlanAction(s, d, name, tuple(args))
                        for s, d, name, args in answer["actions"])
        found = Found(Plan(actions), Validation(answer["cost"], ""))
        return PlanResult(status, self._name, "", answer["planner_time_s"], found=found)


class _ReplayClock(OperatorClock):
    """The clock of a replayed run: each plan is ready when the journal says it was."""

    def __init__(self, scale: float, plan_times: list[float]) -> None:
        super().__init__(scale)
        self.plan_times = plan_times
        self.controller: Controller | None = None

    def __call__(self) -> float:
        assert self.controller is not None
        made = len(self.controller.plans)
        return self.plan_times[made] if made < len(self.plan_times) else self.controller.time


def session_header(journal: Path, lines: list[tuple[int, dict[str, Any]]]) -> Header:
    """The journal's first line (``lines``: the journal's, numbered)."""
    if not lines:
        raise SessionError(f"{journal}: empty: nothing to rebuild")
    try:
        return Header.model_validate(lines[0][1])
    except ValidationError as e:
        first = e.errors(include_input=False)[0]
        where = ".".join(str(p) for p in first["loc"])
        raise SessionError(f"{journal}, line {lines[0][0]}: not a session header "
                           f"({where}: {first['msg']})") from None


def _replaying(header: Header, lines: list[tuple[int, dict[str, Any]]], journal: Path
               ) -> Controller:
    """A controller set up as the journal's was, its planner the journal's answers."""
    from hrcplan.scenario import load_scenario

    scenario_file = Path(header.scenario_file)
    state_file = None if header.state_file is None else Path(header.state_file)
    try:
        same = fingerprint(scenario_file, state_file) == header.fingerprint
    except OSError as e:
        raise SessionError(f"{journal}: cannot read the session's scenario ({e}); put "
                           f"{scenario_file} back to rebuild run.json") from None
    if not same:
        raise SessionError(f"{journal}: {scenario_file} (or its state file) changed since the "
                           "session; restore it as it was to rebuild run.json")
    messages = [entry.get("message") for _, entry in lines]
    answers = deque(m for m in messages if isinstance(m, dict) and m.get("type") == "planned")
    times = [float(m["time"]) for m in messages if isinstance(m, dict) and m.get("type") == "plan"]
    clock = _ReplayClock(header.time_scale, times)
    settings = Settings(sensing=header.sensing, max_replans=header.max_replans,
                        seed=header.seed, dispatch=header.dispatch)
    controller = Controller(load_scenario(scenario_file, state_file),
                            _Replayed(header.planner, answers), settings, clock=clock)
    clock.controller = controller
    return controller


def rebuild(folder: Path) -> Path:
    """Write ``folder``'s run.json and log.csv from its journal; SessionError if the journal
    cannot be read, or the controller, replaying it, says something else than it says."""
    journal = folder / JOURNAL
    lines = list(entries(journal))
    header = session_header(journal, lines)
    try:
        controller = _replaying(header, lines[1:], journal)
        _replay(controller, lines[1:], journal)
    except (KeyError, TypeError, ValueError) as e:
        raise SessionError(f"{journal}: cannot replay it ({e!r})") from None
    if controller.end is None:
        controller.stop("stopped: the server stopped before the run ended (run.json rebuilt "
                        "from its journal)", [])
    started = next((wall_clock(float(entry["wall"])) for _, entry in lines[1:]
                    if entry.get("message", {}).get("type") == "start"), None)
    path = folder / RUN
    write_whole(path, dumps({**run_json(controller.result()),
                             "session": meta(header, started, rebuilt=True)}) + "\n")
    write_whole(folder / LOG, log_csv(entry for _, entry in lines[1:]))
    return path


def _replay(controller: Controller, lines: list[tuple[int, dict[str, Any]]],
            journal: Path) -> None:
    """Feed the controller what the journal says it used; check what it says back."""
    said: deque[str] = deque()  # what the replayed controller said, not yet matched

    def step(event: Event) -> None:
        out: list[Command] = []
        with contextlib.suppress(HrcplanError):  # the run ended on it: the journal's end follows
            out = controller.handle(event)
        said.extend(dump(c) for c in out if not isinstance(c, Waiting))

    for i, (n, entry) in enumerate(lines):
        message = entry.get("message")
        kind = message.get("type") if isinstance(message, dict) else None
        where = f"{journal}, line {n}"
        if kind in INPUTS:
            if said:
                raise SessionError(f"{where}: the replayed controller said {said[0]} before "
                                   "this, which the journal does not have")
            event = parse_event(json.dumps(message))
            before = float(entry.get("before", 0.0))
            if isinstance(event, Stop) and before > controller.time:
                step(Advance(time=before))
            step(event)
        elif kind in COMMANDS:
            if not said and kind in ("cancel", "end") and controller.end is None:
                # The run ended on an error (the planner gone), not on an event: its end
                # (after the cancel of what ran) says why.
                why = next((e["message"]["why"] for _, e in lines[i:]
                            if e.get("message", {}).get("type") == "end"), None)
                if why is not None:
                    out: list[Command] = []
                    controller.stop(why, out)
                    said.extend(dump(c) for c in out)
            if not said or json.loads(said[0]) != message:
                again = said[0] if said else "nothing"
                raise SessionError(f"{where}: the replayed controller says {again} where the "
                                   f"journal has {json.dumps(message)}: the scenario, its "
                                   "domain or hrcplan changed since the session")
            said.popleft()


def prepare(out: Path, note: Callable[[str], None]) -> Path:
    """A new session folder in ``out``, after rebuilding the run.json of any earlier session
    there whose server died (``note`` says what was rebuilt, or why not)."""
    for folder in unfinished(out):
        try:
            rebuild(folder)
            note(f"{folder}: its server stopped before writing {RUN}; rebuilt it from "
                 f"{JOURNAL}")
        except SessionError as e:
            note(f"{folder}: {RUN} not rebuilt: {e}")
    return numbered(out)


def header(scenario: Path, state: Path | None, name: str, planner: str, settings: Settings,
           time_scale: float, robot: str, study: tuple[str | None, str | None]) -> Header:
    """The header of a session of scenario file ``scenario`` (named ``name``); ``study``:
    the participant and the condition."""
    return Header(participant=study[0], condition=study[1], scenario=name,
                  scenario_file=str(scenario.resolve()),
                  state_file=None if state is None else str(state.resolve()),
                  fingerprint=fingerprint(scenario, state), planner=planner,
                  sensing=settings.sensing, dispatch=settings.dispatch, seed=settings.seed,
                  max_replans=settings.max_replans, time_scale=time_scale, robot=robot,
                  opened=wall_clock())
