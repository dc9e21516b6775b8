"""Sweeps: many seeded simulated runs, in parallel, resumable, aggregated.

A sweep is a list of RunSpecs, each fully determined by its fields (the
random draws of Table I are made when the specs are built, from the sweep's
seed), so a run gives the same row whichever worker runs it and whenever.
Rows are appended to ``runs.jsonl`` as runs finish; aggregates are computed
from the rows in spec order, so they do not depend on the order runs finish.
"""

from __future__ import annotations

import csv
import hashlib
import io
import itertools
import json
import math
import os
import random
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hrcplan.cache import PlanCache
from hrcplan.errors import ExecutorError, InputError, OutputError
from hrcplan.files import make_dir, write_whole
from hrcplan.pipeline import scenario_domain, solve
from hrcplan.planners import PLANNERS, Options
from hrcplan.scenario import COMPONENTS, AgentKind, Fields, Scenario, load_scenario, read_yaml
from hrcplan.simulate import DEFAULT_MAX_REPLANS, Run, Settings, simulate
from hrcplan.timeline import Change, Event, Timeline, load_timeline

DASK_CONNECT_S = 10
MAX_COSTS = 1000
MAX_COST_VALUE = 1e6
RUNS_FILE = "runs.jsonl"
SWEEP_FILE = "sweep.json"
EXTENSIBLE = ("runs", "costs")
"""Settings a resumed sweep may change: more runs or more points add runs."""


@dataclass(frozen=True)
class RunSpec:
    """One simulated run of a sweep."""

    key: str
    group: str
    scenario: str
    seed: int
    model: bool = True
    planner: str = "kairos"
    max_replans: int = DEFAULT_MAX_REPLANS
    planner_seed: int = 1
    timeout_s: float = 30.0
    events: tuple[Event, ...] = ()
    timeline: str | None = None
    params: tuple[tuple[str, Any], ...] = ()


def execute(spec: RunSpec, cache_dir: str | None = None) -> dict[str, Any]:
    """Run one spec (in any process) and return its row.

    A planner that finds no plan, times out or crashes makes a failed run (the
    simulator records why); anything else wrong stops the sweep.
    """
    scenario = load_scenario(Path(spec.scenario))
    events = spec.events
    if spec.timeline is not None:
        loaded = load_timeline(Path(spec.timeline), scenario, scenario_domain(scenario).actions)
        events = loaded.events + events
    settings = Settings(model=spec.model, max_replans=spec.max_replans, seed=spec.seed,
                        options=Options(timeout_s=spec.timeout_s, seed=spec.planner_seed))
    cache = PlanCache(Path(cache_dir)) if cache_dir else None
    run = simulate(scenario, Timeline(events), PLANNERS[spec.planner], settings, cache=cache)
    return {"key": spec.key, "spec": spec_hash(spec), "group": spec.group,
            **dict(spec.params), "model": spec.model, "seed": spec.seed, **run_row(run)}


def spec_hash(spec: RunSpec) -> str:
    """What a run is made of, its input files' contents included: a resumed sweep
    reruns a key whose spec or inputs changed."""
    files = [spec.scenario, *([spec.timeline] if spec.timeline else [])]
    digest = hashlib.sha256(repr(spec).encode("utf-8"))
    for text in _input_texts(tuple(files)):
        digest.update(text.encode("utf-8"))
    return digest.hexdigest()[:16]


def _input_texts(files: tuple[str, ...]) -> tuple[str, ...]:
    """The texts of a run's input files and of its scenario's domain files."""
    domain = load_scenario(Path(files[0])).domain_dir
    paths = [Path(f) for f in files] + sorted(p for p in domain.iterdir() if p.is_file())
    return tuple(p.read_text(encoding="utf-8") for p in paths)


def run_row(run: Run) -> dict[str, Any]:
    after = None
    if len(run.plans) > 1:
        after = {a: sum(x.agent == a for x in run.plans[1].actions) for a in run.agents}
    return {"success": run.success, "replans": run.replans, "executed": len(run.executed),
            "failed": run.failed, "assigned": run.assigned(), "succeeded": run.succeeded(),
            "first_replan_assigned": after, "makespan": run.makespan,
            "planner_time_s": round(run.planner_time_s, 6), "ended": run.ended}


# -- running many ----------------------------------------------------------------


@dataclass(frozen=True)
class Execution:
    """Where runs go: local processes, or a Dask distributed cluster."""

    workers: int = field(default_factory=lambda: os.cpu_count() or 1)
    executor: str = "local"
    scheduler: str | None = None
    cache_dir: Path | None = None

    def __post_init__(self) -> None:
        if self.workers < 1:
            raise InputError(f"--workers: {self.workers}; give 1 or more")
        if self.executor not in ("local", "dask"):
            raise InputError(f"--executor: {self.executor!r}; use local or dask")
        if self.executor == "dask" and not self.scheduler:
            raise InputError("--executor dask needs --scheduler ADDRESS (e.g. tcp://host:8786)")


def _completed(specs: Sequence[RunSpec], how: Execution) -> Iterator[dict[str, Any]]:
    """Each spec's row, in the order the runs finish."""
    cache = str(how.cache_dir) if how.cache_dir else None
    if how.executor == "dask":
        yield from _dask_completed(specs, how, cache)
    elif how.workers == 1:
        for spec in specs:
            yield execute(spec, cache)
    else:
        with ProcessPoolExecutor(max_workers=how.workers) as pool:
            futures = [pool.submit(execute, spec, cache) for spec in specs]
            try:
                for future in as_completed(futures):
                    yield future.result()
            finally:
                for future in futures:
                    future.cancel()


def _dask_completed(specs: Sequence[RunSpec], how: Execution,
                    cache: str | None) -> Iterator[dict[str, Any]]:
    from distributed import Client
    from distributed import as_completed as dask_completed

    try:
        client = Client(how.scheduler, timeout=DASK_CONNECT_S)  # type: ignore[no-untyped-call]
    except (OSError, ValueError) as e:
        raise ExecutorError(f"--scheduler {how.scheduler}: cannot reach the Dask scheduler "
                            f"({e}); check the address and that the scheduler runs") from None
    with client:
        futures = client.map(execute, list(specs), cache_dir=cache, pure=False)
        for future in dask_completed(futures):  # type: ignore[no-untyped-call]
            yield future.result()


def open_results(out: Path, config: dict[str, Any], resume: bool) -> dict[str, dict[str, Any]]:
    """Make ``out`` ready for a sweep; return the rows an earlier run of it finished.

    ``config`` describes the sweep: a resumed sweep must have the same, and a
    directory that holds results is only reused with ``resume``.
    """
    make_dir(out)
    runs_path, config_path = out / RUNS_FILE, out / SWEEP_FILE
    if not runs_path.exists() or not runs_path.read_text(encoding="utf-8").strip():
        # Nothing finished here (a sweep that never ran a run): start afresh.
        write_whole(config_path, json.dumps(config, indent=2, sort_keys=True) + "\n")
        return {}
    if not resume:
        raise InputError(f"{out}: holds results of an earlier sweep; add --resume to "
                         "complete it, or choose another --out (or delete this directory)")
    _check_config(config_path, config)
    write_whole(config_path, json.dumps(config, indent=2, sort_keys=True) + "\n")
    return _read_rows(runs_path)


def run_sweep(specs: Sequence[RunSpec], out: Path, how: Execution,
              done: dict[str, dict[str, Any]],
              progress: Callable[[int, int], None] | None = None) -> list[dict[str, Any]]:
    """Run the specs not ``done``, appending each row to ``out`` as it finishes.

    Returns every row, in spec order.
    """
    current = {s.key: spec_hash(s) for s in specs}
    done = {k: v for k, v in done.items() if current.get(k) == v.get("spec")}
    missing = [s for s in specs if s.key not in done]
    if progress:
        progress(len(done), len(specs))
    try:
        sink = (out / RUNS_FILE).open("a", encoding="utf-8")
    except OSError as e:
        raise OutputError(f"{out / RUNS_FILE}: cannot write: {e.strerror}") from None
    with sink:
        for row in _completed(missing, how):
            sink.write(json.dumps(row) + "\n")  # one write: a whole line
            sink.flush()
            os.fsync(sink.fileno())
            done[row["key"]] = row
            if progress:
                progress(len(done), len(specs))
    return [done[s.key] for s in specs]


def _check_config(path: Path, config: dict[str, Any]) -> None:
    try:
        earlier = json.loads(path.read_text(encoding="utf-8"))
    except (FileNotFoundError, json.JSONDecodeError):
        raise InputError(f"{path}: missing or unreadable; cannot tell which sweep these "
                         "results belong to; choose another --out") from None
    now = json.loads(json.dumps(config))
    changed = sorted(k for k in set(earlier) | set(now)
                     if k not in EXTENSIBLE and earlier.get(k) != now.get(k))
    if changed:
        raise InputError(f"{path}: these results come from a sweep with other settings "
                         f"({', '.join(changed)}); use the same settings, or another --out "
                         "(or delete that directory)")


def _read_rows(path: Path) -> dict[str, dict[str, Any]]:
    """The rows already written; a last line cut off by a crash is dropped."""
    rows: dict[str, dict[str, Any]] = {}
    if not path.exists():
        return rows
    lines = path.read_text(encoding="utf-8").splitlines(keepends=True)
    kept = []
    for number, line in enumerate(lines, 1):
        try:
            row = json.loads(line)
            if not isinstance(row, dict) or "key" not in row:
                raise ValueError
        except ValueError:  # json.JSONDecodeError is one
            if number == len(lines):
                break
            raise InputError(f"{path}: line {number} is not a result row; the file was "
                             "edited or damaged; remove that line or choose another --out"
                             ) from None
        rows[row["key"]] = row
        kept.append(line if line.endswith("\n") else line + "\n")
    write_whole(path, "".join(kept))
    return rows


# -- aggregates ----------------------------------------------------------------


def aggregate(rows: Sequence[dict[str, Any]], agents: Sequence[str]) -> dict[str, Any]:
    """Table I's columns over a group of runs (percentages of actions summed over runs)."""
    n = len(rows)
    executed = sum(r["executed"] for r in rows)
    assigned = {a: sum(r["assigned"].get(a, 0) for r in rows) for a in agents}
    succeeded = {a: sum(r["succeeded"].get(a, 0) for r in rows) for a in agents}
    return {
        "runs": n,
        "success_rate": _pct(sum(r["success"] for r in rows), n),
        "replans": round(sum(r["replans"] for r in rows) / n, 2) if n else 0.0,
        "failed_pct": _pct(sum(r["failed"] for r in rows), executed),
        "assigned_pct": {a: _pct(assigned[a], sum(assigned.values())) for a in agents},
        "succeeded_pct": {a: _pct(succeeded[a], sum(succeeded.values())) for a in agents},
    }


def _pct(part: float, whole: float) -> float:
    return round(100.0 * part / whole, 2) if whole else 0.0


def grouped(rows: Iterable[dict[str, Any]]) -> dict[str, list[dict[str, Any]]]:
    groups: dict[str, list[dict[str, Any]]] = {}
    for row in rows:
        groups.setdefault(row["group"], []).append(row)
    return groups


def rows_csv(rows: Sequence[dict[str, Any]], agents: Sequence[str]) -> str:
    """One line per run; per-agent counts in their own columns."""
    buffer = io.StringIO()
    flat = []
    for row in rows:
        line = {k: v for k, v in row.items()
                if k not in ("spec", "assigned", "succeeded", "first_replan_assigned")}
        for a in agents:
            line[f"assigned_{a}"] = row["assigned"].get(a, 0)
            line[f"succeeded_{a}"] = row["succeeded"].get(a, 0)
        flat.append(line)
    columns = list(dict.fromkeys(k for line in flat for k in line))
    writer = csv.DictWriter(buffer, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    writer.writerows(flat)
    return buffer.getvalue()


# -- the paper's experiments ---------------------------------------------------------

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


def human_of(scenario: Scenario) -> str:
    humans = [a.name for a in scenario.agents if a.kind is AgentKind.HUMAN]
    if not humans:
        raise InputError(f"{scenario.path}: the paper's experiments need a human agent")
    return humans[0]


def nominal_makespan(scenario: Scenario, planner: str, options: Options) -> float:
    return solve(scenario, PLANNERS[planner], options).plan.makespan


def table1_specs(scenario_path: Path, runs: int, seed: int, planner: str,
                 timeout_s: float) -> list[RunSpec]:
    """The paper's four cases; ``a`` without the model, ``b`` with it, on the same draws.

    Case 1 (non-contributing human): at a time drawn uniformly over the
    nominal plan's makespan, one component drawn among knowledge, motivation
    and capacity (everywhere) goes to max_cost, so every human action fails
    from then on; the human puts down what it holds where it stands.
    Case 2 (varying contribution): from the start, one component drawn the
    same way is at a level drawn uniformly from 0..max_cost (whole numbers),
    so a human action fails with probability level / max_cost.
    Each run's outcome seed is drawn too; all draws come from the sweep's seed.
    """
    scenario = load_scenario(scenario_path)
    human, top = human_of(scenario), scenario.state.max_cost
    window = nominal_makespan(scenario, planner, Options(timeout_s=timeout_s, seed=seed))
    specs = []
    for i in range(runs):
        draw = random.Random(f"table1/{seed}/case1/{i}")
        at, component, run_seed = round(draw.uniform(0, window), 3), draw.choice(COMPONENTS), \
            draw.randrange(2**31)
        stop = Event(human, (Change(component, top),), at=at, drop=True)
        draw2 = random.Random(f"table1/{seed}/case2/{i}")
        level, component2, seed2 = draw2.randint(0, int(top)), draw2.choice(COMPONENTS), \
            draw2.randrange(2**31)
        vary = Event(human, (Change(component2, float(level)),), at=0.0)
        for case, event, run_seed_ in (("1", stop, run_seed), ("2", vary, seed2)):
            for suffix, model in (("a", False), ("b", True)):
                specs.append(RunSpec(
                    key=f"{case}{suffix}/{i:04d}", group=f"{case}{suffix}",
                    scenario=str(scenario_path.resolve()), seed=run_seed_, model=model,
                    planner=planner,
                    planner_seed=seed, timeout_s=timeout_s, events=(event,)))
    return sorted(specs, key=lambda s: s.key)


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
                any(not math.isfinite(v) or not 0 <= v <= MAX_COST_VALUE for v in values):
            raise ValueError
        return values
    except ValueError:
        raise InputError(f"--costs: {text!r}; give START:STOP[:STEP] (e.g. 0:12) or a list "
                         f"(e.g. 0,5,10): at most {MAX_COSTS} numbers from 0 to "
                         f"{MAX_COST_VALUE:g}") from None


def fig5_specs(scenario_path: Path, costs: Sequence[float], runs: int, seed: int,
               planner: str, timeout_s: float, at: float = 1.0) -> list[RunSpec]:
    """The human's motivation raised at ``at`` (early) to each cost, with the model."""
    scenario = load_scenario(scenario_path)
    human = human_of(scenario)
    specs = []
    for cost in costs:
        for i in range(runs):
            run_seed = random.Random(f"fig5/{seed}/{cost:g}/{i}").randrange(2**31)
            event = Event(human, (Change("motivation", float(cost)),), at=at)
            specs.append(RunSpec(
                key=f"{cost!r}/{i:04d}", group=repr(cost), scenario=str(scenario_path.resolve()),
                seed=run_seed, planner=planner, planner_seed=seed, timeout_s=timeout_s,
                events=(event,), params=(("cost", float(cost)),)))
    return specs


def fig5_points(rows: Sequence[dict[str, Any]], agents: Sequence[str],
                human: str) -> list[dict[str, Any]]:
    """Per cost: the human's share of assigned actions, over the run and in the first replan."""
    points = []
    for members in grouped(rows).values():
        summary = aggregate(members, agents)
        replanned = [r["first_replan_assigned"] for r in members if r["first_replan_assigned"]]
        after_total = sum(sum(a.values()) for a in replanned)
        points.append({
            "cost": members[0]["cost"], "runs": len(members),
            "human_share_pct": summary["assigned_pct"][human],
            "assigned_pct": summary["assigned_pct"],
            "human_share_after_first_replan_pct": (
                _pct(sum(a[human] for a in replanned), after_total) if replanned else None),
            "runs_replanned": len(replanned),
            "success_rate": summary["success_rate"],
        })
    return points


def draw_fig5(points: Sequence[dict[str, Any]], path: Path, human: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    costs = [p["cost"] for p in points]
    fig, ax = plt.subplots(figsize=(6.5, 4))
    ax.plot(costs, [p["human_share_pct"] for p in points], marker="o",
            label="dispatched over the whole run")
    after = [(p["cost"], p["human_share_after_first_replan_pct"]) for p in points
             if p["human_share_after_first_replan_pct"] is not None]
    if after:
        ax.plot(*zip(*after, strict=True), marker="s", linestyle="--",
                label="plan after the first replan")
    ax.set_xlabel(f"{human}'s motivation cost")
    ax.set_ylabel(f"actions assigned to {human} (%)")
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

GRID_FIELDS = ("scenarios", "timeline", "runs", "seed", "timeout", "vary")
RUN_PARAMETERS = ("model", "planner", "max_replans")


def grid_specs(config_path: Path) -> tuple[list[RunSpec], dict[str, Any]]:
    """The runs of a grid config: every combination of the ``vary`` values, ``runs`` each."""
    f = Fields(config_path)
    data = f.mapping(read_yaml(config_path), "top level")
    f.only(data, GRID_FIELDS, "")
    base = config_path.parent
    names = [_path(f, s, f"scenarios[{i}]")
             for i, s in enumerate(f.items(f.required(data, "scenarios", ""), "scenarios"))]
    if not names:
        raise f.fail("scenarios", "give at least one scenario file")
    loaded: list[Scenario] = []
    for i, name in enumerate(names):
        if not (base / name).is_file():
            raise f.fail(f"scenarios[{i}]", f"{base / name}: no such file; paths are relative "
                         "to this config file")
        if (base / name).resolve() in {s.path.resolve() for s in loaded}:
            raise f.fail(f"scenarios[{i}]", f"{name} is listed twice")
        loaded.append(load_scenario(base / name))
    timeline = str(base / _path(f, data["timeline"], "timeline")) if data.get("timeline") \
        else None
    for scenario in loaded:  # the timeline must fit every scenario, before any run starts
        if timeline is not None:
            load_timeline(Path(timeline), scenario, scenario_domain(scenario).actions)
    runs = f.whole(data.get("runs", 10), "runs", 1, 10**6)
    seed = f.whole(data.get("seed", 1), "seed", 0, 2**31 - 1)
    timeout = f.number(data.get("timeout", 30), "timeout", 0.1, 1e6)
    vary = f.mapping(data.get("vary", {}), "vary")
    axes: list[tuple[str, list[Any]]] = []
    for name, values in vary.items():
        if not isinstance(name, str):
            raise f.fail(f"vary.{name}", "a parameter's name is text, e.g. human.motivation")
        values = f.items(values, f"vary.{name}")
        if not values:
            raise f.fail(f"vary.{name}", "give at least one value")
        _check_parameter(f, name, values, loaded)
        if len({repr(v) for v in values}) < len(values):
            raise f.fail(f"vary.{name}", f"a value is listed twice in {values}")
        axes.append((name, values))
    specs = []
    for name, scenario in zip(names, loaded, strict=True):
        path = str(scenario.path.resolve())
        for combo in itertools.product(*(values for _, values in axes)):
            params = tuple(zip((n for n, _ in axes), combo, strict=True))
            settings = {k: v for k, v in params if k in RUN_PARAMETERS}
            states = tuple(_state_event(k, v) for k, v in params if k not in RUN_PARAMETERS)
            group = " ".join([name, *(f"{k}={v}" for k, v in params)])
            for i in range(runs):
                run_seed = random.Random(f"grid/{seed}/{group}/{i}").randrange(2**31)
                specs.append(RunSpec(
                    key=f"{group}/{i:04d}", group=group, scenario=path, seed=run_seed,
                    model=bool(settings.get("model", True)),
                    planner=str(settings.get("planner", "kairos")),
                    max_replans=int(settings.get("max_replans", DEFAULT_MAX_REPLANS)),
                    planner_seed=seed, timeout_s=timeout, events=states, timeline=timeline,
                    params=(("scenario", name), *params)))
    config = {"kind": "grid", "scenarios": names, "timeline": timeline, "runs": runs,
              "seed": seed, "timeout": timeout, "vary": {k: v for k, v in axes}}
    return specs, config


def grid_points(specs: Sequence[RunSpec], rows: Sequence[dict[str, Any]],
                agents: Sequence[str]) -> list[dict[str, Any]]:
    """Per point of the grid: what it sets, and Table I's aggregates over its runs."""
    params = {s.group: dict(s.params) for s in specs}
    return [{**params[group], **aggregate(members, agents)}
            for group, members in grouped(rows).items()]


def _state_event(name: str, value: Any) -> Event:
    """A varied state component is the agent's true state from the start: with the model
    the planner sees it, without it the planner keeps the scenario's nominal state."""
    agent, component, *location = name.split(".")
    return Event(agent, (Change(component, float(value), location[0] if location else None),),
                 at=0.0)


def _path(f: Fields, value: Any, where: str) -> str:
    if not isinstance(value, str) or not value:
        raise f.fail(where, f"expected a file path, got {value!r}")
    return value


def _check_parameter(f: Fields, name: str, values: list[Any],
                     scenarios: Sequence[Scenario]) -> None:
    where = f"vary.{name}"
    if name == "model":
        if any(not isinstance(v, bool) for v in values):
            raise f.fail(where, "values must be true or false")
        return
    if name == "planner":
        for v in values:
            if not isinstance(v, str) or v not in PLANNERS:
                raise f.fail(where, f"unknown planner {v!r}; choose from {', '.join(PLANNERS)}")
        return
    if name == "max_replans":
        for v in values:
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise f.fail(where, f"{v!r}: give whole numbers from 0")
        return
    parts = name.split(".")
    if len(parts) not in (2, 3) or parts[1] not in COMPONENTS or \
            (len(parts) == 3 and parts[1] != "capacity"):
        raise f.fail(where, "vary model, planner, max_replans, or a state component as "
                     "AGENT.knowledge, AGENT.motivation, AGENT.capacity or AGENT.capacity.LOCATION")
    for scenario in scenarios:
        if parts[0] not in {a.name for a in scenario.agents}:
            raise f.fail(where, f"no agent {parts[0]!r} in {scenario.path}")
        if len(parts) == 3 and parts[2] not in scenario.locations:
            raise f.fail(where, f"no location {parts[2]!r} in {scenario.path}")
        for v in values:
            f.number(v, where, 0, scenario.state.max_cost)

