"""Planners behind one small interface, and the one runner they share.

An adapter supplies only its command line and how to read its outcome; the
runner does the temporary directory, the subprocess, the time limit and the
parsing. ``PLANNERS`` feeds the ``--planner`` choices.
"""

from __future__ import annotations

import contextlib
import importlib.util
import math
import os
import re
import select
import selectors
import shlex
import shutil
import signal
import subprocess
import sys
import sysconfig
import tempfile
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from pathlib import Path

from hrcplan.domain import Domain
from hrcplan.errors import (
    InputError,
    PlannerCrashed,
    PlannerNotFound,
    PlannerRejected,
    PlannerTimeout,
    PlanParseError,
    Unsolvable,
)
from hrcplan.files import at_exit, write_whole
from hrcplan.plan import (
    POPF_HEADER,
    Plan,
    lpg_printed_plan,
    parse_lpg,
    parse_popf,
    parse_sequential,
    schedule,
)
from hrcplan.prctl import PR_SET_PDEATHSIG, adopting, available, prctl
from hrcplan.scenario import cut

LPG_UNSOLVABLE = re.compile(r"problem is unsolvable|goals of the planning problem can not be "
                            r"reached", re.IGNORECASE)
LPG_ACTIONS = re.compile(r"^Actions:\s*(\d+)", re.MULTILINE)
KAIROS_STATUS = re.compile(r"^kairos: ([a-z]+(?: [a-z]+)*)", re.MULTILINE)
ERROR_LINE = re.compile(r"\b(error|warning|fatal|exception)\b", re.IGNORECASE)
KAIROS_ERROR = re.compile(r"^\S*:\d+:\d+: error: .*$", re.MULTILINE)
GRACE_S = 5.0
"""How long past its own time limit a planner that has one may run before it is killed."""


@dataclass(frozen=True)
class Options:
    """How to run a planner.

    ``patience_s``: an anytime planner (Kairos) stops when no better plan has
    come for this long. Small problems (the paper's) are searched to the end
    in milliseconds, so their plans do not depend on it or on the machine;
    on larger ones an anytime search stops on time, and its plan can.
    """

    timeout_s: float = 30.0
    seed: int = 1
    patience_s: float = 1.0


def _printable(line: str, width: int) -> str:
    line = "".join(c if c.isprintable() or c == "\t" else "?" for c in line[:width * 4])
    return line if len(line) <= width else line[:width - 3] + "..."


@dataclass(frozen=True)
class Finished:
    """What a planner process left behind."""

    returncode: int | None  # None: killed at the time limit
    output: str
    workdir: Path
    wall_time_s: float

    def excerpt(self, lines: int = 8, width: int = 160) -> str:
        """What a person needs of the output: its first error or warning lines (the
        cause, which a long output would push out of its tail), then its last lines;
        each cut to ``width`` characters, characters a terminal would act on shown as '?'."""
        every = [_printable(line, width) for line in self.output.strip().splitlines()]
        flagged = [ln for ln in every if ERROR_LINE.search(ln)][:4]
        return "\n".join(flagged + [ln for ln in every[-lines:] if ln not in flagged]) \
            or "(no output)"


@dataclass(frozen=True)
class PlannerRun:
    """A plan and the planner run that produced it."""

    planner: str
    plan: Plan
    wall_time_s: float
    log: str
    stopped_at_limit: bool = False


class PlannerFlaked(PlannerCrashed):
    """A run that failed by chance, not because of the problem: worth repeating."""


class Adapter:
    """What a planner needs: its command line and how to read its outcome."""

    name: str
    classical = False  # plans on the domain's classical twin
    grace_s = 0.0  # GRACE_S for planners that stop at their own time limit (0: none)
    attempts = 1  # runs to try when a run flakes (PlannerFlaked)
    reports_metric = False  # the cost it prints is the problem's metric, as VAL computes it

    def command(self, domain: Path, problem: Path, options: Options) -> list[str]:
        """The command line; the working directory is the run's own temporary one."""
        raise NotImplementedError

    def outcome(self, run: Finished, domain: Domain) -> Plan | None:
        """The plan the run produced, None if it produced none, or raise an outcome."""
        raise NotImplementedError

    def prepare_domain(self, text: str) -> str:
        """The domain text as this planner must be given it."""
        return text


def package_file(package: str, *parts: str) -> Path:
    spec = importlib.util.find_spec(package)
    if spec is None or spec.origin is None:
        raise PlannerNotFound(f"the Python package {package} is not installed; "
                              "run 'make install' (or pip install hrcplan)")
    path = Path(spec.origin).parent.joinpath(*parts)
    if not path.exists():
        raise PlannerNotFound(f"{path} is missing from the installed {package}; reinstall it")
    return path


@cache
def _scripts() -> Path:
    return Path(sysconfig.get_path("scripts"))  # slow to work out, and fixed for a process


def seconds(value: float) -> str:
    """A duration for a command line, in plain decimals (no exponent)."""
    return f"{value:.3f}".rstrip("0").rstrip(".")


def find_program(name: str) -> str | None:
    """A program of hrcplan's own environment, or else one on PATH (or a path)."""
    here = _scripts() / name
    if "/" not in name and here.exists():
        return str(here)
    return shutil.which(name)


@cache
def _script(name: str) -> str:
    found = find_program(name)
    if found is None:
        raise PlannerNotFound(f"{name} is not installed; run 'make install'")
    return found


def _no_plan_or_crash(name: str, run: Finished) -> None:
    if run.returncode not in (0, None):
        raise PlannerCrashed(f"{name} exited with code {run.returncode} and no plan; "
                             f"it said:\n{run.excerpt()}")


class Kairos(Adapter):
    """Kairos, temporal and numeric; prints the best plan in POPF format."""

    name = "kairos"
    grace_s = GRACE_S
    reports_metric = True

    def command(self, domain: Path, problem: Path, options: Options) -> list[str]:
        return [_script("kairos"), str(domain), str(problem), "--format", "popf",
                "--timeout", seconds(options.timeout_s), "--threads", "1",
                "--seed", str(options.seed), "--no-improvement", seconds(options.patience_s)]

    def outcome(self, run: Finished, domain: Domain) -> Plan | None:
        plan = parse_popf(run.output, self.name, finished=run.returncode is not None)
        if plan is not None:
            return plan
        # With --format popf Kairos exits 0 whatever happened, as POPF does; its
        # closing 'kairos: STATUS' line on stderr says what it was.
        status = KAIROS_STATUS.findall(run.output)
        last = status[-1] if status else ""
        rejected = KAIROS_ERROR.search(run.output)
        if rejected or last.startswith(("unsupported", "invalid")):
            raise PlannerRejected(f"kairos refused the domain or problem: "
                                  f"{rejected.group(0) if rejected else last}")
        if last.startswith(("unsolvable", "no plan")):
            raise Unsolvable(f"kairos found no plan ({last}); check that the goal can be "
                             "reached from the initial facts")
        if last.startswith("timeout"):
            raise PlannerTimeout("kairos reached its time limit without a plan; raise --timeout")
        if run.returncode is None:
            return None
        what = f"failed ({last})" if last else "ended with no plan and no status"
        raise PlannerCrashed(f"kairos {what}; it said:\n{run.excerpt()}")


class Lpg(Adapter):
    """LPG-td, temporal; writes its plan to a file.

    Now and then (about 1 run in 10 here, whatever the seed) LPG reports a
    plan of N actions but writes a plan without them; that run is repeated.
    The same seed does not always give the same plan with ``-quality`` (see
    the README), so LPG runs are not reproducible byte for byte.
    """

    name = "lpg"
    attempts = 5
    plan_file = "plan.lpg"

    def command(self, domain: Path, problem: Path, options: Options) -> list[str]:
        return [str(package_file("up_lpg", "lpg")), "-o", str(domain), "-f", str(problem),
                "-quality", "-out", self.plan_file, "-seed", str(options.seed)]

    def outcome(self, run: Finished, domain: Domain) -> Plan | None:
        if LPG_UNSOLVABLE.search(run.output):
            raise Unsolvable("lpg proved the problem unsolvable: its goals are unreachable or "
                             "exclude one another")
        plan_path = run.workdir / self.plan_file
        text = plan_path.read_text(errors="replace") if plan_path.exists() else None
        if not text or not text.strip():
            text = lpg_printed_plan(run.output)  # a plan printed but not written
        if text is None:
            _no_plan_or_crash(self.name, run)
            return None
        plan = parse_lpg(text, self.name)
        reported = LPG_ACTIONS.search(run.output)
        if not plan.actions and reported and int(reported.group(1)) > 0:
            raise PlannerFlaked(f"lpg reported {reported.group(1)} actions but wrote none")
        return plan


class FastDownward(Adapter):
    """Fast Downward, classical, on the domain's classical twin; the plan is then scheduled."""

    name = "fast-downward"
    classical = True
    grace_s = GRACE_S
    plan_file = "sas_plan"

    alias = "seq-opt-lmcut"

    def command(self, domain: Path, problem: Path, options: Options) -> list[str]:
        driver = package_file("up_fast_downward", "downward", "fast-downward.py")
        # The driver takes whole seconds only.
        limit = f"{math.ceil(options.timeout_s)}s"
        return [sys.executable, str(driver), "--overall-time-limit", limit,
                "--alias", self.alias, "--plan-file", self.plan_file, str(domain), str(problem)]

    def prepare_domain(self, text: str) -> str:
        # The twin declares :numeric-fluents for the pddl package; Fast Downward's
        # translator rejects that requirement but reads static cost fluents
        # under :action-costs alone.
        return re.sub(r"\s:numeric-fluents\b", "", text, count=1)

    def outcome(self, run: Finished, domain: Domain) -> Plan | None:
        # Anytime searches write sas_plan.1, sas_plan.2, ...: the last is the best.
        files = sorted(run.workdir.glob(self.plan_file + "*"),
                       key=lambda p: int(p.suffix[1:]) if p.suffix[1:].isdigit() else 0)
        if files:
            steps, cost = parse_sequential(files[-1].read_text(errors="replace"), self.name)
            return schedule(steps, domain, self.name, cost)
        # The driver's exit codes (driver/returncodes.py).
        if run.returncode in (10, 11, 13):
            raise Unsolvable(f"fast-downward proved the problem unsolvable "
                             f"(exit code {run.returncode})")
        if run.returncode == 12:
            raise Unsolvable("fast-downward's search ended without a plan, without proving "
                             "there is none (exit code 12)")
        # 232: the translator was stopped by its CPU limit (SIGXCPU, -24 as a byte).
        if run.returncode in (21, 23, 24, 232):
            raise PlannerTimeout("fast-downward reached its time limit; raise --timeout")
        if run.returncode in (20, 22):
            raise PlannerCrashed("fast-downward ran out of memory (exit code "
                                 f"{run.returncode})")
        if run.returncode in (31, 33, 34, 36, 37):
            raise PlannerRejected(f"fast-downward refused its input or options (exit code "
                                  f"{run.returncode}): {run.excerpt(3)}")
        _no_plan_or_crash(self.name, run)
        return None


class CommandTemplate(Adapter):
    """A user's POPF/OPTIC-compatible planner, ROSPlan-style: ``"optic-clp DOMAIN PROBLEM"``."""

    def __init__(self, template: str) -> None:
        try:
            words = shlex.split(template)
        except ValueError as e:
            raise InputError(f"--planner-cmd: {cut(template)}: {e}; check its quotes") from None
        if not words or "DOMAIN" not in words or "PROBLEM" not in words:
            raise InputError(f"--planner-cmd: {cut(template)} must name a program and "
                                  "contain the words DOMAIN and PROBLEM, e.g. "
                                  "'optic-clp DOMAIN PROBLEM'")
        self.words = words
        self.name = Path(words[0]).name

    def command(self, domain: Path, problem: Path, options: Options) -> list[str]:
        program = find_program(self.words[0])
        if program is None:
            given = Path(self.words[0])
            if "/" in self.words[0] and given.is_file():
                raise PlannerNotFound(f"{given} (from --planner-cmd) is not an executable "
                                      "program; name the planner's (a script needs chmod +x)")
            raise PlannerNotFound(f"{self.words[0]} (from --planner-cmd) is not on PATH; "
                                  "install it or give its full path")
        values = {"DOMAIN": str(domain), "PROBLEM": str(problem)}
        return [program] + [values.get(w, w) for w in self.words[1:]]

    def outcome(self, run: Finished, domain: Domain) -> Plan | None:
        plan = parse_popf(run.output, self.name, finished=run.returncode is not None)
        if plan is not None:
            return plan
        if re.search(r"unsolvable|no solution|no plan", run.output, re.IGNORECASE):
            raise Unsolvable(f"{self.name} found no plan: {run.excerpt(2)}")
        _no_plan_or_crash(self.name, run)
        return None


class Portfolio(Adapter):
    """One planner on the problem as stated and on variants of it; the plan VAL values
    cheapest *under the problem as stated* wins.

    A variant multiplies the metric's time term by a factor. Kairos's searches
    charge the time term action by action, as if the actions ran one after
    another, so they undervalue plans in which the agents work in parallel: on
    the paper scenario, from a human cost of 2 on, Kairos alone hands
    everything to the robot (cost 32) although the split plan costs 28. With
    the time term weighted 10 times, Kairos returns the split plan, and VAL
    says which of the two is cheaper. The variant as stated comes first, and a
    later one replaces the plan in hand only if it is cheaper by more than
    ``tolerance`` (the planners' small time separations show in VAL's value),
    so the portfolio is never worse than the planner alone, ties keep its plan,
    and the choice is as deterministic as the planner is for a seed. The
    solving is done by ``pipeline.solve``.
    """

    name = "portfolio"

    def __init__(self, planner: Adapter, time_factors: tuple[float, ...] = (1.0, 10.0),
                 tolerance: float = 0.01) -> None:
        if not time_factors or time_factors[0] != 1.0:
            raise ValueError("a portfolio starts with the problem as stated (factor 1)")
        self.planner, self.time_factors, self.tolerance = planner, time_factors, tolerance


PLANNERS: dict[str, Adapter] = {
    "portfolio": Portfolio(Kairos()),
    "kairos": Kairos(),
    "lpg": Lpg(),
    "fast-downward": FastDownward(),
}
DEFAULT_PLANNER = "portfolio"


MAX_HEAD_BYTES = 64 * 1024
MAX_TAIL_BYTES = 1024 * 1024
MAX_BLOCK_BYTES = 1024 * 1024
"""What is kept of a planner's output: its head, its tail and, from what lies
between, the last plan block (``;;;; Solution Found`` and the plan lines after it)."""
DRAIN_S = 1.0
"""How long output is still read once a planner has exited or been killed: a process it
left behind may hold the pipe open."""
POLL_S = 0.05


class _Output:
    """A process's output, bounded: the head, the tail and the last plan block between."""

    def __init__(self) -> None:
        self.head = bytearray()
        self.tail = bytearray()
        self.block: bytearray | None = None
        self.block_open = False
        self.left_out = 0

    def add(self, data: bytes) -> None:
        self.tail += data
        if len(self.head) < MAX_HEAD_BYTES:
            end = self.tail.rfind(b"\n", 0, MAX_HEAD_BYTES - len(self.head)) + 1
            if end == 0 and len(self.tail) >= MAX_HEAD_BYTES:
                end = MAX_HEAD_BYTES - len(self.head)  # one long line
            self.head += self.tail[:end]
            del self.tail[:end]
        if len(self.tail) > 2 * MAX_TAIL_BYTES:
            cut = self.tail.find(b"\n", len(self.tail) - MAX_TAIL_BYTES) + 1
            if cut == 0:
                cut = len(self.tail) - MAX_TAIL_BYTES
            self._drop(bytes(self.tail[:cut]))
            del self.tail[:cut]

    def _drop(self, data: bytes) -> None:
        self.left_out += len(data)
        for line in data.splitlines(keepends=True):
            if line.startswith(POPF_HEADER.encode()):
                self.block, self.block_open = bytearray(line), True
            elif self.block is not None and self.block_open:
                # A plan line, or the chatter that ends the block (kept so that it counts).
                self.block_open = not line.strip() or line.lstrip()[:1] in b";(0123456789"
                self.block += line
                if len(self.block) > MAX_BLOCK_BYTES:
                    self.block = None

    def text(self) -> str:
        kept = bytes(self.head)
        if self.left_out:
            kept += f"\n; hrcplan: {self.left_out} bytes of output left out here\n".encode()
            kept += bytes(self.block or b"")
        return (kept + bytes(self.tail)).decode(errors="replace")


_RUNNING: set[int] = set()
"""Process groups of the planners running in this process: a termination kills them."""
def _die_with_parent() -> None:  # runs in the planner's process before exec
    prctl(PR_SET_PDEATHSIG, signal.SIGKILL)


def _children() -> set[int]:
    found: set[int] = set()
    for path in Path("/proc/self/task").glob("*/children"):
        with contextlib.suppress(OSError, ValueError):
            found.update(int(pid) for pid in path.read_text().split())
    return found


def end_running_planners() -> None:
    """Kill the process group of every planner this process runs (on termination)."""
    for group in list(_RUNNING):
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(group, signal.SIGKILL)


def run_process(command: list[str], workdir: Path, timeout_s: float,
                die_with_parent: bool = False,
                meanwhile: Callable[[], None] | None = None) -> Finished:
    """Run a command in ``workdir``; on timeout kill its process group, keep its output.

    ``meanwhile`` is called once the process has started, while it runs.

    ``die_with_parent``: on Linux the process is killed if this one dies, even by
    kill -9; for programs without a time limit of their own (it costs a few ms a
    start: Python can no longer use vfork).

    Every wait is bounded: once the process has exited (or been killed at the time
    limit), what is left of its process group is killed, its output is read for at
    most DRAIN_S more, and processes it left in other sessions are ended too.
    """
    before = _children() if adopting() else set()
    began = time.perf_counter()
    try:
        process = subprocess.Popen(command, cwd=workdir, stdout=subprocess.PIPE,
                                   stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                   start_new_session=True,
                                   preexec_fn=_die_with_parent if die_with_parent and available()
                                   else None)
    except FileNotFoundError:
        raise PlannerNotFound(f"{command[0]}: no such program; run 'make install'") from None
    except PermissionError:
        raise PlannerNotFound(f"{command[0]}: not executable") from None
    except OSError as e:  # e.g. a script without a '#!' line: Exec format error
        raise PlannerNotFound(f"{command[0]}: cannot be run ({e.strerror}); a script needs "
                              "a '#!' first line naming its interpreter") from None
    _RUNNING.add(process.pid)
    output = _Output()
    try:
        if meanwhile is not None:
            meanwhile()
        code = _collect(process, output, began + timeout_s)
    except BaseException:  # Ctrl-C: the planner's own session does not get the signal
        _kill_group(process)
        raise
    finally:
        _kill_group(process)  # what the planner left running in its group
        with contextlib.suppress(subprocess.TimeoutExpired):
            process.wait(timeout=DRAIN_S)
        _RUNNING.discard(process.pid)
        assert process.stdout is not None
        process.stdout.close()
        if adopting():
            _end_orphans(before | {process.pid})
    return Finished(code, output.text(), workdir, time.perf_counter() - began)


def _collect(process: subprocess.Popen[bytes], output: _Output, deadline: float) -> int | None:
    """Read the output until the process ends or the deadline; its exit code, or None
    if it was killed at the deadline."""
    assert process.stdout is not None
    fd = process.stdout.fileno()
    os.set_blocking(fd, False)
    code: int | None = None
    drain_until: float | None = None
    with selectors.DefaultSelector() as selector:
        selector.register(fd, selectors.EVENT_READ)
        while True:
            now = time.perf_counter()
            if drain_until is None and (process.poll() is not None or now >= deadline):
                code = process.returncode
                _kill_group(process)
                drain_until = now + DRAIN_S
            if drain_until is not None and now >= drain_until:
                return code
            wait = POLL_S if drain_until is None else drain_until - now
            if not selector.select(max(0.0, min(wait, deadline - now) if drain_until is None
                                       else wait)):
                continue
            try:
                data = os.read(fd, 65536)
            except BlockingIOError:
                continue
            if not data:  # the end of the output
                if drain_until is not None:
                    return code
                if (code := _exit_code(process, deadline - time.perf_counter())) is None:
                    _kill_group(process)
                return code
            output.add(data)


def _exit_code(process: subprocess.Popen[bytes], timeout_s: float) -> int | None:
    """The process's exit code once it exits, or None if it is still running after
    ``timeout_s``. Where Linux gives a pidfd, its exit is waited for as an event:
    ``Popen.wait(timeout)`` sleeps in growing steps, a millisecond or so per run."""
    try:
        pidfd = os.pidfd_open(process.pid)
    except (AttributeError, OSError):  # not Linux 5.3 or later, or reaped already
        with contextlib.suppress(subprocess.TimeoutExpired):
            return process.wait(timeout=max(0.0, timeout_s))
        return None
    try:
        waiting = select.poll()
        waiting.register(pidfd, select.POLLIN)  # readable once it has exited
        waiting.poll(max(0.0, timeout_s) * 1000)
    finally:
        os.close(pidfd)
    return process.poll()


def _end_orphans(known: set[int]) -> None:
    """End the processes a planner left behind that became our children (a subreaper
    adopts them), and reap them."""
    for pid in _children() - known:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            group = os.getpgid(pid)
            if group == pid:
                os.killpg(group, signal.SIGKILL)
            else:
                os.kill(pid, signal.SIGKILL)
        until = time.perf_counter() + DRAIN_S
        with contextlib.suppress(ChildProcessError, OSError):
            while os.waitpid(pid, os.WNOHANG) == (0, 0) and time.perf_counter() < until:
                time.sleep(0.005)


def _kill_group(process: subprocess.Popen[bytes]) -> None:
    with contextlib.suppress(ProcessLookupError, PermissionError):  # the group may be gone
        os.killpg(process.pid, signal.SIGKILL)


def run_planner(adapter: Adapter, domain: Domain, problem_text: str,
                options: Options, keep: Path | None = None) -> PlannerRun:
    """Solve one problem; raise the outcome (timeout, unsolvable, crash, ...) if no plan.

    ``keep``, if given, receives the domain, problem and raw output files.
    """
    domain_text = adapter.prepare_domain(domain.text(adapter.classical))
    attempt = 1
    while True:
        try:
            finished, plan = _attempt(adapter, domain, domain_text, problem_text, options, keep)
            break
        except PlannerFlaked:
            if attempt >= adapter.attempts:
                raise
            attempt += 1
    if plan is None:
        if finished.returncode is None:
            raise PlannerTimeout(f"{adapter.name} was killed after {options.timeout_s:g} s "
                                 "without a plan; raise --timeout")
        raise PlanParseError(f"{adapter.name} finished but printed no plan that hrcplan can "
                             f"read, nor said the problem is unsolvable; it said:\n"
                             f"{finished.excerpt()}")
    return PlannerRun(adapter.name, plan, finished.wall_time_s, finished.output,
                      stopped_at_limit=finished.returncode is None)


def _attempt(adapter: Adapter, domain: Domain, domain_text: str, problem_text: str,
             options: Options, keep: Path | None) -> tuple[Finished, Plan | None]:
    workdir = Path(tempfile.mkdtemp(prefix="hrcplan-"))
    try:
        (workdir / "domain.pddl").write_text(domain_text, encoding="utf-8")
        (workdir / "problem.pddl").write_text(problem_text, encoding="utf-8")
        command = adapter.command(workdir / "domain.pddl", workdir / "problem.pddl", options)
        finished = run_process(command, workdir, options.timeout_s + adapter.grace_s,
                               die_with_parent=not adapter.grace_s, meanwhile=remove_ended)
        if keep is not None:
            write_whole(keep / "domain.pddl", domain_text)
            write_whole(keep / "problem.pddl", problem_text)
            write_whole(keep / "planner-output.txt", finished.output)
        return finished, adapter.outcome(finished, domain)
    finally:
        _ended(workdir)


_ENDED: deque[tuple[int, Path]] = deque()
"""The working directories of planner runs that have ended, each with the process that
made it. They are removed while that process's next planner runs, or when it ends:
removing a directory took half a millisecond on this project's machine, as long as all
of hrcplan's other work around a plan."""
_REMOVING: set[int] = set()


def _ended(workdir: Path) -> None:
    _ENDED.append((os.getpid(), workdir))
    if os.getpid() not in _REMOVING:
        _REMOVING.add(os.getpid())
        at_exit(remove_ended)


def remove_ended() -> None:
    """Remove this process's ended planner runs' directories (not a forked parent's)."""
    for _ in range(len(_ENDED)):
        try:
            owner, workdir = _ENDED.popleft()
        except IndexError:  # another thread took the last
            return
        if owner == os.getpid():
            shutil.rmtree(workdir, ignore_errors=True)
