"""Best-known costs of team instances: the cheapest plan (VAL's value) any configuration
found with generous time, and how it was found. Writes bench/best_known.json.

Configurations: the default planner; the portfolio improved on any number of agents;
Kairos with a patience of 1 s and of 10 s; LPG with
seeds 1 to --lpg-seeds; Fast Downward's lama-first; and each of those plans improved
by hrcplan.improve with a budget of 50 000 candidates. Instances: bench/family.py's
SHAPES. Takes about 15 minutes on two busy cores.

    python bench/best_known.py [--lpg-seeds 5] [--out bench/best_known.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

from family import SHAPES, Shape

from hrcplan.files import write_whole
from hrcplan.pipeline import (
    Improving,
    Planner,
    PlanResult,
    Portfolio,
    Solver,
    planner_named,
    solve,
)
from hrcplan.planners import ADAPTERS, Kairos, Options
from hrcplan.scenario import load_scenario

GENEROUS = 50_000
"""The improvement's budget here (candidates; the default's is hrcplan.improve.ITERATIONS)."""


def configurations(seeds: int) -> Iterator[tuple[str, int, Planner]]:
    """Each configuration's name, seed and planner."""
    yield "portfolio (the default)", 1, planner_named("portfolio", Options(timeout_s=60))
    yield "portfolio, improved", 1, Improving(Portfolio(Solver(Kairos(), Options(timeout_s=60))),
                                              GENEROUS)
    for patience in (1.0, 10.0):
        options = Options(timeout_s=120, patience_s=patience)
        for improved in (False, True):
            solver: Planner = Solver(Kairos(), options)
            yield (f"kairos, patience {patience:g} s" + (", improved" if improved else ""), 1,
                   Improving(solver, GENEROUS) if improved else solver)
    for seed in range(1, seeds + 1):
        for improved in (False, True):
            lpg: Planner = Solver(ADAPTERS["lpg"], Options(timeout_s=120, seed=seed))
            yield ("lpg" + (", improved" if improved else ""), seed,
                   Improving(lpg, GENEROUS) if improved else lpg)
    lama = Solver(ADAPTERS["fast-downward-lama"], Options(timeout_s=120))
    yield "fast-downward lama-first", 1, lama
    yield "fast-downward lama-first, improved", 1, Improving(lama, GENEROUS)


def best_of(shape: Shape, directory: Path, seeds: int) -> dict[str, object]:
    scenario = load_scenario(shape.path(directory))
    best: tuple[float, dict[str, object]] | None = None
    for name, seed, planner in configurations(seeds):
        began = time.perf_counter()
        result: PlanResult = solve(scenario, planner)
        took = time.perf_counter() - began
        if result.found is None:
            continue
        print(f"  {shape.name}: {name} (seed {seed}): {result.cost:g} in {took:.1f} s",
              file=sys.stderr)
        if best is None or result.cost < best[0] - 0.01:
            best = (result.cost, {
                "cost": round(result.cost, 4), "configuration": name, "seed": seed,
                "seconds": round(took, 1),
                "allocation": {a.name: len(result.plan.for_agent(a.name))
                               for a in scenario.agents},
                "plan": result.plan.to_val()})
    assert best is not None, f"no configuration found a plan for {shape.name}"
    return best[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lpg-seeds", type=int, default=5)
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "best_known.json")
    args = parser.parse_args()
    began = time.perf_counter()
    reference: dict[str, object] = {}
    with tempfile.TemporaryDirectory() as directory:
        for shape in SHAPES:
            reference[shape.name] = best_of(shape, Path(directory), args.lpg_seeds)
    reference["_about"] = (f"bench/best_known.py, {time.perf_counter() - began:.0f} s; "
                           "VAL's cost of the cheapest plan any configuration found")
    write_whole(args.out, json.dumps(reference, indent=1, sort_keys=True) + "\n")


if __name__ == "__main__":
    main()
