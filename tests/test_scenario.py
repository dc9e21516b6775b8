"""Scenario and agent-state files: what loads, and the error each bad input gets."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import yaml

from hrcplan import scenario as scenario_module
from hrcplan.domain import check_scenario, load_domain, scenario_domain
from hrcplan.errors import InputError
from hrcplan.scenario import AgentKind, AgentState, Scenario, load_scenario
from tests.conftest import PAPER, SCENARIOS


def test_paper_scenario_loads() -> None:
    s = load_scenario(PAPER)
    assert [(a.name, a.kind, a.location) for a in s.agents] == [
        ("robot", AgentKind.ROBOT, "wp1"), ("human", AgentKind.HUMAN, "wp4")]
    assert s.locations == ("wp1", "wp2", "wp3", "wp4", "wp5")
    facts = s.initial_facts(scenario_domain(s).roles)
    assert ("at", "blue", "wp4") in facts
    assert ("hand-free", "robot") in facts
    assert s.goal == (("at", "green", "wp2"), ("at", "blue", "wp5"))
    assert s.state.of("human").knowledge == 1
    assert s.state.max_cost == 10


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_every_scenario_matches_its_domain(path: Path) -> None:
    s = load_scenario(path)
    check_scenario(s, load_domain(s.domain_dir))


def test_capacity_default_and_overrides() -> None:
    state = AgentState(knowledge=1, motivation=2, capacity_default=3, capacity=(("wp5", 9),))
    assert state.capacity_at("wp1") == 3
    assert state.capacity_at("wp5") == 9
    assert state.cost_at("wp5") == 12
    assert state.with_component("capacity", 4, "wp1").capacity_at("wp1") == 4
    assert state.with_component("capacity", 0, None).capacity_at("wp5") == 0
    assert state.with_component("motivation", 10, None).motivation == 10


def test_state_file_overrides_scenario_state(tmp_path: Path) -> None:
    state = tmp_path / "state.yaml"
    state.write_text("agents:\n  human: {motivation: 10, capacity: {default: 2, wp5: 7}}\n")
    s = load_scenario(PAPER, state)
    assert s.state.of("human").motivation == 10
    assert s.state.of("human").knowledge == 0  # the file replaces the scenario's section
    assert s.state.of("human").capacity_at("wp5") == 7
    assert s.state.of("human").capacity_at("wp1") == 2
    assert s.state.of("robot") == AgentState()


def test_duplicate_names_are_rejected_by_the_model() -> None:
    s = load_scenario(PAPER)
    with pytest.raises(InputError, match=r"names used twice: wp1"):
        Scenario(s.name, s.path, s.domain_dir, s.agents, (*s.locations, "wp1"), s.objects,
                 s.init, s.goal)


def _paper_with(tmp_path: Path, **changes: object) -> Path:
    data = yaml.safe_load(PAPER.read_text())
    data["domain"] = str(PAPER.parent / data["domain"])
    for key, value in changes.items():
        if value is None:
            del data[key]
        else:
            data[key] = value
    path = tmp_path / "scenario.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _state_file(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "state.yaml"
    path.write_text(text)
    return path


AGENTS = [{"name": "robot", "type": "robot", "at": "wp1"},
          {"name": "human", "type": "human", "at": "wp4"}]


@pytest.mark.parametrize(("changes", "expected"), [
    ({"agents": [{"name": "robot", "type": "robot", "at": "wp9"}]},
     r"agents\[0\]\.at: unknown location 'wp9'"),
    ({"agents": [{"name": "robot", "type": "drone", "at": "wp1"}]},
     r"agents\[0\]\.type: 'drone' is not an agent type; use robot or human"),
    ({"agents": [{"name": "Robot 1", "type": "robot", "at": "wp1"}]},
     r"agents\[0\]\.name: 'Robot 1' is not a valid PDDL name"),
    ({"agents": [{"type": "robot", "at": "wp1"}]}, r"agents\[0\]: missing field 'name'"),
    ({"agents": []}, "agents: a scenario needs at least one agent"),
    ({"objects": [{"name": "blue", "type": "box", "at": "kitchen"}]},
     r"objects\[0\]\.at: unknown location 'kitchen'"),
    ({"goal": ["at purple wp5"]}, r"goal\[0\]: 'purple' in \(at purple wp5\) is not an agent"),
    ({"goal": "at blue wp5"}, "goal: expected a list"),
    ({"locations": None}, "top level: missing field 'locations'"),
    ({"colour": "red"}, "top level: unknown field 'colour'"),
    ({"base_cost": -1}, r"base_cost: -1 is outside \[0, 1e\+06\]"),
    ({"base_cost": float("inf")}, r"base_cost: expected a finite number, got inf"),
    ({"agents": AGENTS, "state": {"max_cost": float("nan")}},
     r"state\.max_cost: expected a finite"),
    ({"agents": [{"name": "robot", "type": ["robot"], "at": "wp1"}]},
     r"agents\[0\]\.type: \['robot'\] is not an agent type"),
    ({"agents": AGENTS, "state": {"agents": {"human": {"motivation": 11}}}},
     r"state\.agents\.human\.motivation: 11 is outside \[0, 10\]"),
    ({"agents": AGENTS, "state": {"agents": {"alien": {"motivation": 1}}}},
     r"state\.agents\.alien: unknown agent 'alien'"),
    ({"agents": AGENTS, "state": {"agents": {"human": {"capacity": {"wp7": 1}}}}},
     r"state\.agents\.human\.capacity\.wp7: unknown location 'wp7'"),
    ({"agents": AGENTS, "state": {"agents": {"human": {"mood": 1}}}},
     r"state\.agents\.human: unknown field 'mood'"),
    ({"agents": AGENTS, "state": {"agents": {"human": {"knowledge": "low"}}}},
     r"state\.agents\.human\.knowledge: expected a number, got str 'low'"),
])
def test_bad_scenario_names_file_and_field(tmp_path: Path, changes: dict[str, object],
                                           expected: str) -> None:
    path = _paper_with(tmp_path, **changes)
    with pytest.raises(InputError, match=expected) as raised:
        load_scenario(path)
    assert str(raised.value).startswith(f"{path}: ")


@pytest.mark.parametrize(("goal", "expected"), [
    (["on blue wp5"], r"goal\[0\]: 'on' is not a predicate of domain hrc-boxes"),
    (["at blue"], r"goal\[0\]: \(at blue\) gives 1 arguments; at takes 2"),
])
def test_facts_are_checked_against_the_domain(tmp_path: Path, goal: list[str],
                                              expected: str) -> None:
    s = load_scenario(_paper_with(tmp_path, goal=goal))
    with pytest.raises(InputError, match=expected):
        check_scenario(s, load_domain(s.domain_dir))


def test_unknown_object_type(tmp_path: Path) -> None:
    path = _paper_with(tmp_path, objects=[{"name": "blue", "type": "crate", "at": "wp4"}],
                       goal=["at blue wp5"])
    s = load_scenario(path)
    with pytest.raises(InputError, match=r"objects\[0\]\.type: 'crate' is not a type"):
        check_scenario(s, load_domain(s.domain_dir))


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"no such file; check the path"):
        load_scenario(tmp_path / "nope.yaml")


def test_malformed_yaml_names_the_line(tmp_path: Path) -> None:
    path = tmp_path / "broken.yaml"
    path.write_text("name: paper\nagents: [robot\n")
    with pytest.raises(InputError, match=r"broken\.yaml: line \d+, column \d+: not valid YAML"):
        load_scenario(path)


@pytest.mark.parametrize(("written", "value"), [
    ("1e2", 100.0), ("125e-3", 0.125), ("1.0e2", 100.0), ("1.25e-1", 0.125), (".5E1", 5.0)])
def test_numbers_in_exponent_form_are_numbers(tmp_path: Path, written: str,
                                              value: float) -> None:
    """YAML 1.1, which PyYAML reads, takes "1e2" for text; YAML 1.2 and people do not."""
    path = tmp_path / "exponent.yaml"
    path.write_text(_paper_with(tmp_path).read_text().replace("base_cost: 1\n",
                                                              f"base_cost: {written}\n"))
    assert load_scenario(path).base_cost == value


def test_a_number_of_thousands_of_digits_names_its_line(tmp_path: Path) -> None:
    path = tmp_path / "digits.yaml"
    path.write_text(_paper_with(tmp_path).read_text().replace("base_cost: 1\n",
                                                              f"base_cost: {'1' * 5000}\n"))
    with pytest.raises(InputError, match=r"digits\.yaml: line \d+, column \d+: not valid "
                                         r"YAML: a number of 5000 digits, beyond any field"):
        load_scenario(path)


def test_bad_state_file_names_that_file(tmp_path: Path) -> None:
    state = _state_file(tmp_path, "max_cost: 5\nagents:\n  human: {knowledge: 6}\n")
    with pytest.raises(InputError, match=r"state\.yaml: agents\.human\.knowledge: 6 is outside"):
        load_scenario(PAPER, state)


def test_a_checked_scenario_is_read_back_from_the_user_cache(tmp_path: Path) -> None:
    source = tmp_path / "s.yaml"
    source.write_text(PAPER.read_text().replace("../domains/paper", str(PAPER.parent.parent
                                                                          / "domains" / "paper")))
    first = load_scenario(source)
    kept = scenario_module._cache_path(source, source.read_text())
    assert kept is not None and kept.is_file()
    assert load_scenario(source) == first  # read back, whole
    kept.write_text("{damaged")
    assert load_scenario(source) == first  # a damaged entry is a miss, checked anew
    source.write_text(source.read_text().replace("base_cost: 1", "base_cost: 2"))
    assert load_scenario(source).base_cost == 2.0  # another text, another entry


def test_a_kept_scenario_whose_domain_went_away_is_checked_again(tmp_path: Path) -> None:
    domain = tmp_path / "d"
    shutil.copytree(PAPER.parent.parent / "domains" / "paper", domain)
    source = tmp_path / "s.yaml"
    source.write_text(PAPER.read_text().replace("../domains/paper", "d"))
    load_scenario(source)
    shutil.rmtree(domain)
    with pytest.raises(InputError, match=r"s\.yaml: domain: .* is not a directory"):
        load_scenario(source)
