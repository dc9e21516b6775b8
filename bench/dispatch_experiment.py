"""Dispatch by links against the timetable, with humans who take their own time.

Table I's four cases (their draws as `hrcplan sweep table1` makes them) and the
kitchen scenario's nominal run (a seed a run), at duration noise CV 0, 0.2 and
0.4, each with `--dispatch time` and `--dispatch links`: success % (Wilson 95%
interval), failed actions split into *real* ones (the world's outcome model)
and *dependency* ones (due before what they need held: "conditions did not
hold at its start"), replans and makespan (mean, 95% normal interval; the
makespan of successful runs).

    python bench/dispatch_experiment.py [--runs 40] [--workers 2] [--cvs 0,0.2,0.4]
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from hrcplan.cache import PlanCache  # noqa: E402
from hrcplan.clock import DispatchMode  # noqa: E402
from hrcplan.experiments import table1_specs  # noqa: E402
from hrcplan.pipeline import planner_named  # noqa: E402
from hrcplan.planners import Options  # noqa: E402
from hrcplan.scenario import load_scenario  # noqa: E402
from hrcplan.sensing import sensing_of  # noqa: E402
from hrcplan.simulate import DurationNoise, Outcome, Settings, simulate  # noqa: E402
from hrcplan.sweep.specs import RunSpec  # noqa: E402
from hrcplan.timeline import Timeline  # noqa: E402

DEPENDENCY = "conditions did not hold at its start"
Result = tuple[bool, int, int, int, int, float]
"""success, executed, real failures, dependency failures, replans, makespan."""


def _run(spec: RunSpec, cache: str) -> Result:
    scenario = load_scenario(Path(spec.scenario))
    settings = Settings(sensing=sensing_of(spec.model, spec.sensing), seed=spec.seed,
                        dispatch=DispatchMode(spec.dispatch))
    planner = planner_named(spec.planner, Options(timeout_s=spec.timeout_s,
                                                  seed=spec.planner_seed),
                            cache=PlanCache(Path(cache)))
    run = simulate(scenario, Timeline(spec.events), planner, settings,
                   durations=DurationNoise(spec.duration_noise))
    failed = [e for e in run.executed if e.outcome is Outcome.FAILED]
    dependency = sum(e.why.startswith(DEPENDENCY) for e in failed)
    return (run.success, len(run.executed), len(failed) - dependency, dependency,
            run.replans, run.makespan)


def _wilson(k: int, n: int) -> tuple[float, float]:
    if n == 0:
        return (0.0, 0.0)
    p, z = k / n, 1.96
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (100 * (centre - half), 100 * (centre + half))


def _mean(values: list[float]) -> str:
    if not values:
        return "-"
    mean = statistics.fmean(values)
    half = 1.96 * statistics.stdev(values) / math.sqrt(len(values)) if len(values) > 1 else 0
    return f"{mean:.2f} ±{half:.2f}"


def _row(name: str, results: list[Result]) -> str:
    wins = sum(r[0] for r in results)
    low, high = _wilson(wins, len(results))
    executed = sum(r[1] for r in results)
    real, dependency = sum(r[2] for r in results), sum(r[3] for r in results)
    return (f"| {name} | {100 * wins / len(results):.1f} [{low:.0f}, {high:.0f}] | "
            f"{100 * real / executed:.2f} | {100 * dependency / executed:.2f} | "
            f"{_mean([float(r[4]) for r in results])} | "
            f"{_mean([r[5] for r in results if r[0]])} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=40)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--cvs", default="0,0.2,0.4")
    parser.add_argument("--cache", default=str(ROOT / "out" / "dispatch-cache"))
    args = parser.parse_args()
    paper, kitchen = ROOT / "problems" / "paper.yaml", ROOT / "problems" / "kitchen.yaml"
    base = table1_specs(paper, args.runs, 1, "kairos", 30.0)
    nominal = [RunSpec(key=f"kitchen/{i:04d}", group="kitchen", scenario=str(kitchen),
                       seed=i + 1) for i in range(args.runs)]
    print("| case, CV, dispatch | success % [95%] | real failed % | dependency failed % "
          "| replans | makespan |")
    print("|---|---|---|---|---|---|")
    with ProcessPoolExecutor(args.workers) as pool:
        for cv in (float(v) for v in args.cvs.split(",")):
            for mode in DispatchMode:
                specs = [replace(s, duration_noise=cv, dispatch=mode.value, inputs=None)
                         for s in [*base, *nominal]]
                results = list(pool.map(_run, specs, [args.cache] * len(specs),
                                        chunksize=4))
                for group in ("1a", "1b", "2a", "2b", "kitchen"):
                    mine = [r for s, r in zip(specs, results, strict=True) if s.group == group]
                    print(_row(f"{group}, {cv:g}, {mode.value}", mine), flush=True)


if __name__ == "__main__":
    main()
