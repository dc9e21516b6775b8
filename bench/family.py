"""A generated family of paper-like scenarios: B boxes, A agents (one robot, A-1 humans).

Locations wp1..wpL with L = B + 2; box i starts at wp(i+2) and must reach
wp(i+3) (wrapping to wp1); the robot starts at wp1, human j at wp(j+2).
Every human's knowledge is 1 (their actions cost 2, the robot's 1), unless
``human_state`` says otherwise (a list, one entry a human, cycled); ``robots``
of the agents are robots.

Run as a script, it plans each size with each planner and prints VAL's cost,
the time of solve() and the actions per agent:

    python bench/family.py [--sizes 2x2,10x4] [--planners portfolio,kairos]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import yaml

from hrcplan.pipeline import Planner, Portfolio, Solver, planner_named, solve
from hrcplan.planners import FastDownward, Kairos, Options
from hrcplan.scenario import load_scenario

SIZES = ((2, 2), (4, 2), (6, 3), (10, 4), (14, 5), (20, 6))
MIXED: tuple[dict[str, float], ...] = (
    {"knowledge": 0}, {"knowledge": 3}, {"motivation": 6}, {"knowledge": 1})
"""Humans in different states: one as good as the robot, one slow to learn, one unwilling."""
SHIPPED = ("assembly", "kitchen")
"""Shipped scenarios of other domains in the reference."""


@dataclass(frozen=True)
class Shape:
    """An instance of the reference: a family member, or a shipped scenario (``shipped``)."""

    boxes: int = 0
    agents: int = 0
    robots: int = 1
    human_state: tuple[dict[str, float], ...] = ({"knowledge": 1},)
    shipped: str = ""

    @property
    def name(self) -> str:
        return self.shipped or shape_name(self.boxes, self.agents, robots=self.robots,
                                          human_state=self.human_state)

    def path(self, directory: Path) -> Path:
        if self.shipped:
            return Path(__file__).resolve().parent.parent / "problems" / f"{self.shipped}.yaml"
        return write_scenario(directory, self.boxes, self.agents, robots=self.robots,
                              human_state=self.human_state)


SHAPES = (*(Shape(b, a) for b, a in SIZES), Shape(10, 4, robots=2), Shape(14, 5, robots=2),
          Shape(10, 5, human_state=MIXED), Shape(20, 6, robots=2, human_state=MIXED),
          *(Shape(shipped=name) for name in SHIPPED))
"""The instances of bench/best_known.json: the family 2x2 to 20x6, two robots, humans in
mixed states, and the shipped scenarios of the other domains."""


def write_scenario(directory: Path, boxes: int, agents: int, *, robots: int = 1,
                   human_state: tuple[dict[str, float], ...] = ({"knowledge": 1},),
                   domain: str = "paper") -> Path:
    locations = [f"wp{i}" for i in range(1, boxes + 3)]
    people = [{"name": "robot" if robots == 1 else f"robot{r}", "type": "robot",
               "at": locations[(r - 1) * max(1, len(locations) // robots) % len(locations)]}
              for r in range(1, robots + 1)]
    people += [{"name": f"human{j}", "type": "human", "at": locations[(j + 1) % len(locations)]}
               for j in range(1, agents - robots + 1)]
    objects = [{"name": f"box{i}", "type": "box", "at": locations[i + 1]}
               for i in range(1, boxes + 1)]
    goal = [f"at box{i} {locations[(i + 2) % len(locations)]}" for i in range(1, boxes + 1)]
    humans = [p["name"] for p in people if p["type"] == "human"]
    data = {
        "name": shape_name(boxes, agents, robots=robots, human_state=human_state),
        "domain": str(Path(__file__).resolve().parent.parent / "domains" / domain),
        "locations": locations, "agents": people, "objects": objects,
        "init": [f"hand-free {p['name']}" for p in people], "goal": goal,
        "state": {"agents": {h: dict(human_state[i % len(human_state)])
                             for i, h in enumerate(humans)}},
    }
    path = directory / f"{data['name']}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def shape_name(boxes: int, agents: int, *, robots: int = 1,
               human_state: tuple[dict[str, float], ...] = ({"knowledge": 1},)) -> str:
    """The instance's name: ``family-bB-aA``, with what differs from the family's default."""
    name = f"family-b{boxes}-a{agents}"
    if robots != 1:
        name += f"-r{robots}"
    if human_state != ({"knowledge": 1},):
        name += "-" + "-".join("".join(f"{k[0]}{v:g}" for k, v in sorted(s.items()))
                               for s in human_state)
    return name


class FastDownwardAnytime(FastDownward):
    """Fast Downward's anytime LAMA, bounded by the time limit (a bench configuration:
    what it returns depends on the machine's speed)."""

    name = "fast-downward-anytime"
    alias = "seq-sat-lama-2011"


def planner_for(name: str, options: Options) -> Planner:
    """A named planner, or a bench-only configuration (``fast-downward-anytime``)."""
    if name == FastDownwardAnytime.name:
        return Solver(FastDownwardAnytime(), options)
    if name == "portfolio-unimproved":  # the default before hrcplan.improve
        return Portfolio(Solver(Kairos(), options))
    return planner_named(name, options)


@dataclass(frozen=True)
class Measured:
    """One planner's answer to one instance: VAL's cost, the time of solve(), the
    actions per agent (in the scenario's order of agents), the plan as VAL reads it."""

    cost: float | None
    seconds: float
    allocation: tuple[int, ...]
    plan: str


def measure(path: Path, planner: str, options: Options) -> Measured:
    scenario = load_scenario(path)
    began = time.perf_counter()
    result = solve(scenario, planner_for(planner, options))
    took = time.perf_counter() - began
    if result.found is None:
        return Measured(None, took, (), "")
    return Measured(result.cost, took,
                    tuple(len(result.plan.for_agent(a.name)) for a in scenario.agents),
                    result.plan.to_val())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default=",".join(f"{b}x{a}" for b, a in SIZES))
    parser.add_argument("--planners", default="portfolio,kairos")
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--timeout", type=float, default=60.0)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    sizes = [tuple(int(n) for n in s.split("x")) for s in args.sizes.split(",")]
    planners = args.planners.split(",")
    options = Options(timeout_s=args.timeout, seed=args.seed)
    print("| size | planner | cost (VAL) | s, median (min-max) | actions per agent "
          "(robot first) |\n|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as directory:
        for boxes, agents in sizes:
            path = write_scenario(Path(directory), boxes, agents)
            runs: dict[str, list[Measured]] = {p: [] for p in planners}
            for _ in range(args.repeat):
                for planner in planners:  # interleaved
                    runs[planner].append(measure(path, planner, options))
            for planner in planners:
                costs = sorted({f"{m.cost:g}" if m.cost is not None else "-"
                                for m in runs[planner]})
                secs = sorted(m.seconds for m in runs[planner])
                print(f"| {boxes}x{agents} | {planner} | {' / '.join(costs)} | "
                      f"{statistics.median(secs):.2f} ({secs[0]:.2f}-{secs[-1]:.2f}) | "
                      f"{' / '.join(map(str, runs[planner][-1].allocation))} |")
                sys.stdout.flush()


if __name__ == "__main__":
    main()
