"""The command line: Typer commands only; the work happens in the pipeline modules."""

from __future__ import annotations

import contextlib
import copy
import json
import logging
import math
import os
import signal
import sys
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Optional, TextIO

import typer

from hrcplan import __version__
from hrcplan.clock import Clock, WallClock
from hrcplan.errors import CLOSED, HrcplanError, InputError, OutputError, StdoutLost
from hrcplan.sensing import Sensing, SensorModel

# What a command needs is imported in its body, so that `--help` starts with Typer
# alone, and the planning commands without the sweep machinery and the plotting.
if TYPE_CHECKING:
    from rich.console import Console
    from rich.table import Table

    from hrcplan.cache import PlanCache
    from hrcplan.controller import Controller, Run, Settings
    from hrcplan.messages import Command
    from hrcplan.pipeline import Planner
    from hrcplan.scenario import Scenario
    from hrcplan.serve import Robots
    from hrcplan.sweep import Execution, RunSpec
    from hrcplan.timeline import Timeline

MAX_TIMEOUT_S = 7 * 24 * 3600.0
PLANNER_NAMES = ("portfolio", "kairos", "lpg", "fast-downward")
DEFAULT_PLANNER = "portfolio"
DEFAULT_MAX_REPLANS = 5
"""The registry's names and the defaults --help shows, here so that it need not import
the planners and the simulator; a test holds them equal to hrcplan.planners' and
hrcplan.simulate's."""
MAX_RUNS = 100_000
"""The most --runs a sweep takes: beyond, building its runs alone would take minutes."""
UNCUT_WIDTH = 1000
"""The width of what is printed into a file or a pipe: rich's 80 columns would wrap."""

app = typer.Typer(
    help="Human-robot collaborative task planning that anticipates failures.",
    context_settings={"help_option_names": ["-h", "--help"]},
    # Typer's rich help costs more start-up (rich, markdown-it, pygments) than the rest
    # of `hrcplan --help` together; its plain help says the same.
    rich_markup_mode=None,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
)


def _console(stderr: bool = False) -> Console:
    """Where a command prints (stdout) or reports (stderr). Into a file or a pipe, and
    with no COLUMNS set, lines are not cut at rich's 80 columns, which split a table's
    numbers over lines."""
    from rich.console import Console

    console = Console(stderr=stderr, highlight=False, emoji=False)
    if not console.is_terminal and "COLUMNS" not in os.environ:
        console.width = UNCUT_WIDTH
    return console


def _number(value: float) -> float:
    """A float option's value: Typer's range check lets NaN through (every comparison
    with it is false)."""
    if math.isnan(value):
        raise typer.BadParameter("nan is not a number; give one in the range shown")
    return value


ScenarioArg = Annotated[Path, typer.Argument(
    help="Scenario YAML file, or a shipped scenario's name (hrcplan examples), e.g. paper.")]
StateOpt = Annotated[Optional[Path], typer.Option(  # noqa: UP045 (Typer reads Optional)
    "--state", help="Agent-state YAML file; replaces the scenario's own state section.")]


def _print_json(data: dict[str, Any]) -> None:
    """A JSON answer on stdout, as rich's print_json writes it to a file, without rich."""
    try:
        sys.stdout.write(json.dumps(data, indent=2, ensure_ascii=False) + "\n")
    except UnicodeEncodeError:  # a stdout that cannot take all of Unicode: escaped, as JSON can
        sys.stdout.write(json.dumps(data, indent=2) + "\n")


class _Answers:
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


def _drop_stdout() -> None:
    """Point standard output at /dev/null once its loss is reported, so that what it
    still holds does not fail again at exit."""
    with contextlib.suppress(OSError, ValueError, AttributeError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)


def _version(value: bool) -> None:
    if value:
        _console().print(f"hrcplan {__version__}")
        raise typer.Exit()


@app.callback()
def main_options(
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True,
                                          help="Show the version and exit.")] = False,
) -> None:
    """Plan and simulate human-robot collaboration with agent-state action costs."""


_held = ExitStack()
"""What a command holds until it ends (a results directory's lock)."""


def _log_to_stderr(verbose: int) -> None:
    """-v: what hrcplan does (planner calls and their times, VAL, the plan cache, plans
    made); -vv: each program it runs as well. Quiet by default."""
    if verbose:
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("hrcplan: %(message)s"))
        logger = logging.getLogger("hrcplan")
        logger.addHandler(handler)
        logger.setLevel(logging.INFO if verbose == 1 else logging.DEBUG)


@contextmanager
def _reported(json_output: bool = False, planner: str | None = None,
              verbose: int = 0) -> Iterator[None]:
    """Turn hrcplan's errors into one clear line (or JSON object) and an exit code."""
    _log_to_stderr(verbose)
    try:
        yield
    except HrcplanError as e:
        _fail(e, json_output, planner)
    except KeyboardInterrupt:
        _console(stderr=True).print("interrupted", markup=False)
        raise typer.Exit(130) from None
    except typer.Exit:
        raise
    except Exception as e:  # a bug: still one line, and the JSON object if asked for
        logging.getLogger("hrcplan").info("where the internal error happened:", exc_info=True)
        bug = HrcplanError(f"internal error, a bug in hrcplan ({type(e).__name__}: "
                           f"{str(e)[:200]}); please report it with the command "
                           "(-v shows where)")
        _fail(bug, json_output, planner)
    finally:
        _held.close()


def _fail(error: HrcplanError, json_output: bool, planner: str | None) -> None:
    if json_output and not isinstance(error, StdoutLost):
        from hrcplan.report import error_json

        try:
            _print_json(error_json(error, planner))
            sys.stdout.flush()
            raise typer.Exit(error.exit_code)
        except StdoutLost:
            _drop_stdout()  # stdout cannot take the error either: it goes to stderr
    _say_error(error)
    raise typer.Exit(error.exit_code) from None


def _say_error(error: HrcplanError) -> None:
    from rich.markup import escape

    if isinstance(error, StdoutLost):
        _drop_stdout()
        if error.reader_left:
            return
    with contextlib.suppress(OSError):  # a stderr that cannot take it: the exit code says it
        _console(stderr=True).print(f"[bold red]error:[/] {escape(str(error))}", markup=True,
                                    soft_wrap=True)


def _planner(planner: str, planner_cmd: str | None, timeout: float, seed: int,
             keep: Path | None = None, numbered: bool = True) -> Planner:
    """The planner the options name; ``keep``: a directory for its files (a run's
    plans each in ``plan-N/`` when ``numbered``)."""
    from hrcplan.pipeline import planner_named
    from hrcplan.planners import CommandTemplate, Options

    if planner_cmd is None:
        _check_planner(planner)
    return planner_named(planner if planner_cmd is None else CommandTemplate(planner_cmd),
                         Options(timeout_s=timeout, seed=seed), keep=keep, numbered=numbered)


def _check_planner(planner: str) -> None:
    if planner not in PLANNER_NAMES:
        raise InputError(f"--planner: unknown planner {planner!r}; choose one of "
                         f"{', '.join(PLANNER_NAMES)}, or give --planner-cmd")


def _settings(no_model: bool, sensing: Sensing | None, max_replans: int, seed: int,
              sensor: SensorModel | None = None) -> Settings:
    """A run's settings from its options; ``--no-model`` is ``--sensing none``."""
    from hrcplan.controller import Settings

    if no_model and sensing not in (None, Sensing.NONE):
        raise InputError(f"--no-model is --sensing none; it contradicts --sensing "
                         f"{sensing.value}: give one of them")
    return Settings(sensing=Sensing.NONE if no_model else sensing or Sensing.PERFECT,
                    max_replans=max_replans, seed=seed, sensor=sensor or SensorModel())


def _save_run(out: Path | None, run: Run | None) -> dict[str, Any]:
    """The run as JSON, kept in ``out``/run.json if both are given."""
    from hrcplan.files import write_whole
    from hrcplan.report import dumps, run_json

    data = {} if run is None else run_json(run)
    if out is not None and run is not None:
        write_whole(out / "run.json", dumps(data) + "\n")
    return data


def _complete_planner(incomplete: str) -> list[str]:
    return [name for name in PLANNER_NAMES if name.startswith(incomplete)]


PlannerOpt = Annotated[str, typer.Option(
    "--planner", "-p", help=f"Planner: {', '.join(PLANNER_NAMES)}.",
    autocompletion=_complete_planner)]
PlannerCmdOpt = Annotated[Optional[str], typer.Option(  # noqa: UP045
    "--planner-cmd", help="Your own POPF/OPTIC-compatible planner, as a command with the words "
    "DOMAIN and PROBLEM, e.g. 'optic-clp DOMAIN PROBLEM'. Overrides --planner.")]
TimeoutOpt = Annotated[float, typer.Option("--timeout", min=0.1, max=MAX_TIMEOUT_S,
                                           callback=_number,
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
    "--sensor-sigma", min=0.0, max=1e6, callback=_number,
    help="Noisy sensing: the noise's standard deviation.")]
DelayOpt = Annotated[float, typer.Option(
    "--sensor-delay", min=0.0, max=1e6, callback=_number,
    help="Noisy sensing: how late a reading arrives.")]
DropOpt = Annotated[float, typer.Option(
    "--sensor-drop", min=0.0, max=0.99, callback=_number,
    help="Noisy sensing: the share of readings lost.")]
PlannerSeedOpt = Annotated[int, typer.Option("--seed", min=0, max=2**31 - 1,
                                             help="The planner's random seed.")]
RunOutOpt = Annotated[Optional[Path], typer.Option(  # noqa: UP045
    "--out", help="Keep run.json and each plan's planner files (plan-N/) in this directory.")]
FilterSigmaOpt = Annotated[float, typer.Option(
    "--sensor-sigma", min=0.0, max=1e6, callback=_number,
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
MaxReplansOpt = Annotated[int, typer.Option(
    "--max-replans", min=0, help="The run fails when it needs more replans than this.")]


@app.command()
def render(
    scenario: ScenarioArg,
    state: StateOpt = None,
    classical: Annotated[bool, typer.Option(
        "--classical", help="Render for the domain's classical twin (precomputed costs).")] = False,
    output: Annotated[Optional[Path], typer.Option(  # noqa: UP045
        "--output", "-o", help="Write the problem to this file instead of printing it.")] = None,
    verbose: VerboseOpt = 0,
) -> None:
    """Print (or write) the PDDL problem of a scenario and agent state."""
    from hrcplan.domain import scenario_domain
    from hrcplan.files import write_whole
    from hrcplan.render import render_problem
    from hrcplan.scenario import load_scenario

    with _reported(verbose=verbose):
        loaded = load_scenario(scenario, state)
        text = render_problem(loaded, scenario_domain(loaded), classical=classical)
        if output is None:
            _console().out(text, end="")
        else:
            write_whole(output, text)


@app.command()
def plan(
    scenario: ScenarioArg,
    state: StateOpt = None,
    planner: PlannerOpt = DEFAULT_PLANNER,
    planner_cmd: PlannerCmdOpt = None,
    timeout: TimeoutOpt = 30.0,
    seed: SeedOpt = 1,
    json_output: JsonOpt = False,
    out: Annotated[Optional[Path], typer.Option(  # noqa: UP045
        "--out", help="Keep the domain, problem, raw planner output and plan in this directory."
    )] = None,
    gantt: Annotated[Optional[Path], typer.Option(  # noqa: UP045
        "--gantt", help="Draw the plan as a Gantt chart in this file (.png, .svg or .pdf)."
    )] = None,
    verbose: VerboseOpt = 0,
) -> None:
    """Plan a scenario with a real planner, validate the plan with VAL and show it."""
    from hrcplan.files import check_chart_path
    from hrcplan.pipeline import solve
    from hrcplan.report import plan_json, print_plan
    from hrcplan.scenario import load_scenario

    with _reported(json_output, planner_cmd or planner, verbose=verbose):
        check_chart_path(gantt, "--gantt")
        loaded = load_scenario(scenario, state)
        result = solve(loaded, _planner(planner, planner_cmd, timeout, seed, out, False))
        result.solved()  # no plan: why, as the command's error
        if gantt is not None:
            from hrcplan.gantt import draw_plan

            draw_plan(result.plan, [a.name for a in loaded.agents],
                      f"{loaded.name}: plan from {result.planner}, cost {round(result.cost, 2):g}",
                      gantt)
        if json_output:
            _print_json(plan_json(result, loaded))
        else:
            print_plan(_console(), result, loaded)


@app.command()
def simulate(
    scenario: ScenarioArg,
    state: StateOpt = None,
    timeline: Annotated[Optional[Path], typer.Option(  # noqa: UP045
        "--timeline", help="Timeline YAML of state-change events, or a shipped timeline's "
        "name, e.g. paper-distracted.")] = None,
    seed: SeedOpt = 1,
    no_model: NoModelOpt = False,
    sensing: SensingOpt = None,
    sigma: SigmaOpt = SensorModel.sigma,
    delay: DelayOpt = SensorModel.delay,
    drop: DropOpt = SensorModel.drop,
    max_replans: MaxReplansOpt = DEFAULT_MAX_REPLANS,
    planner: PlannerOpt = DEFAULT_PLANNER,
    planner_cmd: PlannerCmdOpt = None,
    timeout: TimeoutOpt = 30.0,
    json_output: JsonOpt = False,
    gantt: Annotated[Optional[Path], typer.Option(  # noqa: UP045
        "--gantt", help="Draw the run as a Gantt chart in this file (.png, .svg or .pdf).")] = None,
    out: RunOutOpt = None,
    verbose: VerboseOpt = 0,
) -> None:
    """Simulate executing a scenario while agents' states change, replanning as needed."""
    from hrcplan.files import check_chart_path
    from hrcplan.report import print_run
    from hrcplan.scenario import load_scenario
    from hrcplan.simulate import simulate as run_simulation

    with _reported(json_output, planner_cmd or planner, verbose=verbose):
        check_chart_path(gantt, "--gantt")
        loaded = load_scenario(scenario, state)
        events = _timeline(timeline, loaded)
        chosen = _planner(planner, planner_cmd, timeout, seed, out)
        settings = _settings(no_model, sensing, max_replans, seed,
                             SensorModel(sigma=sigma, delay=delay, drop=drop))
        run = run_simulation(loaded, events, chosen, settings)
        data = _save_run(out, run)
        if gantt is not None:
            from hrcplan.gantt import draw_run

            draw_run(run, gantt)
        if json_output:
            _print_json(data)
        else:
            print_run(_console(), run, loaded)


def _timeline(path: Path | None, scenario: Scenario) -> Timeline:
    """The timeline file's events (none without one)."""
    from hrcplan.domain import scenario_domain
    from hrcplan.timeline import Timeline, load_timeline

    return Timeline() if path is None else \
        load_timeline(path, scenario, scenario_domain(scenario).actions)


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


@app.command()
def run(
    scenario: ScenarioArg,
    state: StateOpt = None,
    planner: PlannerOpt = DEFAULT_PLANNER,
    planner_cmd: PlannerCmdOpt = None,
    timeout: TimeoutOpt = 30.0,
    seed: PlannerSeedOpt = 1,
    no_model: NoModelOpt = False,
    sensing: SensingOpt = None,
    sigma: FilterSigmaOpt = SensorModel.sigma,
    max_replans: MaxReplansOpt = DEFAULT_MAX_REPLANS,
    clock: ClockOpt = Clock.VIRTUAL,
    time_scale: Annotated[float, typer.Option(
        "--time-scale", min=1e-3, max=1e6, callback=_number,
        help="Wall clock: time units per second (20 runs a 50-unit move in 2.5 s).")] = 1.0,
    world: WorldOpt = None,
    out: RunOutOpt = None,
    verbose: VerboseOpt = 0,
) -> None:
    """Run the plan controller live: JSON lines with a world on stdin/stdout (or --world).

    The controller's messages go to stdout (and to the world), diagnostics to stderr.
    With --sensing estimated the world's state messages are observations beside the
    outcomes; with noisy they are a sensor's readings, filtered.
    """
    from hrcplan.controller import Controller
    from hrcplan.scenario import load_scenario

    with _reported(verbose=verbose):
        settings = _settings(no_model, sensing, max_replans, seed, SensorModel(sigma=sigma))
        loaded = load_scenario(scenario, state)
        wall = WallClock(time_scale) if clock is Clock.WALL else None
        controller = Controller(loaded, _planner(planner, planner_cmd, timeout, seed, out),
                                settings, clock=wall)
        _drive_live(controller, world, wall, out)


def _drive_live(controller: Controller, world: str | None, wall: WallClock | None,
                out: Path | None) -> None:
    """``run``'s loop: the controller against the world over the protocol, until the run
    ends; SIGTERM and Ctrl-C end it as a failure. The run is kept in ``out``."""
    from hrcplan.live import drive
    from hrcplan.report import command_note
    from hrcplan.worlds.remote import connect

    errors = _console(stderr=True)

    def note(command: Command) -> None:
        text = command_note(command)
        if text is not None:
            errors.print(text, markup=False, soft_wrap=True)

    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        with connect(world, note) as remote:
            drive(controller, remote, wall)
    except KeyboardInterrupt:
        errors.print("interrupted: the run ended as a failure", soft_wrap=True)
        raise typer.Exit(130) from None
    finally:
        signal.signal(signal.SIGTERM, previous)
        _save_run(out, controller.result() if controller.end is not None else None)


@app.command("world")
def world_command(
    scenario: ScenarioArg,
    state: StateOpt = None,
    timeline: Annotated[Optional[Path], typer.Option(  # noqa: UP045
        "--timeline", help="Timeline YAML of state-change events, or a shipped timeline's "
        "name.")] = None,
    seed: Annotated[int, typer.Option("--seed", min=0, max=2**31 - 1,
                                      help="Seed of the outcome draws.")] = 1,
    sensor: Annotated[bool, typer.Option(
        "--sensor", help="Report the state through the noisy sensor (--sensing noisy in "
        "simulate), not as it is.")] = False,
    sigma: SigmaOpt = SensorModel.sigma,
    delay: DelayOpt = SensorModel.delay,
    drop: DropOpt = SensorModel.drop,
    verbose: VerboseOpt = 0,
) -> None:
    """Be the simulated world of hrcplan run: the protocol on stdin/stdout, virtual clock.

    hrcplan run SCENARIO --seed N --world 'hrcplan world SCENARIO --seed N' makes the
    same run as hrcplan simulate SCENARIO --seed N.
    """
    from hrcplan.scenario import load_scenario
    from hrcplan.worlds.remote import serve
    from hrcplan.worlds.simulated import SimulatedWorld

    errors = _console(stderr=True)
    with _reported(verbose=verbose):
        loaded = load_scenario(scenario, state)
        events = _timeline(timeline, loaded)
        model = SensorModel(sigma=sigma, delay=delay, drop=drop) if sensor else None
        try:
            serve(SimulatedWorld(loaded, events, seed, model), sys.stdin.fileno(),
                  sys.stdout.fileno(),
                  lambda text: errors.print(f"hrcplan world: {text}", markup=False,
                                             soft_wrap=True))
        except KeyboardInterrupt:
            raise typer.Exit(130) from None


@app.command()
def serve(
    scenario: ScenarioArg,
    state: StateOpt = None,
    host: Annotated[str, typer.Option(
        "--host", help="The address to listen on. The default lets only this machine in; "
        "another address opens the console to the network.")] = "127.0.0.1",
    port: Annotated[int, typer.Option(
        "--port", min=0, max=65535, help="The port (0: any free one; the URL printed says "
        "which).")] = 8765,
    planner: PlannerOpt = DEFAULT_PLANNER,
    planner_cmd: PlannerCmdOpt = None,
    timeout: TimeoutOpt = 30.0,
    seed: PlannerSeedOpt = 1,
    no_model: NoModelOpt = False,
    sensing: Annotated[Optional[Sensing], typer.Option(  # noqa: UP045
        "--sensing", help="What the controller makes of the operator's state reports: "
        "perfect (default: they are the state), none (the baseline: recorded, not sensed), "
        "estimated (observations for a belief that also learns from outcomes) or noisy "
        "(readings of a noisy sensor, filtered).")] = None,
    max_replans: MaxReplansOpt = DEFAULT_MAX_REPLANS,
    robot: Annotated[str, typer.Option(
        "--robot", help="simulated: each robot action succeeds after its duration; bridge: a "
        "robot bridge connected to /ws sends the robots' done messages.")] = "simulated",
    time_scale: Annotated[float, typer.Option(
        "--time-scale", min=1e-3, max=1e6, callback=_number,
        help="Time units per second of the wall clock (20 runs a 50-unit move in 2.5 s).")
    ] = 1.0,
    out: RunOutOpt = None,
    verbose: VerboseOpt = 0,
) -> None:
    """Serve the operator console: the plan controller live, in the browser.

    The page (at /) shows the plan as it runs; the operator reports the humans' state
    and whether their actions succeeded (a Wizard-of-Oz session). /ws speaks the
    protocol of hrcplan run. The run starts when the first page (or bridge) connects;
    Ctrl-C stops the server.
    """
    from hrcplan.controller import Controller
    from hrcplan.scenario import load_scenario
    from hrcplan.serve import OperatorClock, Robots

    with _reported(verbose=verbose):
        if robot not in {r.value for r in Robots}:
            raise InputError(f"--robot: {robot!r} is not one of simulated, bridge")
        settings = _settings(no_model, sensing, max_replans, seed)
        loaded = load_scenario(scenario, state)
        controller = Controller(loaded, _planner(planner, planner_cmd, timeout, seed, out),
                                settings, clock=OperatorClock(time_scale))
        _serve_console(controller, Robots(robot), host, port, out)


def _serve_console(controller: Controller, robots: Robots, host: str, port: int,
                   out: Path | None) -> None:
    """``serve``'s server, until Ctrl-C; the run is kept in ``out``."""
    from hrcplan.serve import Address, ConsoleWorld, bind
    from hrcplan.serve import serve as serve_console

    world = ConsoleWorld(controller, robots,
                         lambda text: _console(stderr=True).print(text, markup=False,
                                                                   soft_wrap=True))
    sock = bind(Address(host, port))

    def started(address: Address) -> None:
        _console().print(f"hrcplan console for {controller.scenario.name}: {address.url()}  "
                         "(Ctrl-C stops it)", soft_wrap=True)

    try:
        serve_console(world, sock, host, started)
    except KeyboardInterrupt:
        raise typer.Exit(130) from None
    finally:
        _console(stderr=True).print("the console server stopped", soft_wrap=True)
        _save_run(out, controller.result() if controller.end is not None else None)


@app.command("examples")
def examples_command(json_output: JsonOpt = False, verbose: VerboseOpt = 0) -> None:
    """List the scenarios, timelines, grids and domains hrcplan ships: a command that
    takes such a file takes its name too (hrcplan plan paper)."""
    from hrcplan.examples import examples, examples_json, examples_table

    with _reported(json_output, verbose=verbose):
        if json_output:
            _print_json(examples_json(examples()))
        else:
            _console().print(examples_table(examples()))


sweep_app = typer.Typer(
    help="Many seeded runs: the paper's Table I and Figure 5, and general grids.",
    context_settings={"help_option_names": ["-h", "--help"]},
    rich_markup_mode=None,
    no_args_is_help=True,
)
app.add_typer(sweep_app, name="sweep")

RunsOpt = Annotated[int, typer.Option("--runs", min=1, max=MAX_RUNS, help="Runs per case / point.")]
WorkersOpt = Annotated[int, typer.Option(
    "--workers", min=1, help="Runs at once (processes); default: all cores.")]
ExecutorOpt = Annotated[str, typer.Option(
    "--executor", help="local (processes on this machine) or dask (a Dask cluster).")]
SchedulerOpt = Annotated[Optional[str], typer.Option(  # noqa: UP045
    "--scheduler", help="Dask scheduler address for --executor dask, e.g. tcp://host:8786.")]
NoCacheOpt = Annotated[bool, typer.Option(
    "--no-cache", help="Solve every planning problem anew (results are the same).")]
CacheDirOpt = Annotated[Optional[Path], typer.Option(  # noqa: UP045
    "--cache-dir", help="Plan cache directory; default OUT/cache. Several sweeps may share it.")]
ResumeOpt = Annotated[bool, typer.Option(
    "--resume", help="Complete an interrupted sweep in --out: run only what is missing.")]


def _shipped_scenario(path: Path) -> Path:
    """A sweep's scenario option as its runs record it: the shipped scenario it names, if
    no such file is where the command runs (the default's path, or a name)."""
    from hrcplan.examples import Kind, given_or_shipped

    return given_or_shipped(path, Kind.SCENARIO)


ScenarioOpt = Annotated[Path, typer.Option(
    "--scenario", callback=_shipped_scenario, help="The scenario of the experiment: a path, "
    "or a shipped scenario's name (hrcplan examples).")]
HumanOpt = Annotated[Optional[str], typer.Option(  # noqa: UP045
    "--human", help="The human the experiment is about (default: the scenario's only one).")]
CPUS = os.cpu_count() or 1


def _run_specs(specs: list[RunSpec], out: Path, how: Execution, config: dict[str, Any],
               resume: bool) -> list[dict[str, Any]]:
    """Run a sweep with a progress bar on stderr; Ctrl-C keeps what finished."""
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    from hrcplan.sweep import RUNS_FILE, open_results, results_lock, run_sweep

    errors = _console(stderr=True)
    _held.enter_context(results_lock(out))  # until the command ends: its files too
    done = open_results(out, config, resume)
    if resume and not done:
        errors.print(f"note: {out} held no finished runs; running the whole sweep",
                     soft_wrap=True, markup=False)
    try:
        with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                      TimeElapsedColumn(), TimeRemainingColumn(), console=errors) as progress:
            task = progress.add_task(f"{config['kind']} runs", total=len(specs))

            def report(done: int, total: int) -> None:
                progress.update(task, completed=done, total=total)

            return run_sweep(specs, out, how, done, report)
    except (KeyboardInterrupt, Terminated) as e:
        runs = out / RUNS_FILE
        kept = len(runs.read_bytes().splitlines()) if runs.exists() else 0
        how_stopped = "interrupted" if isinstance(e, KeyboardInterrupt) else "terminated"
        errors.print(f"{how_stopped}: {kept} finished runs are kept in {runs}; run the same "
                     "command with --resume to complete the sweep", soft_wrap=True,
                     markup=False)
        if isinstance(e, Terminated):
            raise
        raise typer.Exit(130) from None


def _publish(out: Path, files: dict[str, str], data: dict[str, Any], table: Table,
             json_output: bool, drawn: tuple[str, ...] = ()) -> None:
    """Write a sweep's result files (each whole), then show its table or JSON."""
    from hrcplan.files import write_whole

    for name, text in files.items():
        write_whole(out / name, text)
    if json_output:
        _print_json(data)
    else:
        _console().print(table)
        _console().print(f"results in {out}: {', '.join([*drawn, *files])}", soft_wrap=True,
                         markup=False)


def _experiment_scenario(path: Path, option: str) -> Scenario:
    """An experiment's scenario: a path relative to where the command runs, or a shipped
    scenario's name."""
    from hrcplan.examples import Kind, exists, names
    from hrcplan.scenario import load_scenario

    if not path.is_absolute() and not exists(path):
        raise InputError(f"{path}: no such file in {Path.cwd()}; give {option} a path, or "
                         f"the name of a shipped scenario: {names(Kind.SCENARIO)} "
                         "(hrcplan examples)")
    return load_scenario(path)


def _execution(workers: int, executor: str, scheduler: str | None, no_cache: bool,
               cache_dir: Path | None, out: Path) -> Execution:
    from hrcplan.files import make_dir
    from hrcplan.sweep import Execution

    if cache_dir is not None and not no_cache:  # named: it must serve, not be passed over
        make_dir(cache_dir)
        if not os.access(cache_dir, os.W_OK | os.X_OK):
            raise OutputError(f"--cache-dir {cache_dir}: cannot write in this directory; "
                              "give one you can write in, or --no-cache")
    cache = None if no_cache else (cache_dir or out / "cache")
    return Execution(workers, executor, scheduler, cache)


def _plan_cache(how: Execution) -> PlanCache | None:
    """The sweep's plan cache, for the plans its specs are drawn from."""
    from hrcplan.cache import PlanCache

    return PlanCache(how.cache_dir) if how.cache_dir else None


@sweep_app.command("table1")
def sweep_table1(
    runs: RunsOpt = 40,
    seed: SeedOpt = 1,
    workers: WorkersOpt = CPUS,
    executor: ExecutorOpt = "local",
    scheduler: SchedulerOpt = None,
    planner: PlannerOpt = DEFAULT_PLANNER,
    timeout: TimeoutOpt = 30.0,
    scenario: ScenarioOpt = Path("problems/paper.yaml"),
    human: HumanOpt = None,
    drop: Annotated[bool, typer.Option(
        "--drop/--no-drop", help="In case 1 the human puts down what it holds when it stops "
        "contributing (an addition to the paper).")] = True,
    change_window: Annotated[Optional[str], typer.Option(  # noqa: UP045
        "--change-window", help="Case 1's change times are drawn uniformly from START:END "
        "(simulated time); default 0 to the nominal plan's makespan.")] = None,
    extended: Annotated[bool, typer.Option(
        "--extended", help="Add cases 1c/2c (the state estimated from action outcomes) and "
        "1d/2d (a noisy sensor), on the same draws.")] = False,
    no_cache: NoCacheOpt = False,
    cache_dir: CacheDirOpt = None,
    resume: ResumeOpt = False,
    json_output: JsonOpt = False,
    out: Annotated[Path, typer.Option("--out", help="Results directory.")] = Path("out/table1"),
) -> None:
    """The paper's Table I: cases 1a/1b (human stops contributing) and 2a/2b (varying
    contribution), without (a) and with (b) the agent-state model."""
    from hrcplan.experiments import CASES, EXTENDED, human_of, parse_window, table1_specs
    from hrcplan.report import dumps, table1_csv, table1_json, table1_table
    from hrcplan.sweep import aggregate, grouped, rows_csv

    with _reported(json_output, planner):
        _check_planner(planner)
        loaded = _experiment_scenario(scenario, "--scenario")
        agents = [a.name for a in loaded.agents]
        window = parse_window(change_window) if change_window is not None else None
        who = human_of(loaded, human)
        how = _execution(workers, executor, scheduler, no_cache, cache_dir, out)
        specs = table1_specs(scenario, runs, seed, planner, timeout, drop, window, extended,
                             who, _plan_cache(how))
        config = {"kind": "table1", "scenario": str(scenario.resolve()), "human": who,
                  "runs": runs,
                  "seed": seed, "planner": planner, "timeout": timeout, "drop": drop,
                  "change_window": list(window) if window else None,
                  **({"extended": True} if extended else {})}
        rows = _run_specs(specs, out, how, config, resume)
        groups = grouped(rows)
        table = {case: aggregate(groups[case], agents)
                 for case in (EXTENDED if extended else CASES)}
        data = table1_json(table, agents, who)
        _publish(out, {"table1.csv": table1_csv(table, agents, who),
                       "table1.json": dumps(data) + "\n",
                       "runs.csv": rows_csv(rows, agents)},
                 data, table1_table(table, agents, who), json_output)


@sweep_app.command("fig5")
def sweep_fig5(
    costs: Annotated[str, typer.Option(
        "--costs", help="Motivation costs: START:STOP[:STEP] or a list, e.g. 0,5,10.")] = "0:12",
    runs: RunsOpt = 10,
    seed: SeedOpt = 1,
    workers: WorkersOpt = CPUS,
    executor: ExecutorOpt = "local",
    scheduler: SchedulerOpt = None,
    planner: PlannerOpt = DEFAULT_PLANNER,
    timeout: TimeoutOpt = 30.0,
    scenario: ScenarioOpt = Path("problems/paper.yaml"),
    human: HumanOpt = None,
    no_cache: NoCacheOpt = False,
    cache_dir: CacheDirOpt = None,
    resume: ResumeOpt = False,
    json_output: JsonOpt = False,
    out: Annotated[Path, typer.Option("--out", help="Results directory.")] = Path("out/fig5"),
) -> None:
    """The paper's Figure 5: the human's motivation cost raised early in the run to each
    value; the share of actions allocated to the human, as data and a PNG plot."""
    from hrcplan.experiments import draw_fig5, fig5_points, fig5_specs, human_of, parse_costs
    from hrcplan.report import dumps, fig5_table, points_csv
    from hrcplan.sweep import rows_csv

    with _reported(json_output, planner):
        _check_planner(planner)
        values = parse_costs(costs)
        loaded = _experiment_scenario(scenario, "--scenario")
        agents = [a.name for a in loaded.agents]
        who = human_of(loaded, human)
        specs = fig5_specs(scenario, values, runs, seed, planner, timeout, human=who)
        config = {"kind": "fig5", "scenario": str(scenario.resolve()), "human": who,
                  "costs": values,
                  "runs": runs, "seed": seed, "planner": planner, "timeout": timeout}
        how = _execution(workers, executor, scheduler, no_cache, cache_dir, out)
        rows = _run_specs(specs, out, how, config, resume)
        points = fig5_points(rows, agents, who)
        draw_fig5(points, out / "fig5.png", who)
        data = {"points": points}
        _publish(out, {"fig5.csv": points_csv(points), "fig5.json": dumps(data) + "\n",
                       "runs.csv": rows_csv(rows, agents)}, data, fig5_table(points, who),
                 json_output, drawn=("fig5.png",))


@sweep_app.command("sensing")
def sweep_sensing(
    runs: RunsOpt = 20,
    seed: SeedOpt = 1,
    workers: WorkersOpt = CPUS,
    executor: ExecutorOpt = "local",
    scheduler: SchedulerOpt = None,
    planner: PlannerOpt = DEFAULT_PLANNER,
    timeout: TimeoutOpt = 30.0,
    scenario: ScenarioOpt = Path("problems/paper.yaml"),
    no_cache: NoCacheOpt = False,
    cache_dir: CacheDirOpt = None,
    resume: ResumeOpt = False,
    json_output: JsonOpt = False,
    out: Annotated[Path, typer.Option("--out", help="Results directory.")] = Path("out/sensing"),
) -> None:
    """Noisy sensing on Table I's case-2 draws: success and replans against the sensor's
    sigma and delay, and the controller's error over time in one case-2 run (sensing.png)."""
    from hrcplan.report import dumps, points_csv, points_table
    from hrcplan.sensing_experiments import (
        draw_sensing,
        estimator_error,
        sensor_points,
        sensor_specs,
    )
    from hrcplan.sweep import rows_csv

    with _reported(json_output, planner):
        _check_planner(planner)
        loaded = _experiment_scenario(scenario, "--scenario")
        agents = [a.name for a in loaded.agents]
        specs = sensor_specs(scenario, runs, seed, planner, timeout)
        config = {"kind": "sensing", "scenario": str(scenario.resolve()), "runs": runs,
                  "seed": seed, "planner": planner, "timeout": timeout}
        how = _execution(workers, executor, scheduler, no_cache, cache_dir, out)
        rows = _run_specs(specs, out, how, config, resume)
        points = sensor_points(rows, agents)
        errors = {mode.value: estimator_error(scenario, seed, planner, timeout, mode)
                  for mode in (Sensing.ESTIMATED, Sensing.NOISY)}
        draw_sensing(points, errors, out / "sensing.png")
        data = {"points": points, "error_over_time": errors}
        _publish(out, {"sensing.csv": points_csv(points), "sensing.json": dumps(data) + "\n",
                       "runs.csv": rows_csv(rows, agents)}, data, points_table(points),
                 json_output, drawn=("sensing.png",))


@sweep_app.command("interaction")
def sweep_interaction(
    runs: RunsOpt = 40,
    seed: SeedOpt = 1,
    workers: WorkersOpt = CPUS,
    executor: ExecutorOpt = "local",
    scheduler: SchedulerOpt = None,
    planner: PlannerOpt = "lpg",
    timeout: TimeoutOpt = 30.0,
    scenario: ScenarioOpt = Path("problems/paper.yaml"),
    interact: Annotated[Path, typer.Option(
        "--interact", callback=_shipped_scenario,
        help="The same task in a domain with interaction actions.")
    ] = Path("problems/paper-interact.yaml"),
    no_cache: NoCacheOpt = False,
    cache_dir: CacheDirOpt = None,
    resume: ResumeOpt = False,
    json_output: JsonOpt = False,
    out: Annotated[Path, typer.Option("--out", help="Results directory.")] = Path(
        "out/interaction"),
) -> None:
    """Reallocation alone against reallocation plus interaction (encourage, explain), on
    Table I's case-2 draws with the model: success, makespan, the human's share. The
    default planner is LPG: Kairos' temporal search counts actions, not costs."""
    from hrcplan.experiments import human_of
    from hrcplan.report import dumps, interaction_table, points_csv
    from hrcplan.sensing_experiments import interaction_points, interaction_specs
    from hrcplan.sweep import rows_csv

    with _reported(json_output, planner):
        _check_planner(planner)
        loaded = _experiment_scenario(scenario, "--scenario")
        _experiment_scenario(interact, "--interact")
        agents = [a.name for a in loaded.agents]
        specs = interaction_specs(scenario, interact, runs, seed, planner, timeout)
        config = {"kind": "interaction", "scenario": str(scenario.resolve()),
                  "interact": str(interact.resolve()), "runs": runs, "seed": seed,
                  "planner": planner, "timeout": timeout}
        how = _execution(workers, executor, scheduler, no_cache, cache_dir, out)
        rows = _run_specs(specs, out, how, config, resume)
        points = interaction_points(rows, human_of(loaded))
        data = {"points": points}
        _publish(out, {"interaction.csv": points_csv(points),
                       "interaction.json": dumps(data) + "\n",
                       "runs.csv": rows_csv(rows, agents)}, data, interaction_table(points),
                 json_output)


@sweep_app.command("grid")
def sweep_grid(
    config_file: Annotated[Path, typer.Argument(
        help="Sweep config YAML (see the README), or a shipped grid's name, e.g. sensitivity.")],
    workers: WorkersOpt = CPUS,
    executor: ExecutorOpt = "local",
    scheduler: SchedulerOpt = None,
    no_cache: NoCacheOpt = False,
    cache_dir: CacheDirOpt = None,
    resume: ResumeOpt = False,
    json_output: JsonOpt = False,
    out: Annotated[Path, typer.Option("--out", help="Results directory.")] = Path("out/grid"),
) -> None:
    """A general sweep: scenarios x every combination of the varied parameters x runs."""
    from hrcplan.experiments import grid_points, grid_specs
    from hrcplan.report import dumps, points_csv, points_table
    from hrcplan.sweep import rows_csv

    with _reported(json_output):
        how = _execution(workers, executor, scheduler, no_cache, cache_dir, out)
        specs, config = grid_specs(config_file, _plan_cache(how))
        rows = _run_specs(specs, out, how, config, resume)
        agents = sorted({a for r in rows for a in r["assigned"]})
        points = grid_points(specs, rows, agents)
        data = {"points": points}
        _publish(out, {"points.csv": points_csv(points), "points.json": dumps(data) + "\n",
                       "runs.csv": rows_csv(rows, agents)}, data, points_table(points),
                 json_output)


class Terminated(SystemExit):
    """SIGTERM or SIGHUP: the command unwinds, and exits 128 + the signal's number."""


def _terminated(signum: int, frame: object) -> None:
    # Not loaded, or still loading (a signal as the command starts): no planner is running.
    end_running_planners = getattr(sys.modules.get("hrcplan.process"), "end_running_planners",
                                   None)
    if end_running_planners is not None:
        end_running_planners()
    raise Terminated(128 + signum)  # unwinds: sweep workers are ended on the way out


def main() -> None:
    """Entry point of the ``hrcplan`` console script."""
    for name in ("SIGTERM", "SIGHUP"):  # SIGHUP: the terminal closed
        if hasattr(signal, name):
            signal.signal(getattr(signal, name), _terminated)
    from hrcplan.prctl import become_subreaper

    become_subreaper()
    sys.stdout = _Answers(sys.stdout)
    try:
        try:
            only(app, sys.argv[1:])()
        finally:
            sys.stdout.flush()  # here, where a failure can be reported, not at exit
    except StdoutLost as e:  # a command's answer, or its --help, that stdout cannot take
        _say_error(e)
        raise SystemExit(e.exit_code) from None
    except KeyboardInterrupt:  # while Typer builds the command: a command reports its own
        with contextlib.suppress(OSError):
            sys.stderr.write("interrupted\n")
        raise SystemExit(130) from None


def only(whole: typer.Typer, args: list[str]) -> typer.Typer:
    """``whole`` with only the command ``args`` name, or all of it if they name none.

    Typer builds every command's options before it runs one; a command line names one,
    and building the others would take about a tenth of `hrcplan plan`'s own time.
    """
    name = args[0] if args else ""
    one = copy.copy(whole)
    one.registered_commands = [c for c in whole.registered_commands
                               if _command_name(c) == name]
    one.registered_groups = [g for g in whole.registered_groups if g.name == name]
    return one if one.registered_commands or one.registered_groups else whole


def _command_name(command: typer.models.CommandInfo) -> str:
    assert command.callback is not None
    return command.name or command.callback.__name__.lower().replace("_", "-")

