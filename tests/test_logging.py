"""-v says what runs on stderr; without it hrcplan is quiet."""

from __future__ import annotations

import subprocess
import sys

from tests.conftest import PAPER, ROOT


def _plan(*flags: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "hrcplan", "plan", str(PAPER), "-p", "kairos",
                           "--json", *flags], capture_output=True, text=True, cwd=ROOT,
                          check=True)


def test_quiet_by_default() -> None:
    assert _plan().stderr == ""


def test_verbose_names_each_planner_call_val_and_the_cache() -> None:
    said = _plan("-v").stderr.splitlines()
    assert any(line.startswith("hrcplan: kairos: a plan after ") for line in said), said
    assert any(line.startswith("hrcplan: VAL: valid, value 25 ") for line in said), said
    assert not any("run in " in line for line in said), "command lines are for -vv"
    commands = [line for line in _plan("-vv").stderr.splitlines() if "run in " in line]
    assert len(commands) == 2 and "kairos" in commands[0] and "Validate" in commands[1]


def test_verbose_shows_the_plans_a_simulation_makes() -> None:
    done = subprocess.run([sys.executable, "-m", "hrcplan", "simulate", str(PAPER), "-p", "kairos",
                           "--timeline", "paper-distracted", "--json", "-v"],
                          capture_output=True, text=True, cwd=ROOT, check=True)
    plans = [line for line in done.stderr.splitlines() if line.startswith("hrcplan: plan ")]
    assert plans == ["hrcplan: plan 0 (initial) at t=0: 7 actions, cost 25",
                     "hrcplan: plan 1 (state-change) at t=50: 8 actions, cost 32.75"]
