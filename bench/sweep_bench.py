"""Sweep performance: Table I wall time by workers and plan cache; scaling with size.

In one script run, on this machine:
  1. `sweep table1` (40 runs per case, 160 runs) with 1 and 2 workers, without
     the cache, with a cold cache and with a warm one; times and ratios to
     1 worker without the cache; the planner's share of the 1-worker time; for a
     cold cache, the ratio to its floor: the planner time of the distinct
     problems (each solved once, its time kept in its cache entry) / the workers.
  2. Time to plan and to simulate one run for a generated family of
     scenarios (bench/family.py): 2 to 10 boxes, 2 to 4 agents.

    python bench/sweep_bench.py [--runs 40] [--sizes 2x2,4x2,6x3,8x3,10x4]
"""

from __future__ import annotations

import argparse
import inspect
import json
import shutil
import tempfile
import time
from pathlib import Path
from typing import TYPE_CHECKING

from family import write_scenario

from hrcplan.cache import PlanCache
from hrcplan.experiments import table1_specs
from hrcplan.pipeline import planner_named
from hrcplan.planners import Options
from hrcplan.scenario import load_scenario
from hrcplan.simulate import Settings, simulate
from hrcplan.sweep import Execution, RunSpec, aggregate, open_results, run_sweep
from hrcplan.timeline import Timeline

if TYPE_CHECKING:
    from hrcplan.sweep import Row  # not in older trees, which bench/compare.py runs too

PAPER = Path("problems/paper.yaml")


def table1_wall(runs: int, workers: int, cache: Path | None, planner: str = "kairos",
                scheduler: str | None = None) -> tuple[float, float, str]:
    """Seconds for the whole Table I (on the Dask ``scheduler``, if given), the planner's
    seconds summed over its runs, and its table (each case's aggregates, as JSON)."""
    with tempfile.TemporaryDirectory() as out:
        began = time.perf_counter()
        specs = _table1_specs(runs, cache, planner)
        done = open_results(Path(out), {"kind": "bench"}, resume=False)
        how = Execution(workers, cache_dir=cache) if scheduler is None else \
            Execution(workers, "dask", scheduler, cache_dir=cache)
        rows = run_sweep(specs, Path(out), how, done)
        wall = time.perf_counter() - began
        by_case: dict[str, list[dict[str, object]]] = {}
        for row in rows:
            data = row if isinstance(row, dict) else row.to_json()
            by_case.setdefault(str(data["group"]), []).append(data)
        table = json.dumps({case: aggregate(case_rows, ["human", "robot"])
                            for case, case_rows in by_case.items()}, sort_keys=True)
        return wall, sum(_planner_s(r) for r in rows), table


def _planner_s(row: Row | dict[str, float]) -> float:
    """A row's planner seconds: a Row's field, or (in an older tree) a dict's value."""
    return float(row["planner_time_s"] if isinstance(row, dict) else row.planner_time_s)


def _table1_specs(runs: int, cache: Path | None, planner: str = "kairos") -> list[RunSpec]:
    """Table I's runs, the nominal plan they are drawn from solved through the sweep's cache
    as `hrcplan sweep table1` does (where the hrcplan measured can: bench/compare.py runs
    this script on an older tree too)."""
    if cache is not None and "cache" in inspect.signature(table1_specs).parameters:
        return table1_specs(PAPER, runs, 1, planner, 30, cache=PlanCache(cache))
    return table1_specs(PAPER, runs, 1, planner, 30)


def floor_s(cache: Path, workers: int) -> float:
    """The least time a Table I that filled the cache ``cache`` could take with ``workers``:
    each distinct problem solved once, the planners' time spread evenly."""
    entries = [json.loads(p.read_text(encoding="utf-8")) for p in cache.rglob("*.json")]
    # A verified entry holds the plan's record in "data"; an older one is that record. A
    # portfolio's choice is kept beside its members' plans: its time is theirs, counted.
    records = [e.get("data", e) for e in entries]
    return sum(float(r["planner_time_s"]) for r in records
               if not str(r["planner"]).startswith("portfolio/")) / workers


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=40)
    parser.add_argument("--sizes", default="2x2,4x2,6x3,8x3,10x4",
                        help="BOXESxAGENTS, comma-separated")
    args = parser.parse_args()
    print(f"Table I, {args.runs} runs per case ({4 * args.runs} runs)\n")
    print(f"{'workers':>7} {'cache':>6} {'wall':>8} {'ratio':>6} {'planner share':>14} "
          f"{'floor':>8} {'/ floor':>7}")
    base = None
    cache_root = Path(tempfile.mkdtemp(prefix="hrcplan-bench-cache-"))
    try:
        for workers, cache in ((1, "none"), (2, "none"), (1, "cold"), (2, "cold"),
                               (2, "warm")):
            cache_dir = None
            if cache != "none":
                cache_dir = cache_root / f"w{workers}" if cache == "cold" else cache_root / "w2"
            wall, planner, _ = table1_wall(args.runs, workers, cache_dir)
            base = base or wall
            share = f"{planner / wall:>13.0%}" if workers == 1 and cache == "none" else ""
            floor = ""
            if cache == "cold" and cache_dir is not None:
                least = floor_s(cache_dir, workers)
                floor = f"{least:>6.2f} s {wall / least:>6.2f}x"
            print(f"{workers:>7} {cache:>6} {wall:>6.2f} s {base / wall:>5.2f}x {share:>14} "
                  f"{floor}", flush=True)
    finally:
        shutil.rmtree(cache_root)
    print("\nscaling (kairos, patience 1 s; one plan, then one simulated run, no timeline)\n")
    print(f"{'boxes':>5} {'agents':>6} {'actions':>7} {'plan':>8} {'run':>8} {'plans':>5}")
    with tempfile.TemporaryDirectory() as tmp:
        for size in args.sizes.split(","):
            boxes, agents = (int(x) for x in size.split("x"))
            scenario = load_scenario(write_scenario(Path(tmp), boxes, agents))
            began = time.perf_counter()
            run = simulate(scenario, Timeline(), planner_named("kairos", Options(timeout_s=60)),
                           Settings())
            wall = time.perf_counter() - began
            print(f"{boxes:>5} {agents:>6} {len(run.plans[0].actions):>7} "
                  f"{run.plans[0].planner_time_s:>6.2f} s {wall:>6.2f} s {len(run.plans):>5}",
                  flush=True)


if __name__ == "__main__":
    main()
