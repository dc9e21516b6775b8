"""What does hrcplan add to a planner run? `hrcplan plan` against the planner alone.

For each planner, on the same domain and problem files, this times:
  - the planner binary alone (the baseline),
  - `hrcplan.pipeline.solve` in-process (render + planner + parse + VAL),
  - the whole `hrcplan plan --json` command (Python start-up included),
and reports medians over --repeat runs and their ratios to the baseline.

    python bench/plan_overhead.py [--repeat 20] [--scenario problems/paper.yaml]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from hrcplan.domain import scenario_domain
from hrcplan.pipeline import planner_named, solve
from hrcplan.planners import ADAPTERS, Adapter, Options
from hrcplan.process import find_program, run_process
from hrcplan.render import render_problem
from hrcplan.scenario import Scenario, load_scenario


def median_s(fn: Callable[[], object], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        began = time.perf_counter()
        fn()
        times.append(time.perf_counter() - began)
    return statistics.median(times)


def bench_planner(name: str, adapter: Adapter, scenario: Scenario, path: Path,
                  repeat: int) -> tuple[float, float, float]:
    """Median seconds of: the planner alone, solve() in-process, the whole CLI."""
    options = Options(timeout_s=60, seed=1)
    domain = scenario_domain(scenario)
    with tempfile.TemporaryDirectory() as tmp:
        workdir = Path(tmp)
        domain_file, problem_file = workdir / "domain.pddl", workdir / "problem.pddl"
        domain_file.write_text(adapter.prepare_domain(domain.text(adapter.classical)))
        problem_file.write_text(render_problem(scenario, domain, classical=adapter.classical))
        command = adapter.command(domain_file, problem_file, options)
        alone = median_s(lambda: run_process(command, workdir, 60), repeat)
    in_process = median_s(lambda: solve(scenario, planner_named(adapter, options)), repeat)
    cli = [find_program("hrcplan") or "hrcplan", "plan", str(path), "--planner", name, "--json"]
    whole = median_s(lambda: subprocess.run(cli, capture_output=True, check=True), repeat)
    return alone, in_process, whole


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=20)
    parser.add_argument("--scenario", type=Path, default=Path("problems/paper.yaml"))
    args = parser.parse_args()
    scenario = load_scenario(args.scenario)
    print(f"scenario {args.scenario}, median of {args.repeat} runs each\n")
    print(f"{'planner':<14} {'planner alone':>14} {'solve()':>10} {'ratio':>6} "
          f"{'hrcplan plan':>13} {'ratio':>6}")
    # Not the portfolio: several planner runs, no one "planner alone" to compare with.
    for name, adapter in ADAPTERS.items():
        alone, in_process, whole = bench_planner(name, adapter, scenario, args.scenario,
                                                 args.repeat)
        print(f"{name:<14} {alone * 1000:>11.1f} ms {in_process * 1000:>7.1f} ms "
              f"{in_process / alone:>6.2f} {whole * 1000:>10.1f} ms {whole / alone:>6.2f}",
              flush=True)


if __name__ == "__main__":
    main()
