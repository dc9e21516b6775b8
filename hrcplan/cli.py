"""The command line: Typer commands only; the work happens in the pipeline modules."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.console import Console

from hrcplan import __version__
from hrcplan.errors import HrcplanError, InputError
from hrcplan.files import write_whole
from hrcplan.gantt import draw_gantt
from hrcplan.pipeline import scenario_domain, solve
from hrcplan.planners import DEFAULT_PLANNER, PLANNERS, Adapter, CommandTemplate, Options
from hrcplan.render import render_problem
from hrcplan.report import dumps, error_json, plan_json, print_plan, print_run, run_json
from hrcplan.scenario import load_scenario
from hrcplan.simulate import DEFAULT_MAX_REPLANS, Settings
from hrcplan.simulate import simulate as run_simulation
from hrcplan.timeline import Timeline, load_timeline

app = typer.Typer(
    help="Human-robot collaborative task planning that anticipates failures.",
    context_settings={"help_option_names": ["-h", "--help"]},
    no_args_is_help=True,
    pretty_exceptions_enable=False,
)
console = Console(highlight=False)
errors = Console(stderr=True, highlight=False)

ScenarioArg = Annotated[Path, typer.Argument(help="Scenario YAML file, e.g. problems/paper.yaml.")]
StateOpt = Annotated[Optional[Path], typer.Option(  # noqa: UP045 (Typer reads Optional)
    "--state", help="Agent-state YAML file; replaces the scenario's own state section.")]


def _version(value: bool) -> None:
    if value:
        console.print(f"hrcplan {__version__}")
        raise typer.Exit()


@app.callback()
def main_options(
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True,
                                          help="Show the version and exit.")] = False,
) -> None:
    """Plan and simulate human-robot collaboration with agent-state action costs."""


@contextmanager
def _reported(json_output: bool = False, planner: str | None = None) -> Iterator[None]:
    """Turn hrcplan's errors into one clear line (or JSON object) and an exit code."""
    try:
        yield
    except HrcplanError as e:
        if json_output:
            console.print_json(dumps(error_json(e, planner)))
        else:
            errors.print(f"[bold red]error:[/] {e}", markup=True, soft_wrap=True)
        raise typer.Exit(e.exit_code) from None


def _adapter(planner: str, planner_cmd: str | None) -> Adapter:
    if planner_cmd:
        return CommandTemplate(planner_cmd)
    if planner not in PLANNERS:
        raise InputError(f"--planner: unknown planner {planner!r}; choose one of "
                         f"{', '.join(PLANNERS)}, or give --planner-cmd")
    return PLANNERS[planner]


def _complete_planner(incomplete: str) -> list[str]:
    return [name for name in PLANNERS if name.startswith(incomplete)]


PlannerOpt = Annotated[str, typer.Option(
    "--planner", "-p", help=f"Planner: {', '.join(PLANNERS)}.",
    autocompletion=_complete_planner)]
PlannerCmdOpt = Annotated[Optional[str], typer.Option(  # noqa: UP045
    "--planner-cmd", help="Your own POPF/OPTIC-compatible planner, as a command with the words "
    "DOMAIN and PROBLEM, e.g. 'optic-clp DOMAIN PROBLEM'. Overrides --planner.")]
TimeoutOpt = Annotated[float, typer.Option("--timeout", min=0.1,
                                           help="Planner time limit in seconds.")]
SeedOpt = Annotated[int, typer.Option("--seed", help="Random seed (planner and simulation).")]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print one JSON object instead of tables.")]


@app.command()
def render(
    scenario: ScenarioArg,
    state: StateOpt = None,
    classical: Annotated[bool, typer.Option(
        "--classical", help="Render for the domain's classical twin (precomputed costs).")] = False,
    output: Annotated[Optional[Path], typer.Option(  # noqa: UP045
        "--output", "-o", help="Write the problem to this file instead of printing it.")] = None,
) -> None:
    """Print (or write) the PDDL problem of a scenario and agent state."""
    with _reported():
        loaded = load_scenario(scenario, state)
        text = render_problem(loaded, scenario_domain(loaded), classical=classical)
        if output is None:
            console.out(text, end="")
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
) -> None:
    """Plan a scenario with a real planner, validate the plan with VAL and show it."""
    with _reported(json_output, planner_cmd or planner):
        loaded = load_scenario(scenario, state)
        adapter = _adapter(planner, planner_cmd)
        result = solve(loaded, adapter, Options(timeout_s=timeout, seed=seed), keep=out)
        if json_output:
            console.print_json(dumps(plan_json(result, loaded)))
        else:
            print_plan(console, result, loaded)


@app.command()
def simulate(
    scenario: ScenarioArg,
    state: StateOpt = None,
    timeline: Annotated[Optional[Path], typer.Option(  # noqa: UP045
        "--timeline", help="Timeline YAML of state-change events, e.g. "
        "problems/timelines/paper-distracted.yaml.")] = None,
    seed: SeedOpt = 1,
    no_model: Annotated[bool, typer.Option(
        "--no-model", help="Baseline: plan with the nominal state, replan only after a failure."
    )] = False,
    max_replans: Annotated[int, typer.Option(
        "--max-replans", min=0, help="The run fails when it needs more replans than this.")
    ] = DEFAULT_MAX_REPLANS,
    planner: PlannerOpt = DEFAULT_PLANNER,
    planner_cmd: PlannerCmdOpt = None,
    timeout: TimeoutOpt = 30.0,
    json_output: JsonOpt = False,
    gantt: Annotated[Optional[Path], typer.Option(  # noqa: UP045
        "--gantt", help="Draw the run as a Gantt chart in this PNG file.")] = None,
    out: Annotated[Optional[Path], typer.Option(  # noqa: UP045
        "--out", help="Keep run.json and each plan's planner files (plan-N/) in this directory."
    )] = None,
) -> None:
    """Simulate executing a scenario while agents' states change, replanning as needed."""
    with _reported(json_output, planner_cmd or planner):
        loaded = load_scenario(scenario, state)
        events = Timeline()
        if timeline is not None:
            events = load_timeline(timeline, loaded, scenario_domain(loaded).actions)
        adapter = _adapter(planner, planner_cmd)
        settings = Settings(model=not no_model, max_replans=max_replans, seed=seed,
                            options=Options(timeout_s=timeout, seed=seed))
        run = run_simulation(loaded, events, adapter, settings, keep=out)
        data = run_json(run)
        if out is not None:
            write_whole(out / "run.json", dumps(data) + "\n")
        if gantt is not None:
            draw_gantt(run, gantt)
        if json_output:
            console.print_json(dumps(data))
        else:
            print_run(console, run, loaded)


def main() -> None:
    """Entry point of the ``hrcplan`` console script."""
    app()


_: Callable[..., None] = main
