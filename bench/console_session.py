"""A long console session: does a late message cost what an early one does?

One session is the console's world (hrcplan.serve.ConsoleWorld) in process, on
the paper's example with Kairos, its clock so slow (--time-scale 0.001) that no
action ends: the first plan, then MESSAGES messages from one tab, each sent once
the one before came back (a ``facts`` that changes nothing, with a 200-character
``why``: a chatty tab). A message's cost is the time from the tab's send to its
echo to every tab. Reported per tree: the first plan's latency, the median cost
of the first and of the last WINDOW messages, and their ratio late/early
(goal: at most 1.2x); each as the median (min-max) of --repeat sessions.

"Before" is the commit --before, unpacked with ``git archive``; "after" is this
working tree. Each session runs in a child process with its tree first on the
path, and before and after alternate (interleaved), so other load on the
machine falls on both alike.

    python bench/console_session.py [--repeat 10] [--before 34a290c] [--messages 1500]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))
from compare import BEFORE, environment, unpack  # noqa: E402

MESSAGES = 1500
WINDOW = 100
GOAL = 1.2


async def _session(messages: int) -> dict[str, Any]:
    """One session in this process's tree: the first plan's latency and each message's
    cost, in seconds."""
    from hrcplan.controller import Controller, Settings
    from hrcplan.pipeline import planner_named
    from hrcplan.planners import Options
    from hrcplan.scenario import load_scenario
    from hrcplan.serve import ConsoleWorld, OperatorClock, Robots

    scenario = load_scenario(ROOT / "problems" / "paper.yaml")
    controller = Controller(scenario, planner_named("kairos", Options(timeout_s=60, seed=1)),
                            Settings(), clock=OperatorClock(0.001))
    world = ConsoleWorld(controller, Robots.SIMULATED)
    began = time.perf_counter()
    client = world.join()
    world.hear(client, json.dumps({"type": "start"}))  # the operator's Start
    while '"type":"plan"' not in await client.outbox.get():
        pass
    first_plan = time.perf_counter() - began
    while True:  # the plan's dispatches
        try:
            await asyncio.wait_for(client.outbox.get(), 0.5)
        except TimeoutError:
            break
    costs = []
    for i in range(messages):
        text = json.dumps({"type": "facts", "add": [["at", "green", "wp3"]],
                           "why": f"message {i}: " + "chatter " * 25})
        sent = time.perf_counter()
        world.hear(client, text)
        while '"type":"facts"' not in (line := await client.outbox.get()):
            assert '"type":"error"' not in line, line
        costs.append(time.perf_counter() - sent)
    world.stop("the session is over", wait_s=10)
    return {"first_plan": first_plan, "costs": costs}


def child(messages: int) -> None:
    print(json.dumps(asyncio.run(_session(messages))))


def session(tree: Path, messages: int, env: dict[str, str]) -> dict[str, float]:
    code = (f"import sys; sys.path.insert(0, {str(tree)!r}); sys.path.insert(1, "
            f"{str(Path(__file__).parent)!r}); import console_session; "
            f"console_session.child({messages})")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=tree, env=env, check=False)
    if done.returncode != 0:
        raise SystemExit(f"a session in {tree} failed:\n{done.stderr}")
    got = json.loads(done.stdout.strip().splitlines()[-1])
    early = statistics.median(got["costs"][:WINDOW])
    late = statistics.median(got["costs"][-WINDOW:])
    return {"first_plan": got["first_plan"], "early": early, "late": late,
            "ratio": late / early}


def _shown(values: list[float], scale: float = 1.0, unit: str = "") -> str:
    return (f"{statistics.median(values) * scale:.3g}{unit} "
            f"({min(values) * scale:.3g}-{max(values) * scale:.3g})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=10)
    parser.add_argument("--before", default=BEFORE)
    parser.add_argument("--messages", type=int, default=MESSAGES)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="hrcplan-bench-") as tmp:
        scratch = Path(tmp)
        trees = {"before": unpack(args.before, scratch / "before"), "after": ROOT}
        env = environment(scratch / "user-cache")
        for tree in trees.values():  # fills the user cache and the bytecode cache
            session(tree, 10, env)
        print(f"before: {args.before}, after: this tree; {args.repeat} interleaved sessions "
              f"of {args.messages} messages; median (min-max)", flush=True)
        results: dict[str, list[dict[str, float]]] = {name: [] for name in trees}
        for _ in range(args.repeat):
            for name, tree in trees.items():
                results[name].append(session(tree, args.messages, env))
    print(f"{'tree':<7} {'first plan':>22} {'early message':>24} {'late message':>24} "
          f"{'late/early':>20}")
    for name, rows in results.items():
        def column(key: str, rows: list[dict[str, float]] = rows) -> list[float]:
            return [r[key] for r in rows]

        print(f"{name:<7} {_shown(column('first_plan'), 1, ' s'):>22} "
              f"{_shown(column('early'), 1e3, ' ms'):>24} "
              f"{_shown(column('late'), 1e3, ' ms'):>24} {_shown(column('ratio'), 1, 'x'):>20}")
    after = statistics.median(r["ratio"] for r in results["after"])
    first = (statistics.median(r["first_plan"] for r in results["after"])
             / statistics.median(r["first_plan"] for r in results["before"]))
    print(f"\nlate/early after: {after:.2f}x (goal <= {GOAL}x: "
          f"{'met' if after <= GOAL else 'NOT met'}); first plan after/before: {first:.2f}")


if __name__ == "__main__":
    main()
