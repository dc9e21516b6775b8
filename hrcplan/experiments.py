"""The experiments: the paper's Table I and Figure 5, and general grids, as RunSpecs.

Each builds its list of runs (every random draw made here, from the sweep's
seed) for hrcplan.sweep to run, and reads the rows back into its tables.
"""

from __future__ import annotations

import io
import itertools
import math
import random
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, TypeAdapter

from hrcplan.cache import PlanCache
from hrcplan.check import refuse_idle
from hrcplan.clock import DispatchMode
from hrcplan.costs import CostModel
from hrcplan.errors import InputError
from hrcplan.examples import Kind, locate
from hrcplan.files import write_whole
from hrcplan.inputs import FilePath, Flag, Level, Name, Shape, between, non_empty, valid, whole
from hrcplan.pipeline import DEFAULT_PLANNER, PLANNER_NAMES, planner_named, solve
from hrcplan.planners import Options
from hrcplan.reading import MIN_MAGNITUDE, Document, cut, listing, read_document
from hrcplan.scenario import AgentKind, Scenario
from hrcplan.sensing import Sensing
from hrcplan.simulate import DEFAULT_MAX_REPLANS
from hrcplan.state import COMPONENTS, Change
from hrcplan.sweep import Inputs, Row, RunSpec, aggregate, grouped, pct, summarize
from hrcplan.sweep.row import Draw, Scalar
from hrcplan.sweep.stats import Interval
from hrcplan.teams import hit_param, named, struck, struck_human, team_shares
from hrcplan.teams import human_of as human_of  # the experiments' human, where it was
from hrcplan.timeline import Event, load_timeline

MAX_COSTS = 1000
MAX_SWEEP_RUNS = 10**6
"""The most runs a grid makes (beyond, building its runs alone would take minutes)."""
MAX_COST_VALUE = 1e6

@dataclass(frozen=True)
class PaperRow:
    """A row of the paper's Table I; pairs are human / robot."""

    success_rate: float
    replans: float
    failed_pct: float
    assigned_pct: tuple[float, float]
    succeeded_pct: tuple[float, float]


PAPER_TABLE1 = {
    "1a": PaperRow(25.00, 3.75, 44.50, (65.60, 34.40), (14.17, 85.83)),
    "1b": PaperRow(100.00, 0.93, 8.50, (31.92, 68.08), (19.03, 80.97)),
    "2a": PaperRow(37.50, 3.13, 36.75, (63.10, 36.90), (21.25, 78.75)),
    "2b": PaperRow(95.00, 1.48, 10.98, (41.18, 58.82), (27.65, 72.35)),
}
"""The paper's Table I (ROSPlan + POPF, 40 runs per case)."""
CASES = ("1a", "1b", "2a", "2b")
EXTENDED = ("1a", "1b", "1c", "1d", "2a", "2b", "2c", "2d")
"""With --extended: c the state estimated from outcomes, d through the default noisy sensor."""
SENSING_OF_CASE = {"a": "none", "b": "perfect", "c": "estimated", "d": "noisy"}


def nominal_makespan(scenario: Scenario, planner: str, options: Options,
                     cache: PlanCache | None = None) -> float:
    """The makespan of the scenario's plan as stated; ``cache``: the sweep's plan cache,
    whose runs start with this very problem."""
    return solve(scenario, planner_named(planner, options, cache=cache)).plan.makespan


def table1_specs(scenario_path: Path, runs: int, seed: int, planner: str,
                 timeout_s: float, drop: bool = True,
                 change_window: tuple[float, float] | None = None,
                 extended: bool = False, human: str | Sequence[str] | None = None,
                 cache: PlanCache | None = None, duration_noise: float = 0.0,
                 dispatch: str = "links", cost_model: CostModel | None = None
                 ) -> list[RunSpec]:
    """The paper's four cases for ``human`` (default: the scenario's only human; several:
    each run's event hits one of them, drawn, and the run's parameter ``human`` says whom);
    ``a`` without the model, ``b`` with it, on the same draws;
    ``extended`` adds ``c`` (estimated sensing) and ``d`` (noisy sensing), on them too.

    Case 1 (non-contributing human): at a time drawn uniformly over the
    nominal plan's makespan, one component drawn among knowledge, motivation
    and capacity (everywhere) goes to max_cost, so every human action fails
    from then on; with ``drop`` (an addition to the paper) the human puts down
    what it holds where it stands.
    Case 2 (varying contribution): from the start, one component drawn the
    same way is at a level drawn uniformly from 0..max_cost (whole numbers),
    so a human action fails with probability level / max_cost.
    Each run's outcome seed is drawn too; all draws come from the sweep's seed.
    ``change_window`` (start, end), in simulated time, replaces the window of
    case 1's change times (default: 0 to the nominal plan's makespan).
    ``duration_noise`` and ``dispatch``: how long human actions take, and how the
    controller dispatches (hrcplan.dispatch); each is a parameter of the runs when it is
    not the default. ``cost_model`` replaces the scenario's (a parameter of the runs
    too); the draws stay those of the scenario as written, so mappings meet the same.
    """
    inputs = Inputs.load(scenario_path)
    scenario = inputs.scenario
    humans = named(scenario, human)
    window = change_window or \
        (0.0, nominal_makespan(scenario, planner, Options(timeout_s=timeout_s, seed=seed), cache))
    specs = []
    execution = ((("duration_noise", duration_noise),) if duration_noise else ()) + \
        ((("dispatch", dispatch),) if dispatch != "links" else ())
    if cost_model is not None and cost_model is not scenario.cost_model:
        execution += (("cost_model", cost_model.value),)
        inputs = Inputs(replace(scenario, cost_model=cost_model), inputs.domain,
                        f"{inputs.digest}/{cost_model.value}")
    for i in range(runs):
        for case in CASE_DRAWS:
            event, run_seed = case_draw(case, scenario, seed, i, window, drop, humans)
            for suffix in "abcd" if extended else "ab":
                sensing = SENSING_OF_CASE[suffix] if suffix in "cd" else None
                specs.append(RunSpec(
                    key=f"{case}{suffix}/{i:04d}", group=f"{case}{suffix}",
                    scenario=str(scenario_path.resolve()), seed=run_seed,
                    model=suffix != "a", planner=planner, planner_seed=seed,
                    timeout_s=timeout_s, events=(event,), sensing=sensing, inputs=inputs,
                    duration_noise=duration_noise, dispatch=dispatch,
                    params=hit_param(humans, event) + execution, draw=drawn(i, event)))
    return sorted(specs, key=lambda s: s.key)


CASE_DRAWS = (1, 2)


def case_draw(case: int, scenario: Scenario, seed: int, i: int,
              window: tuple[float, float] = (0.0, 0.0), drop: bool = True,
              human: str | Sequence[str] | None = None) -> tuple[Event, int]:
    """Run ``i``'s draw of Table I's case 1 (its change time from ``window``) or 2
    (see table1_specs): the event of ``human`` (of one drawn among several: see struck),
    and the seed of the run's outcomes. Every experiment that uses a case uses these
    draws."""
    stream = f"table1/{seed}/case{case}/{i}"
    human, top = struck(named(scenario, human), stream), scenario.state.max_cost
    draw = random.Random(stream)
    if case == 1:
        at, component = round(draw.uniform(*window), 3), draw.choice(COMPONENTS)
        return Event(human, (Change(component, top),), at=at, drop=drop), draw.randrange(2**31)
    level, component = draw.randint(0, int(top)), draw.choice(COMPONENTS)
    return Event(human, (Change(component, float(level)),), at=0.0), draw.randrange(2**31)


def drawn(index: int, event: Event) -> Draw:
    """The draw of run ``index`` whose event is ``event`` (its first change), as its row
    records it."""
    change = event.changes[0]
    return Draw(index, change.component, change.value, event.at)


def parse_window(text: str) -> tuple[float, float]:
    """``START:END`` in simulated time, 0 <= START <= END."""
    try:
        start, end = (float(p) for p in text.split(":"))
        if not (math.isfinite(start) and math.isfinite(end) and 0 <= start <= end):
            raise ValueError
    except ValueError:
        raise InputError(f"--change-window: {text!r}; give START:END in simulated time, "
                         "0 <= START <= END (e.g. 0:120)") from None
    return start, end


def parse_costs(text: str) -> list[float]:
    """``START:STOP[:STEP]`` (inclusive, step 1 by default) or a list ``0,5,10``."""
    try:
        if ":" in text:
            start, stop, step, *rest = [*(float(p) for p in text.split(":")), 1.0]
            if not all(math.isfinite(v) for v in (start, stop, step)) or step <= 0 \
                    or stop < start or len(rest) > 1 or start < 0 \
                    or (stop - start) / step >= MAX_COSTS:
                raise ValueError
            values = [round(start + i * step, 6) for i in range(round((stop - start) / step) + 1)]
        else:
            values = [float(p) for p in text.split(",")]
        if not values or len(values) > MAX_COSTS or \
                any(not math.isfinite(v) or not 0 <= v <= MAX_COST_VALUE
                    or 0 < v < MIN_MAGNITUDE for v in values):
            raise ValueError
    except ValueError:
        raise InputError(f"--costs: {cut(text)}; give START:STOP[:STEP] (e.g. 0:12) or a list "
                         f"(e.g. 0,5,10): at most {MAX_COSTS} numbers from 0 to "
                         f"{MAX_COST_VALUE:g}") from None
    twice = sorted({v for v in values if values.count(v) > 1})
    if twice:
        raise InputError(f"--costs: {cut(text)} gives {listing([f'{v:g}' for v in twice])} more "
                         "than once; each cost is one point of the figure")
    return values


def fig5_specs(scenario_path: Path, costs: Sequence[float], runs: int, seed: int,
               planner: str, timeout_s: float, at: float = 1.0,
               human: str | Sequence[str] | None = None) -> list[RunSpec]:
    """The ``human``'s motivation raised at ``at`` (early) to each cost, with the model
    (several humans: each run's is drawn, as Table I's)."""
    inputs = Inputs.load(scenario_path)
    humans = named(inputs.scenario, human)
    specs = []
    for cost in costs:
        for i in range(runs):
            stream = f"fig5/{seed}/{cost:g}/{i}"
            run_seed = random.Random(stream).randrange(2**31)
            event = Event(struck(humans, stream), (Change("motivation", float(cost)),), at=at)
            specs.append(RunSpec(
                key=f"{cost!r}/{i:04d}", group=repr(cost), scenario=str(scenario_path.resolve()),
                seed=run_seed, planner=planner, planner_seed=seed, timeout_s=timeout_s,
                events=(event,), params=(("cost", float(cost)), *hit_param(humans, event)),
                inputs=inputs, draw=drawn(i, event)))
    return specs


@dataclass(frozen=True)
class Fig5Point:
    """A point of Figure 5: the human's share of the assigned actions at one motivation
    cost, over the whole run and in the plan of the first replan."""

    cost: float
    runs: int
    human_share_pct: float
    human_share_ci: Interval
    assigned_pct: dict[str, float]
    human_share_after_first_replan_pct: float | None
    """None: no run replanned."""
    runs_replanned: int
    success_rate: float
    success_ci: Interval
    team_share_pct: float | None = None
    """With several humans named: all of them together (the human's share is then that of
    the one each run's event hit)."""

    def to_json(self) -> dict[str, object]:
        data = asdict(self)
        if self.team_share_pct is None:  # one human: the point as before teams
            del data["team_share_pct"]
        return data


def fig5_points(rows: Sequence[Row], agents: Sequence[str],
                human: str | Sequence[str]) -> list[Fig5Point]:
    """Per cost: the human's share of assigned actions, over the run and in the first
    replan (several humans: the share of the one each run's event hit, and the team's)."""
    humans = [human] if isinstance(human, str) else list(human)
    points = []
    for members in grouped(rows).values():
        summary = summarize([r.tally for r in members], agents)
        replanned = [(r.first_replan_assigned, struck_human(r, humans)) for r in members
                     if r.first_replan_assigned]
        after_total = sum(sum(a.values()) for a, _ in replanned)
        team = team_shares(members, humans) if len(humans) > 1 else None
        points.append(Fig5Point(
            cost=members[0].number("cost"), runs=len(members),
            human_share_pct=(team.struck_assigned_pct if team
                             else summary.assigned_pct[humans[0]]),
            human_share_ci=(team.struck_assigned_ci if team
                            else summary.assigned_pct_ci[humans[0]]),
            assigned_pct=summary.assigned_pct,
            human_share_after_first_replan_pct=(
                pct(sum(a[h] for a, h in replanned), after_total) if replanned else None),
            runs_replanned=len(replanned),
            success_rate=summary.success_rate,
            success_ci=summary.success_ci,
            team_share_pct=team.team_assigned_pct if team else None,
        ))
    return points


def draw_fig5(points: Sequence[Fig5Point], path: Path, human: str | Sequence[str]) -> None:
    """Figure 5 as a PNG in ``path`` (several humans: the share of the one whose motivation
    rose, and the team's)."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    costs = [p.cost for p in points]
    fig, ax = plt.subplots(figsize=(6.5, 4))
    ax.plot(costs, [p.human_share_pct for p in points], marker="o",
            label="dispatched over the whole run")
    after = [(p.cost, p.human_share_after_first_replan_pct) for p in points
             if p.human_share_after_first_replan_pct is not None]
    if after:
        ax.plot(*zip(*after, strict=True), marker="s", linestyle="--",
                label="plan after the first replan")
    team = [(p.cost, p.team_share_pct) for p in points if p.team_share_pct is not None]
    if team:
        ax.plot(*zip(*team, strict=True), marker="^", linestyle=":",
                label=f"all the humans named ({', '.join(human)})")
    who = human if isinstance(human, str) else "the human hit"
    ax.set_xlabel(f"{who}'s motivation cost")
    ax.set_ylabel(f"actions assigned to {who} (%)")
    ax.set_ylim(-2, 100)
    ax.set_title("Share of actions allocated to the human (cf. the paper's Fig. 5)")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=120)
    plt.close(fig)
    write_whole(path, buffer.getvalue())


# -- general grids -------------------------------------------------------------------

RUN_PARAMETERS = ("model", "planner", "max_replans", "sensing", "sensor.sigma",
                  "sensor.delay", "sensor.drop", "sensor.period", "sensor.resolution",
                  "duration_noise", "dispatch")
SCENARIO_PARAMETERS = ("base_cost", "time_weight")
"""Fields of the scenario a grid may set, replacing the file's values."""
MAX_WEIGHT = 1e6
_SENSINGS = [s.value for s in Sensing]
_DISPATCHES = [d.value for d in DispatchMode]


def _adapter(check: Any) -> TypeAdapter[Any]:
    return TypeAdapter(Annotated[Any, check])


PARAMETER_VALUES: dict[str, TypeAdapter[Any]] = {
    "model": TypeAdapter(Flag),
    "sensing": _adapter(valid(lambda v: v in _SENSINGS,
                              f"{{value}}: choose from {', '.join(_SENSINGS)}")),
    "planner": _adapter(valid(lambda v: isinstance(v, str) and v in PLANNER_NAMES,
                              f"unknown planner {{value}}; choose from "
                              f"{', '.join(PLANNER_NAMES)}")),
    "duration_noise": _adapter(between(0, 2)),
    "dispatch": _adapter(valid(lambda v: v in _DISPATCHES,
                               f"{{value}}: choose from {', '.join(_DISPATCHES)}")),
    "max_replans": _adapter(valid(lambda v: type(v) is int and v >= 0,
                                  "{value}: give whole numbers from 0")),
    **{f"sensor.{field}": _adapter(between(0, 0.99 if field == "drop" else 1e6))
       for field in ("sigma", "delay", "drop", "period", "resolution")},
    **{field: _adapter(between(0, MAX_WEIGHT)) for field in SCENARIO_PARAMETERS},
    "case": _adapter(valid(lambda v: not isinstance(v, bool) and v in CASE_DRAWS,
                           "{value}: Table I's case is 1 (the human stops contributing) or "
                           "2 (a random level from the start)")),
}
"""What each parameter a grid varies takes, but a state component (AGENT.COMPONENT)."""
_LEVEL: TypeAdapter[float] = TypeAdapter(Level)


class GridFile(Shape):
    """A grid config (``hrcplan sweep grid``): its scenarios and timeline (paths relative
    to it), runs per point, the values each varied parameter takes, and the humans Table
    I's case draws hit (``all``, or names; default: each scenario's only human)."""

    scenarios: Annotated[tuple[FilePath, ...], non_empty("give at least one scenario file")]
    timeline: FilePath | None = None
    runs: Annotated[int, whole(1, 10**6)] = 10
    seed: Annotated[int, whole(0, 2**31 - 1)] = 1
    timeout: Annotated[float, between(0.1, 1e6)] = 30.0
    vary: dict[str, Annotated[list[Any], non_empty("give at least one value")]] = \
        Field(default_factory=dict)
    humans: Literal["all"] | Annotated[tuple[Name, ...], non_empty(
        "name at least one human, or give all")] | None = None


def grid_specs(config_path: Path, cache: PlanCache | None = None
               ) -> tuple[list[RunSpec], dict[str, Any]]:
    """The runs of a grid config: every combination of the ``vary`` values, ``runs`` each
    (``cache``: the sweep's plan cache, for the nominal plans of case 1's window);
    ``config_path`` is a path or a shipped grid's name."""
    doc = read_document(locate(config_path, Kind.GRID))
    grid = doc.validate(GridFile)
    loaded = _grid_scenarios(doc, grid)
    timeline = _grid_timeline(doc, grid, loaded)
    humans = {name: _grid_humans(doc, grid, inputs.scenario)
              for name, inputs in zip(grid.scenarios, loaded, strict=True)}
    for name, values in grid.vary.items():
        _check_parameter(doc, name, values, [inputs.scenario for inputs in loaded],
                         grid.humans is not None)
        if len({(type(v) is bool, v) for v in values}) < len(values):  # 1 and 1.0 are one
            raise doc.fail(("vary", name), f"a value is listed twice in {cut(values)}")
    total = len(loaded) * math.prod(len(values) for values in grid.vary.values()) * grid.runs
    if total > MAX_SWEEP_RUNS:
        raise doc.fail(("vary",), f"{total} runs (scenarios x combinations x runs), more than "
                       f"{MAX_SWEEP_RUNS}; vary fewer values, or lower runs")
    specs = [spec for name, inputs in zip(grid.scenarios, loaded, strict=True)
             for spec in _grid_runs(name, inputs, grid, timeline, cache, humans[name])]
    config = {"kind": "grid", "scenarios": list(grid.scenarios), "timeline": timeline,
              "runs": grid.runs, "seed": grid.seed, "timeout": grid.timeout,
              "vary": dict(grid.vary),
              **({"humans": {k: list(v) for k, v in humans.items()}} if grid.humans else {})}
    return specs, config


def _grid_humans(doc: Document, grid: GridFile, scenario: Scenario) -> tuple[str, ...]:
    """The humans ``grid``'s case draws hit in ``scenario`` (none named: its only one,
    checked where a case is varied)."""
    people = [a.name for a in scenario.agents if a.kind is AgentKind.HUMAN]
    if grid.humans is None:
        return ()
    if grid.humans == "all":
        if not people:
            raise doc.fail(("humans",), f"{scenario.path} has no human")
        return tuple(people)
    for i, name in enumerate(grid.humans):
        if name not in people:
            raise doc.fail(("humans", i), f"{name!r} is not a human of {scenario.path}; its "
                           f"humans: {', '.join(people) or 'none'}")
        if grid.humans.index(name) < i:
            raise doc.fail(("humans", i), f"{name!r} is listed twice")
    return grid.humans


def _grid_scenarios(doc: Document, grid: GridFile) -> list[Inputs]:
    """The grid's scenarios with their domains, read once here for every run."""
    loaded: list[Inputs] = []
    for i, name in enumerate(grid.scenarios):
        path = doc.path.parent / name
        if not path.is_file():
            raise doc.fail(("scenarios", i), f"{path}: no such file; paths are relative to "
                           "this config file")
        if path.resolve() in {inputs.scenario.path.resolve() for inputs in loaded}:
            raise doc.fail(("scenarios", i), f"{name} is listed twice")
        loaded.append(Inputs.load(path))
    return loaded


def _grid_timeline(doc: Document, grid: GridFile, loaded: Sequence[Inputs]) -> str | None:
    """The grid's timeline, resolved (workers, Dask's too, may run in another directory),
    checked up front against every scenario."""
    if grid.timeline is None:
        return None
    timeline = (doc.path.parent / grid.timeline).resolve()
    for i, inputs in enumerate(loaded):
        try:
            load_timeline(timeline, inputs.scenario, inputs.domain.actions)
        except InputError as e:  # its own file and line are in the message
            raise InputError(f"{doc.path}: timeline: does not fit scenarios[{i}] "
                             f"({grid.scenarios[i]}): {e}") from None
    return str(timeline)


def _grid_runs(name: str, inputs: Inputs, grid: GridFile, timeline: str | None,
               cache: PlanCache | None, humans: tuple[str, ...] = ()) -> list[RunSpec]:
    """The runs of one scenario of a grid: ``grid.runs`` at each point (``humans``: whom
    case draws hit; none: the scenario's only human)."""
    scenario = inputs.scenario
    path = str(scenario.path.resolve())
    window = None
    if "case" in grid.vary:  # case 1's change times: over the nominal plan of the scenario
        window = (0.0, nominal_makespan(scenario, DEFAULT_PLANNER,
                                        Options(timeout_s=grid.timeout, seed=grid.seed), cache))
    specs = []
    for combo in itertools.product(*grid.vary.values()):
        params = tuple(zip(grid.vary, combo, strict=True))
        settings = {k: v for k, v in params if k in (*RUN_PARAMETERS, "case")}
        fields = tuple((k, float(v)) for k, v in params if k in SCENARIO_PARAMETERS)
        states = tuple(_state_event(k, v) for k, v in params
                       if k not in (*RUN_PARAMETERS, *SCENARIO_PARAMETERS, "case"))
        group = " ".join([name, *(f"{k}={v}" for k, v in params)])
        for i in range(grid.runs):
            run_seed = random.Random(f"grid/{grid.seed}/{group}/{i}").randrange(2**31)
            events = states
            hit: tuple[tuple[str, Scalar], ...] = ()
            draw = Draw(i)
            if window is not None:  # Table I's draws: the same for every point
                event, run_seed = case_draw(settings["case"], scenario, grid.seed, i, window,
                                            human=humans or None)
                events, hit, draw = (*states, event), hit_param(humans, event), drawn(i, event)
            sensing = settings.get("sensing")
            specs.append(RunSpec(
                key=f"{group}/{i:04d}", group=group, scenario=path, seed=run_seed,
                model=bool(settings.get("model", True)) and sensing != "none",
                sensing=str(sensing) if sensing is not None else None,
                sensor=tuple((k.split(".")[1], float(v)) for k, v in params
                             if k.startswith("sensor.")),
                planner=str(settings.get("planner", DEFAULT_PLANNER)),
                max_replans=int(settings.get("max_replans", DEFAULT_MAX_REPLANS)),
                duration_noise=float(settings.get("duration_noise", 0.0)),
                dispatch=str(settings.get("dispatch", DispatchMode.LINKS.value)),
                planner_seed=grid.seed, timeout_s=grid.timeout, events=events,
                timeline=timeline, scenario_fields=fields,
                params=(("scenario", name), *params, *hit), inputs=inputs, draw=draw))
    return specs


def grid_points(specs: Sequence[RunSpec], rows: Sequence[dict[str, Any]],
                agents: Sequence[str], humans: Mapping[str, Sequence[str]] | None = None
                ) -> list[dict[str, Any]]:
    """Per point of the grid: what it sets, and Table I's aggregates over its runs; with
    several ``humans`` for its scenario (by name), their shares (``team``, TeamShares)."""
    params = {s.group: {k: v for k, v in s.params if k != "human"} for s in specs}
    points = []
    for group, members in grouped(rows).items():
        named = (humans or {}).get(str(params[group]["scenario"]), ())
        team = {"team": team_shares([Row.from_json(r) for r in members], named).to_json()} \
            if len(named) > 1 else {}
        points.append({**params[group], **aggregate(members, agents), **team})
    return points


def _state_event(name: str, value: Any) -> Event:
    """A varied state component is the agent's true state from the start: with the model
    the planner sees it, without it the planner keeps the scenario's nominal state."""
    agent, component, *location = name.split(".")
    return Event(agent, (Change(component, float(value), location[0] if location else None),),
                 at=0.0)


def _check_parameter(doc: Document, name: str, values: list[Any],
                     scenarios: Sequence[Scenario], humans_named: bool = False) -> None:
    """Every value of the varied ``name`` fits it, in every scenario (a case: whom its
    draws hit, which ``humans_named`` says the grid's humans do)."""
    where = ("vary", name)
    if name in PARAMETER_VALUES:
        for i in range(len(values)):
            doc.validate(PARAMETER_VALUES[name], (*where, i), where=where)
        if name == "case" and not humans_named:
            for scenario in scenarios:
                refuse_idle(scenario, human_of(scenario))
        return
    parts = name.split(".")
    if len(parts) not in (2, 3) or parts[1] not in COMPONENTS or \
            (len(parts) == 3 and parts[1] != "capacity"):
        raise doc.fail(where, "vary model, sensing, sensor.sigma (.delay, .drop, .period, "
                       ".resolution), planner, max_replans, duration_noise, dispatch, "
                       "base_cost, time_weight, case, or a "
                       "state component as AGENT.knowledge, AGENT.motivation, AGENT.capacity "
                       "or AGENT.capacity.LOCATION")
    for scenario in scenarios:
        if parts[0] not in {a.name for a in scenario.agents}:
            raise doc.fail(where, f"no agent {parts[0]!r} in {scenario.path}")
        refuse_idle(scenario, parts[0])
        if len(parts) == 3 and parts[2] not in scenario.locations:
            raise doc.fail(where, f"no location {parts[2]!r} in {scenario.path}")
        for i in range(len(values)):
            doc.validate(_LEVEL, (*where, i), {"max_cost": scenario.state.max_cost}, where)
