"""The shipped examples: found by name or by path, listed by hrcplan examples."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from hrcplan.errors import InputError
from hrcplan.examples import Kind, examples, given_or_shipped, locate
from hrcplan.scenario import load_scenario
from hrcplan.timeline import load_timeline
from tests.conftest import DOMAINS, PAPER, PROBLEMS, ROOT, SCENARIOS

Cli = Callable[..., Any]


def test_every_file_of_problems_and_domains_is_an_example() -> None:
    shipped = {(e.kind, e.path) for e in examples()}
    assert shipped == {
        *((Kind.SCENARIO, p) for p in SCENARIOS),
        *((Kind.TIMELINE, p) for p in (PROBLEMS / "timelines").glob("*.yaml")),
        *((Kind.GRID, p) for p in (PROBLEMS / "grids").glob("*.yaml")),
        *((Kind.DOMAIN, p) for p in DOMAINS),
    }
    assert all(e.description for e in examples())
    assert [e.name for e in examples(Kind.SCENARIO)] == sorted(p.stem for p in SCENARIOS)


def test_a_name_is_the_shipped_file_from_any_directory(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert locate(Path("paper"), Kind.SCENARIO) == PAPER
    assert locate(Path("problems/paper.yaml"), Kind.SCENARIO) == PAPER  # the default's path
    assert locate(Path("sensitivity"), Kind.GRID) == PROBLEMS / "grids" / "sensitivity.yaml"
    timeline = load_timeline(Path("paper-distracted"), load_scenario(Path("paper")), ["grasp"])
    assert timeline.path == PROBLEMS / "timelines" / "paper-distracted.yaml"


def test_a_path_is_taken_as_given(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(ROOT)
    assert locate(Path("problems/paper.yaml"), Kind.SCENARIO) == Path("problems/paper.yaml")
    assert load_scenario(Path("problems/paper.yaml")).path == Path("problems/paper.yaml")


def test_a_path_wins_over_a_name(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    mine = PAPER.read_text().replace("name: paper", "name: mine").replace(
        "../domains/paper", "paper")  # a shipped domain, by name
    Path("paper").write_text(mine)
    assert locate(Path("paper"), Kind.SCENARIO) == Path("paper")
    assert given_or_shipped(Path("paper"), Kind.SCENARIO) == Path("paper")
    loaded = load_scenario(Path("paper"))
    assert (loaded.name, loaded.domain_dir) == ("mine", ROOT / "domains" / "paper")


def test_an_unknown_name_lists_the_shipped_ones() -> None:
    with pytest.raises(InputError, match=r"^nope: no such file; check the path, or name a "
                       r"shipped scenario: assembly, kitchen, paper, paper-interact, team "):
        load_scenario(Path("nope"))
    with pytest.raises(InputError, match=r"shipped timeline: assembly-forgets, paper-distracted"):
        locate(Path("paper"), Kind.TIMELINE)  # a scenario's name is no timeline's
    assert given_or_shipped(Path("nope"), Kind.SCENARIO) == Path("nope")


def test_the_command_line_takes_names(cli: Cli, tmp_path: Path,
                                      monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    result = cli("simulate", "paper", "--timeline", "paper-distracted", "--json")
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["replans"] == 1
    result = cli("sweep", "table1", "--scenario", "nope", "--runs", "1")
    assert result.exit_code == InputError.exit_code
    assert "give --scenario a path, or the name of a shipped scenario: assembly," in " ".join(
        result.stderr.split())


def test_examples_lists_them(cli: Cli) -> None:
    listed = json.loads(cli("examples", "--json").stdout)["examples"]
    assert [(e["kind"], e["name"]) for e in listed] == [
        (e.kind.value, e.name) for e in examples()]
    assert {"name": "paper", "kind": "scenario", "path": str(PAPER),
            "description": "The paper's scenario (ICRA 2022, Fig. 3): a robot and a human "
            "must bring the green box from wp3 to wp2 and the blue box from wp4 to wp5."
            } in listed
    table = cli("examples").stdout
    assert "paper-distracted" in table and "sensitivity" in table
