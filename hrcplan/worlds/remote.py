"""A world in another process, over the JSON-lines protocol (``hrcplan run``).

One JSON object per line, UTF-8, each at most 1 MiB. The controller's end:
``RemoteWorld`` reads the world's messages (a line it cannot use gets an
``error`` line naming it, and changes nothing) and writes the controller's
commands; ``connect`` speaks over this process's stdin/stdout or starts the
world as a command. The world's end: ``serve`` makes any world (the
simulated one: ``hrcplan world``) speak the protocol on stdin/stdout.
"""

from __future__ import annotations

import errno
import math
import os
import select
import shlex
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager, suppress
from typing import IO

from hrcplan.errors import CLOSED, StdoutLost, WorldError
from hrcplan.messages import (
    Advance,
    Command,
    Dispatch,
    End,
    Error,
    Event,
    Stop,
    Waiting,
    dump,
    keep,
    parse_command,
    parse_event,
)
from hrcplan.worlds import World

MAX_LINE = 1 << 20
CLOSE_WAIT_S = 5.0
"""How long a world started with --world has to exit once its input is closed."""
WRITE_WAIT_S = 10.0
"""How long a world may leave its input unread (once the pipe is full) before it counts
as gone."""


class LineReader:
    """Lines from a file descriptor (a pipe, a terminal, a file), waiting at most a timeout."""

    def __init__(self, fd: int) -> None:
        self.fd = fd
        self.buffer = bytearray()
        self.eof = False
        self.skipping = False  # inside a line longer than MAX_LINE

    def readline(self, timeout: float | None) -> bytes | None:
        """The next line without its newline; None if ``timeout`` seconds pass first.

        EOFError at the end of the input; ValueError for a line longer than MAX_LINE
        (the rest of it is skipped).
        """
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            newline = self.buffer.find(b"\n")
            if newline >= 0 or (self.eof and (self.buffer or self.skipping)):
                end = len(self.buffer) if newline < 0 else newline
                line = bytes(self.buffer[:end])
                del self.buffer[:end + 1]
                if self.skipping:
                    self.skipping = False
                    raise ValueError(f"a line longer than {MAX_LINE} bytes; it was skipped")
                return line
            if self.eof:
                raise EOFError
            if len(self.buffer) > MAX_LINE:
                self.buffer.clear()
                self.skipping = True
            remaining = None if deadline is None else max(deadline - time.monotonic(), 0.0)
            ready, _, _ = select.select([self.fd], [], [], remaining)
            if not ready:
                return None
            chunk = os.read(self.fd, 1 << 16)
            if chunk:
                self.buffer += chunk
            else:
                self.eof = True


class RemoteWorld:
    """The world's messages come in on file descriptor ``source``; the controller's go
    out to ``sink`` and, if given, are echoed to ``echo``; ``note`` sees each command
    (diagnostics)."""

    def __init__(self, source: int, sink: int, echo: IO[bytes] | None = None,
                 note: Callable[[Command], None] | None = None,
                 write_wait_s: float = WRITE_WAIT_S) -> None:
        self.reader = LineReader(source)
        self.sink, self.echo, self.note = sink, echo, note
        self.write_wait_s = write_wait_s
        self.line = 0
        self.closed = False

    def receive(self, timeout: float | None) -> Event | None:
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            remaining = None if deadline is None else max(deadline - time.monotonic(), 0.0)
            try:
                raw = self.reader.readline(remaining)
            except EOFError:
                raise WorldError(f"the world closed its end after {self.line} "
                                 f"line{'' if self.line == 1 else 's'}, before "
                                 "the run ended") from None
            except ValueError as e:
                self.line += 1
                self.reject(str(e))
                continue
            if raw is None:
                return None
            self.line += 1
            if self.line == 1:  # a byte-order mark some editors and tools write first
                raw = raw.removeprefix(b"\xef\xbb\xbf")
            if not raw.strip():
                continue
            try:
                return parse_event(raw)
            except ValueError as e:
                self.reject(str(e))

    def reject(self, why: str) -> None:
        self.send(Error(line=self.line, error=why))

    def send(self, command: Command) -> None:
        data = (dump(command) + "\n").encode("utf-8")
        if self.note is not None:
            self.note(command)
        if self.echo is not None:
            try:
                self.echo.write(data)
                self.echo.flush()
            except OSError as e:  # the run's record cannot be kept: it stops
                raise StdoutLost(e) from None
        if self.closed:
            return
        try:
            _write(self.sink, data, self.write_wait_s)
        except TimeoutError:
            self.closed = True
            raise WorldError(f"the world left its input unread for {self.write_wait_s:g} s; "
                             "it counts as gone") from None
        except OSError as e:
            self.closed = True
            if e.errno == errno.EPIPE:
                raise WorldError("the world closed its input before the run ended") from None
            raise WorldError(f"cannot write to the world: {e.strerror}") from None


def _write(fd: int, data: bytes, wait_s: float) -> None:
    """Write all of ``data``, in pieces a pipe takes without blocking; TimeoutError if
    the reader takes none for ``wait_s`` seconds."""
    view = memoryview(data)
    while view:
        _, ready, _ = select.select([], [fd], [], wait_s)
        if not ready:
            raise TimeoutError
        view = view[os.write(fd, view[:select.PIPE_BUF]):]


@contextmanager
def connect(command: str | None,
            note: Callable[[Command], None] | None = None) -> Iterator[RemoteWorld]:
    """The world on this process's stdin/stdout, or the one ``command`` starts.

    A started world's stderr is this process's; once the run is over its input
    is closed, and it has CLOSE_WAIT_S seconds to exit before it is stopped.
    """
    if command is None:
        yield RemoteWorld(_channel(sys.stdin, "input"), _channel(sys.stdout, "output"),
                          note=note)
        return
    try:
        args = shlex.split(command)
    except ValueError as e:
        raise WorldError(f"--world: {command!r}: {e}; quote it as a shell would") from None
    if not args:
        raise WorldError("--world: an empty command; give the world's command line")
    try:
        process = subprocess.Popen(args, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                   bufsize=0)
    except OSError as e:
        raise WorldError(f"--world: cannot start {args[0]!r}: {e.strerror or e}; check the "
                         "command and that it is on PATH") from None
    assert process.stdin is not None and process.stdout is not None
    try:
        yield RemoteWorld(process.stdout.fileno(), process.stdin.fileno(),
                          echo=_stdout_bytes(), note=note)
    finally:
        _close(process)


def _channel(stream: IO[str] | None, name: str) -> int:
    """The file descriptor of the world's end: standard input or output."""
    if stream is not None:
        with suppress(AttributeError, ValueError, OSError):  # closed when hrcplan started
            return stream.fileno()
    raise WorldError(f"standard {name} is closed, and without --world the world talks "
                     "to hrcplan run over standard input and output")


def _stdout_bytes() -> IO[bytes]:
    """Standard output's bytes, where the run's lines are echoed."""
    buffer: IO[bytes] | None = getattr(sys.stdout, "buffer", None)  # None: it was closed
    if buffer is None:
        raise StdoutLost(CLOSED)
    return buffer


def _close(process: subprocess.Popen[bytes]) -> None:
    assert process.stdin is not None and process.stdout is not None
    with suppress(OSError):
        process.stdin.close()
    try:
        process.wait(CLOSE_WAIT_S)
    except subprocess.TimeoutExpired:
        process.terminate()
        with suppress(subprocess.TimeoutExpired):
            process.wait(CLOSE_WAIT_S)
    finally:  # also on a second Ctrl-C while waiting: never leave the world behind
        if process.poll() is None:
            process.kill()
            process.wait()
        process.stdout.close()


def _backwards(command: Command, now: float) -> str | None:
    """Why ``command`` (a dispatch or waiting: what a world acts on) would take the world
    back in time (None: it does not)."""
    if not isinstance(command, (Dispatch, Waiting)):
        return None
    times: list[tuple[str, float | None]] = [("time", command.time)]
    if isinstance(command, Waiting):
        times.append(("until", command.until))
    for field, value in times:
        if value is not None and value < now:
            return (f"{command.type}.{field}: {value:g} is before the world's time "
                    f"{now:g}; a controller answers for the time the world is at")
    return None


def serve(world: World, source: int, sink: int, note: Callable[[str], None]) -> None:
    """Be ``world`` for a controller on the other end of ``source``/``sink`` (virtual clock).

    The world's events go out as they come; after each ``advance`` (or ``stop``) the
    controller's commands are read and carried out, up to its ``waiting`` or ``end``.
    ``note`` gets what the controller sent that could not be used.
    """
    reader = LineReader(source)
    line = 0
    now = 0.0  # the world's time: the controller answers for it, never for an earlier one
    while True:
        event = world.receive(None)
        if event is None:
            continue
        now = max(now, getattr(event, "time", None) or 0.0)
        try:
            _write(sink, (dump(event) + "\n").encode("utf-8"), WRITE_WAIT_S)
        except (OSError, TimeoutError):
            raise WorldError("the controller closed its input, or left it unread, before the "
                             "run ended") from None
        if not isinstance(event, (Advance, Stop)):
            continue
        while True:
            try:
                raw = reader.readline(None)
            except EOFError:
                raise WorldError("the controller closed its end before the run "
                                 "ended") from None
            except ValueError as e:
                line += 1
                note(f"controller line {line}: {e}")
                continue
            line += 1
            if raw is None or not raw.strip():
                continue
            try:
                command = parse_command(raw)
            except ValueError as e:
                note(f"controller line {line}: {e}; ignored")
                continue
            if isinstance(command, Error):
                note(f"the controller could not use line {command.line}: "
                     f"{keep(command.error)}")
                continue
            if isinstance(command, Waiting) and not math.isfinite(command.until or 0.0):
                command = Waiting(time=command.time, until=None)  # no time it is due by
            why = _backwards(command, now)
            if why:
                note(f"controller line {line}: {why}; ignored")
                continue
            world.send(command)
            if isinstance(command, End):
                return
            if isinstance(command, Waiting):
                break
