"""-v says what runs on stderr; without it hrcplan is quiet."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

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


def test_every_sweep_takes_verbose_and_its_json_stays_pure(tmp_path: Path) -> None:
    for name in ("table1", "fig5", "sensing", "interaction", "grid"):
        shown = subprocess.run([sys.executable, "-m", "hrcplan", "sweep", name, "--help"],
                               capture_output=True, text=True, cwd=ROOT, check=True).stdout
        assert "--verbose" in shown, name
    done = subprocess.run([sys.executable, "-m", "hrcplan", "sweep", "table1", "--runs", "1",
                           "--workers", "1", "-p", "kairos", "--out", str(tmp_path), "--json",
                           "-v"], capture_output=True, text=True, cwd=ROOT, check=True)
    assert isinstance(json.loads(done.stdout), dict)  # nothing else on stdout
    assert any(line.startswith("hrcplan: kairos: a plan after ") for line in
               done.stderr.splitlines()), done.stderr


def test_verbose_before_the_command_too_and_once() -> None:
    done = subprocess.run([sys.executable, "-m", "hrcplan", "-v", "plan", str(PAPER), "-p",
                           "kairos", "--json", "-v"], capture_output=True, text=True, cwd=ROOT,
                          check=True)
    said = done.stderr.splitlines()
    assert len([line for line in said if line.startswith("hrcplan: VAL: valid")]) == 1, said
