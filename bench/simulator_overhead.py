"""The simulator's own time per replan, apart from planning.

Runs the paper's example (with the model: 2 plans; without: 6 plans) --repeat
times and splits each run's wall time into: the planner subprocess, the rest
of the planning pipeline (rendering, parsing, VAL), and the simulator itself
(dispatching, outcomes, world updates, the controller). Reports per plan made.

    python bench/simulator_overhead.py [--repeat 10]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any
from unittest import mock

from hrcplan.pipeline import PlanResult, scenario_domain, solve
from hrcplan.planners import PLANNERS
from hrcplan.scenario import load_scenario
from hrcplan.simulate import Settings, simulate
from hrcplan.timeline import load_timeline

PAPER = Path("problems/paper.yaml")
TIMELINE = Path("problems/timelines/paper-distracted.yaml")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=10)
    args = parser.parse_args()
    scenario = load_scenario(PAPER)
    timeline = load_timeline(TIMELINE, scenario, scenario_domain(scenario).actions)
    spent = {"pipeline": 0.0, "planner": 0.0}

    def timed_solve(*a: Any, **k: Any) -> PlanResult:
        began = time.perf_counter()
        result = solve(*a, **k)
        spent["pipeline"] += time.perf_counter() - began
        spent["planner"] += result.planner_time_s
        return result

    print(f"paper-distracted, kairos, {args.repeat} runs per mode, times per plan made\n")
    print(f"{'mode':<10} {'plans':>5} {'wall':>9} {'planner':>9} {'VAL etc.':>9} "
          f"{'simulator':>10} {'sim/planner':>11}")
    for model in (True, False):
        spent.update(pipeline=0.0, planner=0.0)
        plans, began = 0, time.perf_counter()
        with mock.patch("hrcplan.controller.solve", timed_solve):
            for seed in range(1, args.repeat + 1):
                run = simulate(scenario, timeline, PLANNERS["kairos"],
                               Settings(model=model, seed=seed))
                plans += len(run.plans)
        wall = time.perf_counter() - began
        own = wall - spent["pipeline"]
        rest = spent["pipeline"] - spent["planner"]
        print(f"{'model' if model else 'no-model':<10} {plans / args.repeat:>5.1f} "
              f"{wall / plans * 1000:>6.2f} ms {spent['planner'] / plans * 1000:>6.2f} ms "
              f"{rest / plans * 1000:>6.2f} ms {own / plans * 1000:>7.3f} ms "
              f"{own / spent['planner']:>11.3f}", flush=True)


if __name__ == "__main__":
    main()
