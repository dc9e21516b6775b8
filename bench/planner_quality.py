"""How good are the planners' plans? The cost gap to the best plan any of them knows.

On the paper scenario, for each state component (knowledge, motivation, capacity
everywhere) of the human at each level 0..10, as Table I's case 2 sets it, every
planner plans the problem and VAL values its plan against the problem as stated.
The best cost is the lowest any planner reached; a planner's gap is its cost
minus that (0: it found the best). LPG runs --repeat times: its plans can change
from run to run with the same seed, so its gap is shown as min-max when they do.
Times (solve(): planner runs, parsing, VAL) are medians (min-max) of the repeats, planners
interleaved.

    python bench/planner_quality.py [--repeat 3] [--seed 1] [--scenario problems/paper.yaml]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from hrcplan.pipeline import DEFAULT_PLANNER, planner_named, solve
from hrcplan.planners import Options
from hrcplan.scenario import COMPONENTS, load_scenario

PLANNER_ORDER = (DEFAULT_PLANNER, "kairos", "lpg", "fast-downward")
TIE = 0.01  # the planners' small time separations show in VAL's value
LEVELS = range(11)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--scenario", type=Path, default=Path("problems/paper.yaml"))
    args = parser.parse_args()
    scenario = load_scenario(args.scenario)
    human = next(a.name for a in scenario.agents if a.kind.value == "human")
    options = Options(timeout_s=60, seed=args.seed)
    costs: dict[tuple[str, str, int], list[float]] = {}
    times: dict[str, list[float]] = {p: [] for p in PLANNER_ORDER}
    for component in COMPONENTS:
        for level in LEVELS:
            state = scenario.state.with_agent(
                human, scenario.state.of(human).with_component(component, float(level), None))
            for _ in range(args.repeat):
                for planner in PLANNER_ORDER:  # interleaved
                    began = time.perf_counter()
                    result = solve(scenario, planner_named(planner, options), state=state)
                    times[planner].append(time.perf_counter() - began)
                    costs.setdefault((planner, component, level), []).append(result.cost)
    print(f"scenario {args.scenario}, seed {args.seed}, {args.repeat} repeats; the human's "
          "component at each level; cost gap to the best plan any planner found (VAL)\n")
    print("| component | planner | " + " | ".join(str(level) for level in LEVELS)
          + " | at best |")
    print("|---|---|" + "---|" * (len(LEVELS) + 1))
    for component in COMPONENTS:
        best = {level: min(min(costs[(p, component, level)]) for p in PLANNER_ORDER)
                for level in LEVELS}
        print(f"| {component} | best cost | "
              + " | ".join(f"{best[level]:.0f}" for level in LEVELS) + " | |")
        for planner in PLANNER_ORDER:
            cells, at_best = [], 0
            for level in LEVELS:
                gaps = [round(c - best[level], 2) for c in costs[(planner, component, level)]]
                low, high = min(gaps), max(gaps)
                at_best += high < TIE
                cells.append(_gap(low) if high - low < TIE else f"{_gap(low)} to {_gap(high)}")
            print(f"| | {planner} | " + " | ".join(cells) + f" | {at_best}/{len(LEVELS)} |")
    print("\n| planner | solve() per problem (planner, parsing, VAL), median (min-max) |")
    print("|---|---|")
    for planner in PLANNER_ORDER:
        ms = sorted(t * 1000 for t in times[planner])
        print(f"| {planner} | {statistics.median(ms):.0f} ms ({ms[0]:.0f}-{ms[-1]:.0f}) |")


def _gap(value: float) -> str:
    return "0" if abs(value) < TIE else f"+{value:g}"


if __name__ == "__main__":
    main()
