"""Running a program as a supervised process: planners and VAL alike.

Each run has its own process group and a bounded output (head, tail and the
last plan block between); every wait is bounded; on a time limit the whole
group is killed and what it printed is kept; what it left running, in its
group or adopted by this process, is ended. A termination of hrcplan kills
every group it runs (``end_running_planners``).
"""

from __future__ import annotations

import contextlib
import importlib.util
import logging
import os
import re
import select
import selectors
import shlex
import shutil
import signal
import subprocess
import sysconfig
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from pathlib import Path

from hrcplan.errors import PlannerNotFound
from hrcplan.files import at_exit
from hrcplan.plan import POPF_HEADER
from hrcplan.prctl import PR_SET_PDEATHSIG, adopting, available, prctl

log = logging.getLogger(__name__)
ERROR_LINE = re.compile(r"\b(error|warning|fatal|exception)\b", re.IGNORECASE)


def _printable(line: str, width: int) -> str:
    line = "".join(c if c.isprintable() or c == "\t" else "?" for c in line[:width * 4])
    return line if len(line) <= width else line[:width - 3] + "..."


@dataclass(frozen=True)
class Finished:
    """What a supervised process (a planner, VAL) left behind."""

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


def find_program(name: str) -> str | None:
    """A program of hrcplan's own environment, or else one on PATH (or a path)."""
    here = _scripts() / name
    if "/" not in name and here.exists():
        return str(here)
    return shutil.which(name)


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
_STARTING = threading.Lock()
"""Held while a program starts and while leftovers are looked for: a thread's program
is in _RUNNING once it is this process's child."""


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
    log.debug("run in %s: %s", workdir, shlex.join(command))
    began = time.perf_counter()
    with _STARTING:  # another thread's leftovers check sees it started, or not yet a child
        try:
            process = subprocess.Popen(command, cwd=workdir, stdout=subprocess.PIPE,
                                       stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                       start_new_session=True,
                                       preexec_fn=_die_with_parent
                                       if die_with_parent and available() else None)
        except FileNotFoundError:
            raise PlannerNotFound(f"{command[0]}: no such program; run 'make install'") from None
        except PermissionError:
            raise PlannerNotFound(f"{command[0]}: not executable") from None
        except OSError as e:  # e.g. a script without a '#!' line: Exec format error
            raise PlannerNotFound(f"{command[0]}: cannot be run ({e.strerror}); a script "
                                  "needs a '#!' first line naming its interpreter") from None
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
    adopts them), and reap them; not the programs other threads run."""
    with _STARTING:
        left = _children() - known - _RUNNING
    for pid in left:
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


_ENDED: deque[tuple[int, Path]] = deque()
"""The working directories of planner runs that have ended, each with the process that
made it. They are removed while that process's next planner runs, or when it ends:
removing a directory took half a millisecond on this project's machine, as long as all
of hrcplan's other work around a plan."""
_REMOVING: set[int] = set()


def remove_later(workdir: Path) -> None:
    """Remove ``workdir`` (a run's, ended) while this process's next run runs, or at its end."""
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
