"""The command line's sweeps: ``hrcplan sweep table1 | fig5 | sensing | interaction | grid``
(hrcplan.cli registers them; the options every command shares are in hrcplan.command_line).

Every sweep takes the same options for where its runs go (--workers, --executor,
--scheduler) and for its results (--no-cache, --cache-dir, --resume, --json,
-v, --out); they are declared once here and added to each command by ``command``.
"""

from __future__ import annotations

import functools
import inspect
import os
import typing
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Optional

import typer

from hrcplan.clock import DispatchMode
from hrcplan.command_line import (
    DEFAULT_PLANNER,
    DispatchOpt,
    DurationNoiseOpt,
    JsonOpt,
    PlannerOpt,
    SeedOpt,
    Terminated,
    TimeoutOpt,
    VerboseOpt,
    check_planner,
    console,
    held,
    print_json,
    reported,
)
from hrcplan.errors import InputError, OutputError
from hrcplan.sensing import Sensing

# What a command needs is imported in its body, so that `--help` starts with Typer alone.
if TYPE_CHECKING:
    from rich.console import RenderableType

    from hrcplan.cache import PlanCache
    from hrcplan.scenario import Scenario
    from hrcplan.sweep import Execution, Row, RunSpec
    from hrcplan.sweep.row import Draw

MAX_RUNS = 100_000
"""The most --runs a sweep takes: beyond, building its runs alone would take minutes."""
CPUS = os.cpu_count() or 1

sweep_app = typer.Typer(
    help="Many seeded runs: the paper's Table I and Figure 5, and general grids.",
    context_settings={"help_option_names": ["-h", "--help"]},
    rich_markup_mode=None,
    no_args_is_help=True,
)

RunsOpt = Annotated[int, typer.Option("--runs", min=1, max=MAX_RUNS, help="Runs per case / point.")]
WorkersOpt = Annotated[int, typer.Option(
    "--workers", min=1, help="Runs at once (processes); default: all cores.")]
ExecutorOpt = Annotated[str, typer.Option(
    "--executor", help="local (processes on this machine) or dask (a Dask cluster).")]
SchedulerOpt = Annotated[Optional[str], typer.Option(  # noqa: UP045 (Typer reads Optional)
    "--scheduler", help="Dask scheduler address for --executor dask, e.g. tcp://host:8786.")]
NoCacheOpt = Annotated[bool, typer.Option(
    "--no-cache", help="Solve every planning problem anew (results are the same).")]
CacheDirOpt = Annotated[Optional[Path], typer.Option(  # noqa: UP045
    "--cache-dir", help="Plan cache directory; default OUT/cache. Several sweeps may share it.")]
ResumeOpt = Annotated[bool, typer.Option(
    "--resume", help="Complete an interrupted sweep in --out: run only what is missing.")]
OutOpt = Annotated[Optional[Path], typer.Option(  # noqa: UP045
    "--out", help="Results directory; default out/KIND for the paper's scenario, "
    "out/KIND-NAME for another (NAME: its file's name, or the grid config's).",
    show_default=False)]


def _shipped_scenario(path: Path) -> Path:
    """A sweep's scenario option as its runs record it: the shipped scenario it names, if
    no such file is where the command runs (the default's path, or a name)."""
    from hrcplan.examples import Kind, given_or_shipped

    return given_or_shipped(path, Kind.SCENARIO)


ScenarioOpt = Annotated[Path, typer.Option(
    "--scenario", callback=_shipped_scenario, help="The scenario of the experiment: a path, "
    "or a shipped scenario's name (hrcplan examples).")]
HumanOpt = Annotated[Optional[list[str]], typer.Option(  # noqa: UP045
    "--human", help="The human the experiment is about (default: the scenario's only one); "
    "repeated: each run's event hits one of them, drawn from the run's seed.")]
HumansOpt = Annotated[Optional[str], typer.Option(  # noqa: UP045
    "--humans", help="all: every human of the scenario, as --human repeated.")]
PAPER = Path("problems/paper.yaml")
BREAKDOWNS = ("level", "component", "window")
"""What table1's --by breaks the cases down by (hrcplan.science.LABELS)."""


def _cost_model(value: str | None) -> str | None:
    from hrcplan.costs import COST_MODELS

    if value is not None and value not in COST_MODELS:
        raise typer.BadParameter(f"{value!r}: choose one of {', '.join(COST_MODELS)}")
    return value


def _breakdown(value: str | None) -> str | None:
    if value is not None and value not in BREAKDOWNS:
        raise typer.BadParameter(f"{value!r}: choose one of {', '.join(BREAKDOWNS)}")
    return value


@dataclass(frozen=True)
class Common:
    """The options every sweep takes: where its runs go, its results, and what it says
    on stderr (-v)."""

    workers: int
    executor: str
    scheduler: str | None
    no_cache: bool
    cache_dir: Path | None
    resume: bool
    json_output: bool
    verbose: int
    out: Path


def _option(name: str, annotation: object, default: object) -> inspect.Parameter:
    return inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, annotation=annotation,
                             default=default)


EXECUTION = (("workers", WorkersOpt, CPUS), ("executor", ExecutorOpt, "local"),
             ("scheduler", SchedulerOpt, None))
"""The options for where runs go, in their place in each command's options."""
RESULTS = (("no_cache", NoCacheOpt, False), ("cache_dir", CacheDirOpt, None),
           ("resume", ResumeOpt, False), ("json_output", JsonOpt, False),
           ("verbose", VerboseOpt, 0))
"""The options for the results, last (with --out)."""


def command(name: str, out: Path) -> Callable[[Callable[..., None]], Callable[..., None]]:
    """Register a sweep ``name`` whose function takes ``common: Common`` where the
    execution options go in its --help, and its own options around; the results' options
    (--out defaulting to ``out``) come last."""

    def register(function: Callable[..., None]) -> Callable[..., None]:
        hints = typing.get_type_hints(function, include_extras=True)
        own = [p.replace(annotation=hints[p.name], kind=inspect.Parameter.KEYWORD_ONLY)
               for p in inspect.signature(function).parameters.values()]
        at = [p.name for p in own].index("common")
        shared = [n for n, _, _ in (*EXECUTION, *RESULTS)] + ["out"]

        @functools.wraps(function)
        def run(**options: object) -> None:
            if options["out"] is None:
                options["out"] = default_out(out, options.get("scenario",
                                                               options.get("config_file")))
            common = Common(**{n: options.pop(n) for n in shared})  # type: ignore[arg-type]
            function(common=common, **options)

        parameters = [*own[:at], *(_option(*o) for o in EXECUTION), *own[at + 1:],
                      *(_option(*o) for o in RESULTS), _option("out", OutOpt, None)]
        run.__signature__ = inspect.Signature(parameters)  # type: ignore[attr-defined]
        run.__annotations__ = {p.name: p.annotation for p in parameters}
        sweep_app.command(name)(run)
        return function

    return register


def default_out(kind: Path, source: object) -> Path:
    """A sweep's results directory when --out is not given: ``kind`` (out/KIND) for the
    paper's scenario, out/KIND-NAME for another scenario or a grid config, so that two
    scenarios' sweeps do not meet in one directory."""
    from hrcplan.examples import Kind, shipped

    if not isinstance(source, Path) or source.resolve() == shipped(PAPER, Kind.SCENARIO):
        return kind
    return kind.with_name(f"{kind.name}-{source.stem}")


@command("table1", out=Path("out/table1"))
def sweep_table1(
    runs: RunsOpt = 40,
    seed: SeedOpt = 1,
    common: Common = ...,  # type: ignore[assignment]
    planner: PlannerOpt = DEFAULT_PLANNER,
    timeout: TimeoutOpt = 30.0,
    scenario: ScenarioOpt = PAPER,
    human: HumanOpt = None,
    humans: HumansOpt = None,
    drop: Annotated[bool, typer.Option(
        "--drop/--no-drop", help="In case 1 the human puts down what it holds when it stops "
        "contributing (an addition to the paper).")] = True,
    change_window: Annotated[Optional[str], typer.Option(  # noqa: UP045
        "--change-window", help="Case 1's change times are drawn uniformly from START:END "
        "(simulated time); default 0 to the nominal plan's makespan.")] = None,
    extended: Annotated[bool, typer.Option(
        "--extended", help="Add cases 1c/2c (the state estimated from action outcomes) and "
        "1d/2d (a noisy sensor), on the same draws.")] = False,
    dispatch: DispatchOpt = DispatchMode.LINKS,
    duration_noise: DurationNoiseOpt = 0.0,
    cost_model: Annotated[Optional[str], typer.Option(  # noqa: UP045
        "--cost-model", callback=_cost_model, help="How state values become costs, "
        "replacing the scenario's: linear (the paper's) or expected (the expected failed "
        "attempts); on the same draws.")] = None,
    by: Annotated[Optional[str], typer.Option(  # noqa: UP045
        "--by", callback=_breakdown, help="Also print the cases broken down by the drawn "
        "level, component or window (case 1's change time, in bins of 10).")] = None,
) -> None:
    """The paper's Table I: cases 1a/1b (human stops contributing) and 2a/2b (varying
    contribution), without (a) and with (b) the agent-state model."""
    from hrcplan.costs import CostModel
    from hrcplan.experiments import CASES, EXTENDED, parse_window, table1_specs

    with reported(common.json_output, planner, common.verbose):
        check_planner(planner)
        loaded = _experiment_scenario(scenario, "--scenario")
        agents = [a.name for a in loaded.agents]
        window = parse_window(change_window) if change_window is not None else None
        who = _humans(loaded, human, humans)
        how = _execution(common)
        mapping = CostModel(cost_model) if cost_model is not None else None
        specs = table1_specs(scenario, runs, seed, planner, timeout, drop, window, extended,
                             who, _plan_cache(how), duration_noise, dispatch.value, mapping)
        config = {"kind": "table1", "scenario": str(scenario.resolve()),
                  **_humans_config(who), "runs": runs,
                  "seed": seed, "planner": planner, "timeout": timeout, "drop": drop,
                  "change_window": list(window) if window else None,
                  **({"extended": True} if extended else {}),
                  **({"duration_noise": duration_noise} if duration_noise else {}),
                  **({"dispatch": dispatch.value} if dispatch is not DispatchMode.LINKS
                     else {}),
                  **({"cost_model": cost_model} if cost_model is not None else {})}
        rows = _run_specs(specs, common, how, config)
        _table1_results(common, rows, {s.key: s.draw for s in specs},
                        EXTENDED if extended else CASES, agents, who, by)


def _table1_results(common: Common, rows: Sequence[Row], draws: Mapping[str, Draw | None],
                    cases: Sequence[str], agents: list[str], who: tuple[str, ...],
                    by: str | None) -> None:
    """Table I's files (table1.csv, table1.json with the paired comparisons, levels.csv,
    levels.png) and tables."""
    from rich.console import Group

    from hrcplan.report import (
        breakdown_table,
        levels_csv,
        paired_table,
        table1_csv,
        table1_json,
        table1_table,
        timing_table,
    )
    from hrcplan.science import analysed, breakdown, draw_levels
    from hrcplan.sweep import grouped, summarize
    from hrcplan.teams import team_shares

    groups = grouped(rows)
    table = {case: summarize([r.tally for r in groups[case]], agents) for case in cases}
    team = {case: team_shares(groups[case], who) for case in cases} if len(who) > 1 else None
    data = analysed(table1_json(table, agents, who, team),
                    {case: groups[case] for case in cases}, agents, who)
    ordered = {case: groups[case] for case in cases}
    draw_levels(breakdown(ordered, draws, who, "level"), common.out / "levels.png")
    shown = [table1_table(table, agents, who, team), paired_table(data),
             timing_table(data, agents)]
    if by is not None:
        shown.append(breakdown_table(breakdown(ordered, draws, who, by), by))
    _publish(common, "table1", table1_csv(table, agents, who, team), data, rows, agents,
             Group(*shown), drawn=("levels.png",),
             extra={"levels.csv": levels_csv(breakdown(ordered, draws, who, "levels"))})


@command("fig5", out=Path("out/fig5"))
def sweep_fig5(
    costs: Annotated[str, typer.Option(
        "--costs", help="Motivation costs: START:STOP[:STEP] or a list, e.g. 0,5,10.")] = "0:12",
    runs: RunsOpt = 10,
    seed: SeedOpt = 1,
    common: Common = ...,  # type: ignore[assignment]
    planner: PlannerOpt = DEFAULT_PLANNER,
    timeout: TimeoutOpt = 30.0,
    scenario: ScenarioOpt = PAPER,
    human: HumanOpt = None,
    humans: HumansOpt = None,
) -> None:
    """The paper's Figure 5: the human's motivation cost raised early in the run to each
    value; the share of actions allocated to the human, as data and a PNG plot."""
    from hrcplan.experiments import draw_fig5, fig5_points, fig5_specs, parse_costs
    from hrcplan.report import fig5_table, points_csv

    with reported(common.json_output, planner, common.verbose):
        check_planner(planner)
        values = parse_costs(costs)
        loaded = _experiment_scenario(scenario, "--scenario")
        agents = [a.name for a in loaded.agents]
        who = _humans(loaded, human, humans)
        specs = fig5_specs(scenario, values, runs, seed, planner, timeout, human=who)
        config = {"kind": "fig5", "scenario": str(scenario.resolve()), **_humans_config(who),
                  "costs": values,
                  "runs": runs, "seed": seed, "planner": planner, "timeout": timeout}
        rows = _run_specs(specs, common, _execution(common), config)
        points = fig5_points(rows, agents, who)
        draw_fig5(points, common.out / "fig5.png", who)
        data = [p.to_json() for p in points]
        _publish(common, "fig5", points_csv(data), {"points": data}, rows, agents,
                 fig5_table(points, who), drawn=("fig5.png",))


@command("sensing", out=Path("out/sensing"))
def sweep_sensing(
    runs: RunsOpt = 20,
    seed: SeedOpt = 1,
    common: Common = ...,  # type: ignore[assignment]
    planner: PlannerOpt = DEFAULT_PLANNER,
    timeout: TimeoutOpt = 30.0,
    scenario: ScenarioOpt = PAPER,
) -> None:
    """Noisy sensing on Table I's case-2 draws: success and replans against the sensor's
    sigma and delay, and the controller's error over time in one case-2 run (sensing.png)."""
    from hrcplan.report import points_csv, points_table
    from hrcplan.sensing_experiments import (
        draw_sensing,
        estimator_error,
        sensor_points,
        sensor_specs,
    )

    with reported(common.json_output, planner, common.verbose):
        check_planner(planner)
        loaded = _experiment_scenario(scenario, "--scenario")
        agents = [a.name for a in loaded.agents]
        specs = sensor_specs(scenario, runs, seed, planner, timeout)
        config = {"kind": "sensing", "scenario": str(scenario.resolve()), "runs": runs,
                  "seed": seed, "planner": planner, "timeout": timeout}
        rows = _run_specs(specs, common, _execution(common), config)
        points = sensor_points(rows, agents)
        errors = {mode.value: estimator_error(scenario, seed, planner, timeout, mode)
                  for mode in (Sensing.ESTIMATED, Sensing.NOISY)}
        draw_sensing(points, errors, common.out / "sensing.png")
        data = [p.to_json() for p in points]
        _publish(common, "sensing", points_csv(data),
                 {"points": data, "error_over_time": errors}, rows, agents,
                 points_table(points), drawn=("sensing.png",))


@command("interaction", out=Path("out/interaction"))
def sweep_interaction(
    runs: RunsOpt = 40,
    seed: SeedOpt = 1,
    common: Common = ...,  # type: ignore[assignment]
    planner: PlannerOpt = "lpg",
    timeout: TimeoutOpt = 30.0,
    scenario: ScenarioOpt = PAPER,
    interact: Annotated[Path, typer.Option(
        "--interact", callback=_shipped_scenario,
        help="The same task in a domain with interaction actions.")
    ] = Path("problems/paper-interact.yaml"),
) -> None:
    """Reallocation alone against reallocation plus interaction (encourage, explain), on
    Table I's case-2 draws with the model: success, makespan, the human's share. The
    default planner is LPG: Kairos' temporal search counts actions, not costs."""
    from hrcplan.report import interaction_table, points_csv
    from hrcplan.sensing_experiments import interaction_points, interaction_specs
    from hrcplan.teams import human_of

    with reported(common.json_output, planner, common.verbose):
        check_planner(planner)
        loaded = _experiment_scenario(scenario, "--scenario")
        _experiment_scenario(interact, "--interact")
        agents = [a.name for a in loaded.agents]
        specs = interaction_specs(scenario, interact, runs, seed, planner, timeout)
        config = {"kind": "interaction", "scenario": str(scenario.resolve()),
                  "interact": str(interact.resolve()), "runs": runs, "seed": seed,
                  "planner": planner, "timeout": timeout}
        rows = _run_specs(specs, common, _execution(common), config)
        points = interaction_points(rows, human_of(loaded))
        data = [p.to_json() for p in points]
        _publish(common, "interaction", points_csv(data), {"points": data}, rows, agents,
                 interaction_table(points))


@command("grid", out=Path("out/grid"))
def sweep_grid(
    config_file: Annotated[Path, typer.Argument(
        help="Sweep config YAML (see the manual's file formats), or a shipped grid's name, "
        "e.g. sensitivity.")],
    common: Common = ...,  # type: ignore[assignment]
) -> None:
    """A general sweep: scenarios x every combination of the varied parameters x runs."""
    from hrcplan.experiments import grid_points, grid_specs
    from hrcplan.report import points_csv, points_table
    from hrcplan.sweep.stats import Point

    with reported(common.json_output, verbose=common.verbose):
        how = _execution(common)
        specs, config = grid_specs(config_file, _plan_cache(how))
        rows = _run_specs(specs, common, how, config)
        agents = sorted({a for r in rows for a in r.tally.assigned})
        humans = config.get("humans")
        data = grid_points(specs, [r.to_json() for r in rows], agents, humans)
        # The table shows each point's agents' shares; the team's are in the files.
        _publish(common, "points", points_csv(data), {"points": data}, rows, agents,
                 points_table([Point.from_json({k: v for k, v in p.items() if k != "team"})
                               for p in data]))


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


def _humans(scenario: Scenario, names: Sequence[str] | None, every: str | None
            ) -> tuple[str, ...]:
    """The humans --human (repeated) or --humans all name; an experiment about one who
    can perform no action is refused (hrcplan.check.refuse_idle)."""
    from hrcplan.check import refuse_idle
    from hrcplan.teams import humans_of, parse_humans

    who = humans_of(scenario, names or (), every is not None and parse_humans(every))
    for name in who:
        refuse_idle(scenario, name)
    return who


def _humans_config(humans: Sequence[str]) -> dict[str, object]:
    """What a sweep's config records of its humans: ``human``, as before several could be
    named, or ``humans``."""
    return {"human": humans[0]} if len(humans) == 1 else {"humans": list(humans)}


def _execution(common: Common) -> Execution:
    from hrcplan.files import make_dir
    from hrcplan.sweep import Execution

    cache_dir = common.cache_dir
    if cache_dir is not None and not common.no_cache:  # named: it must serve, not be passed over
        make_dir(cache_dir)
        if not os.access(cache_dir, os.W_OK | os.X_OK):
            raise OutputError(f"--cache-dir {cache_dir}: cannot write in this directory; "
                              "give one you can write in, or --no-cache")
    cache = None if common.no_cache else (cache_dir or common.out / "cache")
    return Execution(common.workers, common.executor, common.scheduler, cache)


def _plan_cache(how: Execution) -> PlanCache | None:
    """The sweep's plan cache, for the plans its specs are drawn from."""
    from hrcplan.cache import PlanCache

    return PlanCache(how.cache_dir) if how.cache_dir else None


def _run_specs(specs: list[RunSpec], common: Common, how: Execution,
               config: Mapping[str, object]) -> list[Row]:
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

    errors, out = console(stderr=True), common.out
    held.enter_context(results_lock(out))  # until the command ends: its files too
    done = open_results(out, config, common.resume)
    if common.resume and not done:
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


def _publish(common: Common, name: str, csv: str, data: Mapping[str, object],
             rows: Sequence[Row], agents: Sequence[str], table: RenderableType,
             drawn: tuple[str, ...] = (), extra: Mapping[str, str] | None = None) -> None:
    """Write a sweep's results, each file whole: NAME.csv, NAME.json (``data``), runs.csv
    and ``extra`` (by name); then show its table, or its JSON."""
    from hrcplan.files import write_whole
    from hrcplan.report import dumps
    from hrcplan.sweep import rows_csv

    files = {f"{name}.csv": csv, f"{name}.json": dumps(data) + "\n",
             "runs.csv": rows_csv(rows, agents), **(extra or {})}
    for file, text in files.items():
        write_whole(common.out / file, text)
    if common.json_output:
        print_json(dict(data))
    else:
        console().print(table)
        console().print(f"results in {common.out}: {', '.join([*drawn, *files])}",
                         soft_wrap=True, markup=False)
