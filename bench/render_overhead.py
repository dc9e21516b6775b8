"""Rendering cost: every shipped scenario's problem (durative and classical) rendered with
the render cache cleared, this tree against another commit's, interleaved.

    python bench/render_overhead.py --before COMMIT [--repeats 10] [--renders 100]

Prints each side's median microseconds per problem (min-max) and the median ratio.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ONE = """
import glob, sys, time
from hrcplan.domain import scenario_domain
from hrcplan.render import render_problem
from hrcplan.scenario import load_scenario
items = [(s, scenario_domain(s)) for s in map(load_scenario, sorted(glob.glob(sys.argv[1])))]
for s, d in items:
    render_problem(s, d), render_problem(s, d, classical=True)
start = time.perf_counter()
for _ in range(int(sys.argv[2])):
    for s, d in items:
        d._rendered.clear()  # the rendering itself, not the cache's hit
        render_problem(s, d), render_problem(s, d, classical=True)
print((time.perf_counter() - start) / (int(sys.argv[2]) * len(items) * 2) * 1e6)
"""


def _time(tree: Path, renders: int) -> float:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    done = subprocess.run([sys.executable, "-c", ONE, str(ROOT / "problems" / "*.yaml"),
                           str(renders)], env=env, cwd=tempfile.gettempdir(),
                          capture_output=True, text=True, check=True)
    return float(done.stdout)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--before", required=True)
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--renders", type=int, default=100)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as base:
        archive = subprocess.run(["git", "archive", args.before, "hrcplan"], cwd=ROOT,
                                 capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", base], input=archive, check=True)
        before, after = [], []
        for _ in range(args.repeats):
            before.append(_time(Path(base), args.renders))
            after.append(_time(ROOT, args.renders))
    for name, times in (("before", before), ("after", after)):
        print(f"{name}: {statistics.median(times):.0f} us ({min(times):.0f}-{max(times):.0f})")
    ratios = [a / b for a, b in zip(after, before, strict=True)]
    print(f"ratio after/before: {statistics.median(ratios):.3f} "
          f"({min(ratios):.3f}-{max(ratios):.3f})")


if __name__ == "__main__":
    main()
