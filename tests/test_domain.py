"""Domains: every shipped one loads; a broken one gets a clear DomainError."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from hrcplan.domain import load_domain
from hrcplan.errors import DomainError
from tests.conftest import DOMAINS, ROOT


@pytest.mark.parametrize("directory", DOMAINS, ids=lambda p: p.name)
def test_every_domain_follows_the_convention(directory: Path) -> None:
    domain = load_domain(directory)
    assert domain.actions and set(domain.cost_location) == set(domain.actions)
    for action in domain.actions.values():
        assert action.parameters[0][1] == "agent"
        assert action.duration > 0
    assert domain.predicates["at"] == 2


def test_paper_domain_semantics_come_from_the_file() -> None:
    domain = load_domain(ROOT / "domains" / "paper")
    grasp = domain.ground("grasp", ("human", "blue", "wp4"))
    assert grasp.duration == 10
    assert grasp.cond_pos["start"] == {("hand-free", "human"), ("at", "blue", "wp4")}
    assert grasp.cond_pos["over"] == {("at", "human", "wp4")}
    assert grasp.delete["start"] == {("hand-free", "human"), ("at", "blue", "wp4")}
    assert grasp.add["end"] == {("holding", "human", "blue")}
    assert domain.cost_location == {"move": 2, "grasp": 2, "place": 2}


def _broken(tmp_path: Path, file: str, old: str, new: str) -> Path:
    """A copy of the paper domain with ``old`` replaced by ``new`` (``|`` separates pairs)."""
    directory = tmp_path / "domain"
    shutil.copytree(ROOT / "domains" / "paper", directory)
    text = (directory / file).read_text()
    for before, after in zip(old.split("|"), new.split("|"), strict=True):
        assert before in text
        text = text.replace(before, after, 1)
    (directory / file).write_text(text)
    return directory


@pytest.mark.parametrize(("file", "old", "new", "message"), [
    ("domain.pddl", "(:durative-action move", "(:durative-action move (",
     r"domain\.pddl: line \d+, column \d+"),
    ("domain.pddl", "(base-cost)\n", "\n", "missing the agent-state functions base-cost"),
    ("classical.pddl", ":parameters (?a - agent ?from ?to - location)",
     ":parameters (?a - agent ?to - location ?from - location ?x - location)",
     r"action move takes \(agent location location\) in domain\.pddl"),
    ("classical.pddl", "(increase (total-cost) (cost-move ?a ?to))",
     "(increase (total-cost) (cost-grasp ?a ?to))",
     r"action move must add \(cost-move \?agent \?location\)"),
    ("classical.pddl", "(:action place|(cost-place ?a ?l))", "(:action drop|(cost-drop ?a ?l))",
     "the twin must match"),
])
def test_broken_domain(tmp_path: Path, file: str, old: str, new: str, message: str) -> None:
    with pytest.raises(DomainError, match=message):
        load_domain(_broken(tmp_path, file, old, new))


def test_missing_file(tmp_path: Path) -> None:
    directory = _broken(tmp_path, "domain.pddl", "(define", "(define")
    (directory / "classical.pddl").unlink()
    with pytest.raises(DomainError, match=r"no classical\.pddl; a domain directory needs"):
        load_domain(directory)
