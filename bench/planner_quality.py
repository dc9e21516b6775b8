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

With --team, on the team instances of bench/best_known.json instead (bench/family.py's
SHAPES): each planner's gap to the best-known cost, in %, its time, and the actions
per agent; "idle" marks a plan in which an agent whose state is all 0 does nothing
while another does more than half of the actions (and the best-known plan does not).

    python bench/planner_quality.py --team [--repeat 3] [--only family-b10-a4,...]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from family import SHAPES, Measured, measure

from hrcplan.pipeline import DEFAULT_PLANNER, planner_named, solve
from hrcplan.planners import Options
from hrcplan.scenario import COMPONENTS, Scenario, load_scenario

PLANNER_ORDER = (DEFAULT_PLANNER, "kairos", "lpg", "fast-downward")
TEAM_PLANNERS = (DEFAULT_PLANNER, "portfolio-unimproved", "kairos", "lpg", "fast-downward-lama",
                 "fast-downward")
BEST_KNOWN = Path(__file__).parent / "best_known.json"
TIE = 0.01  # the planners' small time separations show in VAL's value
LEVELS = range(11)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--scenario", type=Path, default=Path("problems/paper.yaml"))
    parser.add_argument("--team", action="store_true")
    parser.add_argument("--only", default="", help="the team instances, by name (default: all)")
    parser.add_argument("--timeout", type=float, default=60.0)
    args = parser.parse_args()
    if args.team:
        team(args.repeat, Options(timeout_s=args.timeout, seed=args.seed),
             [n for n in args.only.split(",") if n])
        return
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


def team(repeat: int, options: Options, only: list[str]) -> None:
    """The --team report (see the module's docstring)."""
    reference = json.loads(BEST_KNOWN.read_text())
    shapes = [s for s in SHAPES if not only or s.name in only]
    print(f"team instances, seed {options.seed}, {repeat} repeats, planners interleaved; "
          f"gap to bench/best_known.json's cost (VAL), time of solve() median (min-max)\n")
    print("| instance | best known | planner | cost | gap | s | actions per agent | |")
    print("|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as directory:
        for shape in shapes:
            path = shape.path(Path(directory))
            scenario = load_scenario(path)
            best = reference[shape.name]
            runs: dict[str, list[Measured]] = {p: [] for p in TEAM_PLANNERS}
            for _ in range(repeat):
                for planner in TEAM_PLANNERS:  # interleaved
                    runs[planner].append(measure(path, planner, options))
            for planner in TEAM_PLANNERS:
                print(_team_row(shape.name, scenario, best, planner, runs[planner]))
                sys.stdout.flush()


def _team_row(name: str, scenario: Scenario, best: dict[str, Any], planner: str,
              runs: list[Measured]) -> str:
    secs = sorted(m.seconds for m in runs)
    costs = [m.cost for m in runs if m.cost is not None]
    time_cell = f"{statistics.median(secs):.2f} ({secs[0]:.2f}-{secs[-1]:.2f})"
    if not costs:
        return f"| {name} | {best['cost']:g} | {planner} | no plan | | {time_cell} | | |"
    cost = statistics.median(costs)
    gap = 100 * (cost - best["cost"]) / best["cost"]
    allocation = runs[-1].allocation
    states = {a.name: scenario.state.of(a.name) for a in scenario.agents}
    fine = [a for a, s in states.items() if s.cost_at("") == 0 and not s.capacity]
    counts = dict(zip((a.name for a in scenario.agents), allocation, strict=True))
    idle = any(counts[a] == 0 for a in fine) and max(allocation) > sum(allocation) / 2 \
        and not (any(best["allocation"][a] == 0 for a in fine)
                 and max(best["allocation"].values()) > sum(best["allocation"].values()) / 2)
    spread = f" ({min(costs):g}-{max(costs):g})" if max(costs) - min(costs) > TIE else ""
    return (f"| {name} | {best['cost']:g} | {planner} | {cost:g}{spread} | {gap:+.1f}% | "
            f"{time_cell} | {' / '.join(map(str, allocation))} | {'idle' if idle else ''} |")


def _gap(value: float) -> str:
    return "0" if abs(value) < TIE else f"+{value:g}"


if __name__ == "__main__":
    main()
