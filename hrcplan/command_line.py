"""What every command of the command line shares: its options, where it prints, and
how an error becomes one line (or JSON object) and an exit code.

Nothing here imports more than Typer: `hrcplan --help` starts with it alone.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import os
import sys
from collections.abc import Iterator, Mapping
from contextlib import ExitStack, contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Optional, TextIO

import typer

from hrcplan.clock import Clock, DispatchMode
from hrcplan.errors import CLOSED, HrcplanError, InputError, StdoutLost
from hrcplan.sensing import Sensing

if TYPE_CHECKING:
    from rich.console import Console

MAX_TIMEOUT_S = 7 * 24 * 3600.0
# The planners' names and the defaults --help shows, here so that it need not import the
# planning stage and the controller; a test holds them equal to hrcplan.pipeline's and
# hrcplan.controller's.
PLANNER_NAMES = ("portfolio", "kairos", "lpg", "fast-downward", "fast-downward-lama")
DEFAULT_PLANNER = "portfolio"
DEFAULT_MAX_REPLANS = 5
UNCUT_WIDTH = 1000
"""The width of what is printed into a file or a pipe: rich's 80 columns would wrap."""

def console(stderr: bool = False) -> Console:
    """Where a command prints (stdout) or reports (stderr). Into a file or a pipe, and
    with no COLUMNS set, lines are not cut at rich's 80 columns, which split a table's
    numbers over lines."""
    from rich.console import Console

    console = Console(stderr=stderr, highlight=False, emoji=False)
    if not console.is_terminal and "COLUMNS" not in os.environ:
        console.width = UNCUT_WIDTH
    return console


def number(value: float) -> float:
    """A float option's value: Typer's range check lets NaN through (every comparison
    with it is false)."""
    if math.isnan(value):
        raise typer.BadParameter("nan is not a number; give one in the range shown")
    return value


ScenarioArg = Annotated[Path, typer.Argument(
    help="Scenario YAML file, or a shipped scenario's name (hrcplan examples), e.g. paper.")]
StateOpt = Annotated[Optional[Path], typer.Option(  # noqa: UP045 (Typer reads Optional)
    "--state", help="Agent-state YAML file; replaces the scenario's own state section.")]


def print_json(data: Mapping[str, object]) -> None:
    """A JSON answer on stdout, as rich's print_json writes it to a file, without rich."""
    try:
        sys.stdout.write(json.dumps(data, indent=2, ensure_ascii=False) + "\n")
    except UnicodeEncodeError:  # a stdout that cannot take all of Unicode: escaped, as JSON can
        sys.stdout.write(json.dumps(data, indent=2) + "\n")


class Answers:
    """The command's standard output (None: it was closed), whose failure to take a
    write or a flush is a StdoutLost: an error on stderr, not a traceback or "Exception
    ignored" at exit. Text goes straight to the byte layer, whose count is checked: on
    a pipe whose reader leaves mid-write, Python's text layer drops the rest unsaid."""

    def __init__(self, stream: TextIO | None) -> None:
        self._stream = stream

    def write(self, text: str) -> int:
        if not isinstance(text, str):
            raise TypeError(f"write() argument must be str, not {type(text).__name__}")
        if not text:
            return 0
        try:
            if self._stream is None:
                raise CLOSED
            data = memoryview(text.encode(self._stream.encoding, self._stream.errors or "strict"))
            while data:
                data = data[self._stream.buffer.write(data):]
        except OSError as e:
            raise StdoutLost(e) from None
        return len(text)

    def flush(self) -> None:
        try:
            if self._stream is not None:
                self._stream.flush()
        except OSError as e:
            raise StdoutLost(e) from None

    def __getattr__(self, name: str) -> Any:
        if self._stream is None:
            raise AttributeError(name)
        return getattr(self._stream, name)


def drop_stdout() -> None:
    """Point standard output at /dev/null once its loss is reported, so that what it
    still holds does not fail again at exit."""
    with contextlib.suppress(OSError, ValueError, AttributeError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)


held = ExitStack()
"""What a command holds until it ends (a results directory's lock)."""


def log_to_stderr(verbose: int) -> None:
    """-v: what hrcplan does (planner calls and their times, VAL, the plan cache, plans
    made); -vv: each program it runs as well. Quiet by default. Given before the command
    and after it, the more verbose wins (one handler)."""
    if not verbose:
        return
    logger = logging.getLogger("hrcplan")
    if not logger.handlers:
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("hrcplan: %(message)s"))
        logger.addHandler(handler)
    level = logging.INFO if verbose == 1 else logging.DEBUG
    if logger.level in (logging.NOTSET, 0) or level < logger.level:
        logger.setLevel(level)


@contextmanager
def reported(json_output: bool = False, planner: str | None = None,
              verbose: int = 0) -> Iterator[None]:
    """Turn hrcplan's errors into one clear line (or JSON object) and an exit code."""
    log_to_stderr(verbose)
    try:
        yield
    except HrcplanError as e:
        fail(e, json_output, planner)
    except KeyboardInterrupt:
        console(stderr=True).print("interrupted", markup=False)
        raise typer.Exit(130) from None
    except typer.Exit:
        raise
    except Exception as e:  # a bug: still one line, and the JSON object if asked for
        logging.getLogger("hrcplan").info("where the internal error happened:", exc_info=True)
        bug = HrcplanError(f"internal error, a bug in hrcplan ({type(e).__name__}: "
                           f"{str(e)[:200]}); please report it with the command "
                           "(-v shows where)")
        fail(bug, json_output, planner)
    finally:
        held.close()


def fail(error: HrcplanError, json_output: bool, planner: str | None) -> None:
    if json_output and not isinstance(error, StdoutLost):
        from hrcplan.report import error_json

        try:
            print_json(error_json(error, planner))
            sys.stdout.flush()
            raise typer.Exit(error.exit_code)
        except StdoutLost:
            drop_stdout()  # stdout cannot take the error either: it goes to stderr
    say_error(error)
    raise typer.Exit(error.exit_code) from None


def untrusted_note(text: str) -> None:
    """A line on stderr that holds text a world, a tab or a controller sent: its control
    characters are shown as escapes (hrcplan.messages.visible), not obeyed."""
    from hrcplan.messages import visible

    # Plainly written: it must get out whole even when the process is out of file
    # descriptors (the console's accept errors), where rich's printing can stop midway.
    with contextlib.suppress(OSError, ValueError):  # a stderr that cannot take it: go on
        sys.stderr.write(visible(text) + "\n")
        sys.stderr.flush()


def say_error(error: HrcplanError) -> None:
    from rich.markup import escape

    if isinstance(error, StdoutLost):
        drop_stdout()
        if error.reader_left:
            return
    with contextlib.suppress(OSError):  # a stderr that cannot take it: the exit code says it
        console(stderr=True).print(f"[bold red]error:[/] {escape(str(error))}", markup=True,
                                    soft_wrap=True)


def check_planner(planner: str) -> None:
    if planner not in PLANNER_NAMES:
        raise InputError(f"--planner: unknown planner {planner!r}; choose one of "
                         f"{', '.join(PLANNER_NAMES)}, or give --planner-cmd")


def complete_planner(incomplete: str) -> list[str]:
    return [name for name in PLANNER_NAMES if name.startswith(incomplete)]


PlannerOpt = Annotated[str, typer.Option(
    "--planner", "-p", help=f"Planner: {', '.join(PLANNER_NAMES)}.",
    autocompletion=complete_planner)]
PlannerCmdOpt = Annotated[Optional[str], typer.Option(  # noqa: UP045
    "--planner-cmd", help="Your own planner, as a command with the words DOMAIN and PROBLEM "
    "(and PLAN, for a planner that writes its plan to a file), e.g. 'optic-clp DOMAIN "
    "PROBLEM'. Overrides --planner.")]
PLAN_FORMATS = ("popf", "ipc")
"""hrcplan.planners.PlanFormat's values (named here so that --help loads no planner)."""


def _plan_format(value: str) -> str:
    if value not in PLAN_FORMATS:
        raise typer.BadParameter(f"{value!r}: choose one of {', '.join(PLAN_FORMATS)}")
    return value


PlanFormatOpt = Annotated[str, typer.Option(
    "--plan-format", callback=_plan_format, metavar="popf|ipc",
    help="How --planner-cmd's planner writes its plan: popf (POPF/OPTIC's timed lines, on "
    "the durative domain) or ipc (sequential '(action args)' lines with '; cost = N', on "
    "the classical twin; scheduled per agent).")]
TimeoutOpt = Annotated[float, typer.Option("--timeout", min=0.1, max=MAX_TIMEOUT_S,
                                           callback=number,
                                           help="Planner time limit in seconds.")]
SeedOpt = Annotated[int, typer.Option("--seed", min=0, max=2**31 - 1,
                                      help="Random seed (planner and simulation).")]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print one JSON object instead of tables.")]
NoModelOpt = Annotated[bool, typer.Option(
    "--no-model", help="Baseline: plan with the nominal state, replan only after a failure "
    "(the same as --sensing none).")]
SensingOpt = Annotated[Optional[Sensing], typer.Option(  # noqa: UP045
    "--sensing", help="How the controller learns the agents' state: perfect (default), "
    "none, estimated (from action outcomes) or noisy (a sensor).")]
SigmaOpt = Annotated[float, typer.Option(
    "--sensor-sigma", min=0.0, max=1e6, callback=number,
    help="Noisy sensing: the noise's standard deviation.")]
DelayOpt = Annotated[float, typer.Option(
    "--sensor-delay", min=0.0, max=1e6, callback=number,
    help="Noisy sensing: how late a reading arrives.")]
DropOpt = Annotated[float, typer.Option(
    "--sensor-drop", min=0.0, max=0.99, callback=number,
    help="Noisy sensing: the share of readings lost.")]
PlannerSeedOpt = Annotated[int, typer.Option("--seed", min=0, max=2**31 - 1,
                                             help="The planner's random seed.")]
RunOutOpt = Annotated[Optional[Path], typer.Option(  # noqa: UP045
    "--out", help="Keep run.json and each plan's planner files (plan-N/) in this directory.")]
FilterSigmaOpt = Annotated[float, typer.Option(
    "--sensor-sigma", min=0.0, max=1e6, callback=number,
    help="Noisy sensing: the standard deviation the filter assumes of the readings.")]
ClockOpt = Annotated[Clock, typer.Option(
    "--clock", help="virtual: time moves with the world's advance messages; wall: "
    "seconds since the start, times --time-scale.")]
WorldOpt = Annotated[Optional[str], typer.Option(  # noqa: UP045
    "--world", help="Start this command as the world and talk to it over its "
    "stdin/stdout, e.g. 'python examples/bridge_world.py'.")]
VerboseOpt = Annotated[int, typer.Option(
    "--verbose", "-v", count=True, help="Say on stderr what runs: each planner call and its "
    "time, VAL, plan cache hits, plans made (-vv: each program's command line too).")]
DispatchOpt = Annotated[DispatchMode, typer.Option(
    "--dispatch", help="links: an action starts once the actions it depends on are done and "
    "its earliest consistent time has come; time: at its planned time (the paper's "
    "timetable).")]
DurationNoiseOpt = Annotated[float, typer.Option(
    "--duration-noise", min=0.0, max=2.0, callback=number,
    help="Each human action takes a lognormal time with its planned duration as mean and "
    "this coefficient of variation (0: exactly as planned).")]
RobotDurationNoiseOpt = Annotated[float, typer.Option(
    "--robot-duration-noise", min=0.0, max=2.0, callback=number,
    help="The same for robot actions (default: exactly as planned).")]
MaxReplansOpt = Annotated[int, typer.Option(
    "--max-replans", min=0, help="The run fails when it needs more replans than this.")]
# The console's own options (hrcplan serve).
HostOpt = Annotated[str, typer.Option(
    "--host", help="The address to listen on. The default lets only this machine in; "
    "another address opens the console to the network.")]
PortOpt = Annotated[int, typer.Option(
    "--port", min=0, max=65535, help="The port (0: any free one; the URL printed says "
    "which).")]
AllowHostOpt = Annotated[Optional[list[str]], typer.Option(  # noqa: UP045
    "--allow-host", help="Another name (or address) of this machine the console answers "
    "to, as browsers reach it (repeatable); it always answers to its own names.")]
ConsoleSensingOpt = Annotated[Optional[Sensing], typer.Option(  # noqa: UP045
    "--sensing", help="What the controller makes of the operator's state reports: "
    "perfect (default: they are the state), none (the baseline: recorded, not sensed), "
    "estimated (observations for a belief that also learns from outcomes) or noisy "
    "(readings of a noisy sensor, filtered).")]
RobotOpt = Annotated[str, typer.Option(
    "--robot", help="simulated: each robot action succeeds after its duration; bridge: a "
    "robot bridge connected to /ws sends the robots' done messages.")]
ConsoleTimeScaleOpt = Annotated[float, typer.Option(
    "--time-scale", min=1e-3, max=1e6, callback=number,
    help="Time units per second of the wall clock (20 runs a 50-unit move in 2.5 s).")]
SessionsOpt = Annotated[Optional[Path], typer.Option(  # noqa: UP045
    "--out", help="Keep each session in a new numbered folder in this directory "
    "(session-001/, ...): its journal events.jsonl as it happens, run.json at the end, "
    "each plan's planner files. An earlier session there without run.json (its server "
    "died) gets it rebuilt from its journal.")]
ParticipantOpt = Annotated[Optional[str], typer.Option(  # noqa: UP045
    "--participant", help="The participant's ID, kept in run.json.")]
ConditionOpt = Annotated[Optional[str], typer.Option(  # noqa: UP045
    "--condition", help="The study condition's name, kept in run.json.")]
ReplayOpt = Annotated[bool, typer.Option(
    "--replay", help="SCENARIO is a session folder (or its events.jsonl) of --out: "
    "show that session again, read-only, with a scrubber, for debriefing.")]


class Terminated(SystemExit):
    """SIGTERM or SIGHUP: the command unwinds, and exits 128 + the signal's number."""


