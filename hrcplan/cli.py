"""The command line: Typer commands only; the work happens in the pipeline modules.

The options and error handling the commands share are in hrcplan.command_line; the
sweeps' commands in hrcplan.cli_sweep."""

from __future__ import annotations

import contextlib
import copy
import gc
import signal
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Optional

import typer

from hrcplan import __version__
from hrcplan.cli_domain import register as register_domain_commands
from hrcplan.cli_sweep import sweep_app
from hrcplan.clock import Clock, DispatchMode, WallClock
from hrcplan.command_line import (
    DEFAULT_MAX_REPLANS,
    DEFAULT_PLANNER,
    AllowHostOpt,
    Answers,
    ClockOpt,
    ConditionOpt,
    ConsoleSensingOpt,
    ConsoleTimeScaleOpt,
    DelayOpt,
    DispatchOpt,
    DropOpt,
    DurationNoiseOpt,
    FilterSigmaOpt,
    HostOpt,
    JsonOpt,
    MaxReplansOpt,
    NoModelOpt,
    ParticipantOpt,
    PlanFormatOpt,
    PlannerCmdOpt,
    PlannerOpt,
    PlannerSeedOpt,
    PortOpt,
    ReplayOpt,
    RobotDurationNoiseOpt,
    RobotOpt,
    RunOutOpt,
    ScenarioArg,
    SeedOpt,
    SensingOpt,
    SessionsOpt,
    SigmaOpt,
    StateOpt,
    Terminated,
    TimeoutOpt,
    VerboseOpt,
    WorldOpt,
    check_planner,
    console,
    log_to_stderr,
    number,
    print_json,
    reported,
    say_error,
    untrusted_note,
)
from hrcplan.errors import InputError, StdoutLost
from hrcplan.sensing import Sensing, SensorModel

# What a command needs is imported in its body, so that `--help` starts with Typer
# alone, and the planning commands without the sweep machinery and the plotting.
if TYPE_CHECKING:

    import socket

    from hrcplan.consoleapp import Replay
    from hrcplan.controller import Controller, Run, Settings
    from hrcplan.messages import Command
    from hrcplan.pipeline import Planner
    from hrcplan.scenario import Scenario
    from hrcplan.serve import ConsoleWorld, Robots
    from hrcplan.timeline import Timeline

app = typer.Typer(
    help="Human-robot collaborative task planning that anticipates failures.",
    context_settings={"help_option_names": ["-h", "--help"]},
    # Typer's rich help costs more start-up (rich, markdown-it, pygments) than the rest
    # of `hrcplan --help` together; its plain help says the same.
    rich_markup_mode=None,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
)


def _version(value: bool) -> None:
    if value:
        console().print(f"hrcplan {__version__}")
        raise typer.Exit()


@app.callback()
def main_options(
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True,
                                          help="Show the version and exit.")] = False,
    verbose: VerboseOpt = 0,
) -> None:
    """Plan and simulate human-robot collaboration with agent-state action costs."""
    log_to_stderr(verbose)


def _planner(planner: str, planner_cmd: str | None, timeout: float, seed: int,
             keep: Path | None = None, numbered: bool = True,
             plan_format: str = "popf") -> Planner:
    """The planner the options name (``plan_format``: --planner-cmd's); ``keep``: a
    directory for its files (a run's plans each in ``plan-N/`` when ``numbered``)."""
    from hrcplan.pipeline import planner_named
    from hrcplan.planners import CommandTemplate, Options, PlanFormat

    if planner_cmd is None:
        check_planner(planner)
    chosen = planner if planner_cmd is None else \
        CommandTemplate(planner_cmd, PlanFormat(plan_format))
    return planner_named(chosen, Options(timeout_s=timeout, seed=seed), keep=keep,
                         numbered=numbered)


def _settings(no_model: bool, sensing: Sensing | None, max_replans: int, seed: int,
              sensor: SensorModel | None = None,
              dispatch: DispatchMode = DispatchMode.LINKS) -> Settings:
    """A run's settings from its options; ``--no-model`` is ``--sensing none``."""
    from hrcplan.controller import Settings

    if no_model and sensing not in (None, Sensing.NONE):
        raise InputError(f"--no-model is --sensing none; it contradicts --sensing "
                         f"{sensing.value}: give one of them")
    return Settings(sensing=Sensing.NONE if no_model else sensing or Sensing.PERFECT,
                    max_replans=max_replans, seed=seed, sensor=sensor or SensorModel(),
                    dispatch=dispatch)


def _save_run(out: Path | None, run: Run | None) -> dict[str, object]:
    """The run as JSON, kept in ``out``/run.json if both are given."""
    from hrcplan.files import write_whole
    from hrcplan.report import dumps, run_json

    data = {} if run is None else run_json(run)
    if out is not None and run is not None:
        write_whole(out / "run.json", dumps(data) + "\n")
    return data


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

    with reported(verbose=verbose):
        loaded = load_scenario(scenario, state)
        text = render_problem(loaded, scenario_domain(loaded), classical=classical)
        if output is None:
            console().out(text, end="")
        else:
            write_whole(output, text)


@app.command()
def plan(
    scenario: ScenarioArg,
    state: StateOpt = None,
    planner: PlannerOpt = DEFAULT_PLANNER,
    planner_cmd: PlannerCmdOpt = None,
    plan_format: PlanFormatOpt = "popf",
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

    with reported(json_output, planner_cmd or planner, verbose=verbose):
        check_chart_path(gantt, "--gantt")
        loaded = load_scenario(scenario, state)
        planning = _planner(planner, planner_cmd, timeout, seed, out, False, plan_format)
        result = solve(loaded, planning)
        result.solved()  # no plan: why, as the command's error
        if gantt is not None:
            from hrcplan.gantt import draw_plan

            draw_plan(result.plan, [a.name for a in loaded.agents],
                      f"{loaded.name}: plan from {result.planner}, cost {round(result.cost, 2):g}",
                      gantt)
        if json_output:
            print_json(plan_json(result, loaded))
        else:
            print_plan(console(), result, loaded)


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
    dispatch: DispatchOpt = DispatchMode.LINKS,
    duration_noise: DurationNoiseOpt = 0.0,
    robot_duration_noise: RobotDurationNoiseOpt = 0.0,
    planner: PlannerOpt = DEFAULT_PLANNER,
    planner_cmd: PlannerCmdOpt = None,
    plan_format: PlanFormatOpt = "popf",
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
    from hrcplan.simulate import DurationNoise
    from hrcplan.simulate import simulate as run_simulation

    with reported(json_output, planner_cmd or planner, verbose=verbose):
        check_chart_path(gantt, "--gantt")
        loaded = load_scenario(scenario, state)
        events = _timeline(timeline, loaded)
        chosen = _planner(planner, planner_cmd, timeout, seed, out, plan_format=plan_format)
        settings = _settings(no_model, sensing, max_replans, seed,
                             SensorModel(sigma=sigma, delay=delay, drop=drop), dispatch)
        run = run_simulation(loaded, events, chosen, settings,
                             durations=DurationNoise(duration_noise, robot_duration_noise))
        data = _save_run(out, run)
        if gantt is not None:
            from hrcplan.gantt import draw_run

            draw_run(run, gantt)
        if json_output:
            print_json(data)
        else:
            print_run(console(), run, loaded)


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
    plan_format: PlanFormatOpt = "popf",
    timeout: TimeoutOpt = 30.0,
    seed: PlannerSeedOpt = 1,
    no_model: NoModelOpt = False,
    sensing: SensingOpt = None,
    sigma: FilterSigmaOpt = SensorModel.sigma,
    max_replans: MaxReplansOpt = DEFAULT_MAX_REPLANS,
    dispatch: DispatchOpt = DispatchMode.LINKS,
    clock: ClockOpt = Clock.VIRTUAL,
    time_scale: Annotated[float, typer.Option(
        "--time-scale", min=1e-3, max=1e6, callback=number,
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

    with reported(verbose=verbose):
        settings = _settings(no_model, sensing, max_replans, seed, SensorModel(sigma=sigma),
                             dispatch)
        loaded = load_scenario(scenario, state)
        wall = WallClock(time_scale) if clock is Clock.WALL else None
        controller = Controller(loaded, _planner(planner, planner_cmd, timeout, seed, out,
                                                    plan_format=plan_format),
                                settings, clock=wall)
        _drive_live(controller, world, wall, out)


def _drive_live(controller: Controller, world: str | None, wall: WallClock | None,
                out: Path | None) -> None:
    """``run``'s loop: the controller against the world over the protocol, until the run
    ends; SIGTERM and Ctrl-C end it as a failure. The run is kept in ``out``."""
    from hrcplan.live import drive
    from hrcplan.report import command_note
    from hrcplan.worlds.remote import connect

    def note(command: Command) -> None:
        text = command_note(command)
        if text is not None:
            untrusted_note(text)

    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        with connect(world, note) as remote:
            drive(controller, remote, wall)
    except KeyboardInterrupt:
        console(stderr=True).print("interrupted: the run ended as a failure", soft_wrap=True)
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
    duration_noise: DurationNoiseOpt = 0.0,
    robot_duration_noise: RobotDurationNoiseOpt = 0.0,
    verbose: VerboseOpt = 0,
) -> None:
    """Be the simulated world of hrcplan run: the protocol on stdin/stdout, virtual clock.

    hrcplan run SCENARIO --seed N --world 'hrcplan world SCENARIO --seed N' makes the
    same run as hrcplan simulate SCENARIO --seed N.
    """
    from hrcplan.scenario import load_scenario
    from hrcplan.worlds.remote import serve
    from hrcplan.worlds.simulated import DurationNoise, SimulatedWorld

    with reported(verbose=verbose):
        loaded = load_scenario(scenario, state)
        events = _timeline(timeline, loaded)
        model = SensorModel(sigma=sigma, delay=delay, drop=drop) if sensor else None
        try:
            serve(SimulatedWorld(loaded, events, seed, model,
                                 durations=DurationNoise(duration_noise, robot_duration_noise)),
                  sys.stdin.fileno(), sys.stdout.fileno(),
                  lambda text: untrusted_note(f"hrcplan world: {text}"))
        except KeyboardInterrupt:
            raise typer.Exit(130) from None


@app.command()
def serve(
    scenario: ScenarioArg,
    state: StateOpt = None,
    host: HostOpt = "127.0.0.1",
    port: PortOpt = 8765,
    allow_host: AllowHostOpt = None,
    planner: PlannerOpt = DEFAULT_PLANNER,
    planner_cmd: PlannerCmdOpt = None,
    plan_format: PlanFormatOpt = "popf",
    timeout: TimeoutOpt = 30.0,
    seed: PlannerSeedOpt = 1,
    no_model: NoModelOpt = False,
    sensing: ConsoleSensingOpt = None,
    max_replans: MaxReplansOpt = DEFAULT_MAX_REPLANS,
    dispatch: DispatchOpt = DispatchMode.LINKS,
    robot: RobotOpt = "simulated",
    time_scale: ConsoleTimeScaleOpt = 1.0,
    out: SessionsOpt = None,
    participant: ParticipantOpt = None,
    condition: ConditionOpt = None,
    replay: ReplayOpt = False,
    verbose: VerboseOpt = 0,
) -> None:
    """Serve the operator console: the plan controller live, in the browser.

    The page (at /) shows the plan as it runs; the operator reports the humans' state
    and whether their actions succeeded (a Wizard-of-Oz session). /ws speaks the
    protocol of hrcplan run. The run starts when the operator presses Start (or a
    bridge sends start); Ctrl-C stops the server.
    """
    from hrcplan.serve import Address, Robots, bind

    if replay:
        _replay_console(scenario, host, port, allow_host or [], verbose)
        return
    with reported(verbose=verbose):
        if robot not in {r.value for r in Robots}:
            raise InputError(f"--robot: {robot!r} is not one of simulated, bridge")
        settings = _settings(no_model, sensing, max_replans, seed, dispatch=dispatch)
        _planner(planner, planner_cmd, timeout, seed,  # a missing planner: before listening
                 plan_format=plan_format)
        sock = bind(Address(host, port))
        world = _console_world(scenario, state, settings,
                               (planner, planner_cmd, timeout, plan_format),
                               (Robots(robot), time_scale), out, (participant, condition))
        _serve_console(world, sock, (host, allow_host or []))


def _console_world(scenario: Path, state: Path | None, settings: Settings,
                   planner: tuple[str, str | None, float, str], how: tuple[Robots, float],
                   out: Path | None, study: tuple[str | None, str | None]) -> ConsoleWorld:
    """The console's world: its controller on the operator's clock, and with ``out`` its
    session (a new numbered folder, after rebuilding what earlier servers left)."""
    from hrcplan.examples import Kind, locate
    from hrcplan.scenario import load_scenario
    from hrcplan.serve import ConsoleWorld, OperatorClock
    from hrcplan.session import Journaled, Recorded, Session, header, prepare

    loaded = load_scenario(scenario, state)
    robots, time_scale = how
    folder = None if out is None else prepare(out, untrusted_note)
    name, command, timeout, plan_format = planner
    chosen = _planner(name, command, timeout, settings.seed, folder, plan_format=plan_format)
    session = None if folder is None else Session(folder, header(
        locate(scenario, Kind.SCENARIO), state, loaded.name, chosen.name, settings, time_scale,
        robots.value, study))
    controller = Journaled(loaded, chosen if session is None else Recorded(chosen, session),
                           settings, clock=OperatorClock(time_scale))
    return ConsoleWorld(controller, robots, untrusted_note, session)


def _replay_console(folder: Path, host: str, port: int, names: list[str], verbose: int
                    ) -> None:
    """``serve --replay``: a saved session in the console, read-only, until Ctrl-C."""
    from hrcplan.consoleapp import load_replay
    from hrcplan.serve import Address, bind

    with reported(verbose=verbose):
        replay, warning = load_replay(folder, untrusted_note)
        if warning is not None:
            untrusted_note(warning)
        _until_interrupted(replay, bind(Address(host, port)), (host, names),
                           f"hrcplan console, replaying {folder}", "read-only; Ctrl-C stops it")


def _serve_console(world: ConsoleWorld, sock: socket.socket, where: tuple[str, list[str]]
                   ) -> None:
    """``serve``'s server on ``sock`` (listening on host, answering other names too), until
    Ctrl-C; the run is kept in the world's session."""
    controller, session = world.controller, world.session
    try:
        _until_interrupted(world, sock, where, f"hrcplan console for {controller.scenario.name}",
                           "Ctrl-C stops it")
    finally:
        console(stderr=True).print("the console server stopped", soft_wrap=True)
        if session is not None:
            untrusted_note(session.finish(controller.result() if controller.end else None))


def _until_interrupted(world: ConsoleWorld | Replay, sock: socket.socket,
                       where: tuple[str, list[str]], title: str, hint: str) -> None:
    """The console's server for ``world`` (a live world or a replay) on ``sock`` until
    Ctrl-C (exit 130), its address said once it listens."""
    from hrcplan.serve import Address
    from hrcplan.serve import serve as serve_console

    host, names = where

    def started(address: Address) -> None:
        console().print(f"{title}: {address.url()}  ({hint})", soft_wrap=True)

    try:
        serve_console(world, sock, host, started, names)
    except KeyboardInterrupt:
        raise typer.Exit(130) from None


@app.command("examples")
def examples_command(json_output: JsonOpt = False, verbose: VerboseOpt = 0) -> None:
    """List the scenarios, timelines, grids and domains hrcplan ships: a command that
    takes such a file takes its name too (hrcplan plan paper)."""
    from hrcplan.examples import examples, examples_json, examples_table

    with reported(json_output, verbose=verbose):
        if json_output:
            print_json(examples_json(examples()))
        else:
            console().print(examples_table(examples()))


def _terminated(signum: int, frame: object) -> None:
    # Not loaded, or still loading (a signal as the command starts): no planner is running.
    end_running_planners = getattr(sys.modules.get("hrcplan.process"), "end_running_planners",
                                   None)
    if end_running_planners is not None:
        end_running_planners()
    raise Terminated(128 + signum)  # unwinds: sweep workers are ended on the way out


app.add_typer(sweep_app, name="sweep")  # the sweeps' commands: hrcplan.cli_sweep
register_domain_commands(app)  # check, import: hrcplan.cli_domain


def main() -> None:
    """Entry point of the ``hrcplan`` console script."""
    for name in ("SIGTERM", "SIGHUP"):  # SIGHUP: the terminal closed
        if hasattr(signal, name):
            signal.signal(getattr(signal, name), _terminated)
    from hrcplan.prctl import become_subreaper

    become_subreaper()
    sys.stdout = Answers(sys.stdout)
    try:
        try:
            only(app, sys.argv[1:])()
        finally:
            sys.stdout.flush()  # here, where a failure can be reported, not at exit
            # The process ends next. Python's last collection would walk every object
            # the command made (30 ms on this project's machine, a seventh of `plan`),
            # to free memory the system takes back anyway; frozen, they are left to it.
            gc.freeze()
    except StdoutLost as e:  # a command's answer, or its --help, that stdout cannot take
        say_error(e)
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

