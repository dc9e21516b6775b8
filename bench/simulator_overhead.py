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
from dataclasses import dataclass
from pathlib import Path

from hrcplan.domain import scenario_domain
from hrcplan.pipeline import Around, Planner, PlanRequest, PlanResult, planner_named
from hrcplan.scenario import load_scenario
from hrcplan.sensing import sensing_of
from hrcplan.simulate import Settings, simulate
from hrcplan.timeline import load_timeline

PAPER = Path("problems/paper.yaml")
TIMELINE = Path("problems/timelines/paper-distracted.yaml")


@dataclass
class Timed(Around):
    """A planner whose requests are timed: the whole stage, and the planner's own share."""

    planner: Planner
    stage_s: float = 0.0
    planner_s: float = 0.0

    def solve(self, request: PlanRequest) -> PlanResult:
        began = time.perf_counter()
        result = self.planner.solve(request)
        self.stage_s += time.perf_counter() - began
        self.planner_s += result.planner_time_s
        return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=10)
    args = parser.parse_args()
    scenario = load_scenario(PAPER)
    timeline = load_timeline(TIMELINE, scenario, scenario_domain(scenario).actions)
    print(f"paper-distracted, kairos, {args.repeat} runs per mode, times per plan made\n")
    print(f"{'mode':<10} {'plans':>5} {'wall':>9} {'planner':>9} {'VAL etc.':>9} "
          f"{'simulator':>10} {'sim/planner':>11}")
    for model in (True, False):
        timed = Timed(planner_named("kairos"))
        plans, began = 0, time.perf_counter()
        for seed in range(1, args.repeat + 1):
            run = simulate(scenario, timeline, timed,
                           Settings(sensing=sensing_of(model, None), seed=seed))
            plans += len(run.plans)
        wall = time.perf_counter() - began
        spent = {"pipeline": timed.stage_s, "planner": timed.planner_s}
        own = wall - spent["pipeline"]
        rest = spent["pipeline"] - spent["planner"]
        print(f"{'model' if model else 'no-model':<10} {plans / args.repeat:>5.1f} "
              f"{wall / plans * 1000:>6.2f} ms {spent['planner'] / plans * 1000:>6.2f} ms "
              f"{rest / plans * 1000:>6.2f} ms {own / plans * 1000:>7.3f} ms "
              f"{own / spent['planner']:>11.3f}", flush=True)


if __name__ == "__main__":
    main()
