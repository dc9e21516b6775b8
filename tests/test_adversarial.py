"""Inputs a careless user or an attacker would give: each is one clear error naming the
file and where in it, with the error's exit code, never a traceback or a hang."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from hrcplan.domain import load_domain
from hrcplan.durative import MAX_DEPTH
from tests.conftest import PAPER, ROOT

PAPER_DOMAIN = ROOT / "domains" / "paper"


def _domain(tmp_path: Path, old: str, new: str, twin: bool = False) -> Path:
    """The paper domain with ``old`` replaced by ``new`` in domain.pddl; its classical
    twin generated (``twin``: the hand-written one kept)."""
    directory = tmp_path / "domain"
    directory.mkdir()
    text = (PAPER_DOMAIN / "domain.pddl").read_text()
    assert old in text
    (directory / "domain.pddl").write_text(text.replace(old, new, 1))
    if twin:
        shutil.copy(PAPER_DOMAIN / "classical.pddl", directory)
    return directory


def _render(tmp_path: Path, directory: Path) -> subprocess.CompletedProcess[str]:
    """``hrcplan render`` of the paper's scenario in the domain ``directory``."""
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(PAPER.read_text().replace("../domains/paper", str(directory)))
    return subprocess.run([sys.executable, "-m", "hrcplan", "render", str(scenario)],
                          capture_output=True, text=True, cwd=tmp_path, timeout=60)


CONDITION = "(at start (at ?a ?from))"
COST = "(capacity ?a ?to)"


def test_nesting_up_to_the_limit_is_read_by_every_reader(tmp_path: Path) -> None:
    # The action's own levels, and the cost term's, stay within the limit.
    deep = MAX_DEPTH - 10
    directory = _domain(tmp_path, CONDITION, "(at start " + "(and " * deep + "(at ?a ?from)"
                        + ")" * deep + ")")
    assert load_domain(directory).actions["move"].cond_pos["start"] == {("at", "?a", "?from")}


@pytest.mark.parametrize(("old", "new", "where"), [
    (CONDITION, "(at start " + "(and " * 5000 + "(at ?a ?from)" + ")" * 5000 + ")", "line 24"),
    (CONDITION, "(at start " + "(not " * 5000 + "(at ?a ?from)" + ")" * 5000 + ")", "line 24"),
    (COST, "(+ " * 3000 + COST + " 0)" * 3000, "line 28"),
    ("(define", "(" * 100_000 + ")" * 100_000 + "\n(define", "line 5, column 65"),
])
def test_deep_nesting_is_a_domain_error_not_a_recursion_error(tmp_path: Path, old: str,
                                                              new: str, where: str) -> None:
    done = _render(tmp_path, _domain(tmp_path, old, new))
    assert done.returncode == 3, done.stderr
    assert f"domain.pddl: {where}" in done.stderr
    assert f"nested more than {MAX_DEPTH} deep" in done.stderr
    assert "Traceback" not in done.stderr
