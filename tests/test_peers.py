"""Peer domains: roles declared absent, `hrcplan check`, `hrcplan import`, per-scenario
sweep folders, and the manual's walk from another project's domain to Table I."""

from __future__ import annotations

import re
import shlex
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from hrcplan.check import check
from hrcplan.cli_sweep import PAPER as PAPER_OPTION
from hrcplan.cli_sweep import default_out
from hrcplan.domain import load_domain, scenario_domain
from hrcplan.errors import DomainError, InputError
from hrcplan.importer import import_problem
from hrcplan.pipeline import planner_named, solve
from hrcplan.planners import Options
from hrcplan.problem_pddl import read_problem
from hrcplan.render import render_problem
from hrcplan.scenario import load_scenario
from tests.conftest import PAPER, ROOT

FACTORY = ROOT / "tests" / "fixtures" / "factory"
KITCHEN = ROOT / "problems" / "kitchen.yaml"


def _copy(tmp_path: Path, source: Path, edits: tuple[tuple[str, str, str], ...] = ()) -> Path:
    """A copy of ``source`` (a folder) with ``(file, old, new)`` replacements."""
    target = tmp_path / source.name
    shutil.copytree(source, target)
    for file, old, new in edits:
        text = (target / file).read_text()
        assert old in text, (file, old)
        (target / file).write_text(text.replace(old, new))
    return target


@pytest.mark.parametrize(("roles", "message"), [
    ("{holds: null, hands_free: hands-empty}",
     r"roles\.holds: null, but action take moves \?i from \(item-at \?i \?p\) to "
     r"\(carries \?a \?i\).*declare roles\.holds: carries"),
    ("{hands_free: null}",
     r"roles\.hands_free: null, but action take takes \(hands-empty \?a\) away"),
    ("{object_at: null, hands_free: hands-empty}",
     r"roles\.object_at is absent \(declared absent\), but carries says what an agent holds"),
    ("{agent_at: null, hands_free: hands-empty}", r"roles\.agent_at: null, but every domain"),
    ("{hands_free: false}", r"roles\.hands_free: expected a type or predicate name, got bool; "
     r"write null"),
])
def test_a_role_declared_absent_that_an_action_needs(tmp_path: Path, roles: str,
                                                      message: str) -> None:
    kitchen = _copy(tmp_path, ROOT / "domains" / "kitchen")
    (kitchen / "domain.yaml").write_text(f"roles: {roles}\n")
    with pytest.raises(DomainError, match=message):
        load_domain(kitchen)


def test_ambiguous_role_says_null_is_an_answer(tmp_path: Path) -> None:
    factory = _copy(tmp_path, FACTORY / "converted")
    (factory / "domain.yaml").unlink()
    with pytest.raises(DomainError, match=r"battery_full, robot_available all fit; declare it "
                       r"in domain\.yaml beside domain\.pddl: roles: \{hands_free: NAME\}, or "
                       r"\{hands_free: null\} if none of them means it"):
        load_domain(factory)


def test_a_domain_without_objects_plans_and_places_none(tmp_path: Path) -> None:
    """The move-and-charge kind of domain: no object type, so object_at (and holds) are
    inferred absent; a scenario's objects would have nowhere to be."""
    folder = tmp_path
    bare = _copy(tmp_path / "bare", FACTORY / "converted", (
        ("domain.pddl", "zone piece)", "zone)"),
        ("domain.pddl", "    (piece_at ?p - piece ?z - zone)\n", ""),
        ("domain.pddl", _between(FACTORY / "converted" / "domain.pddl",
                                 "  (:durative-action transport", "  (:durative-action recharge"),
         "")))
    domain = load_domain(bare)
    assert (domain.roles.object_at, domain.roles.holds, domain.roles.hands_free) == \
        (None, None, None)
    scenario_file = folder / "charge.yaml"
    scenario_file.write_text(f"domain: {bare}\nlocations: [dock, hall]\nagents:\n"
                             "  - {name: r1, type: robot, at: hall}\n"
                             "  - {name: worker, type: human, at: dock}\n"
                             "init: [robot_available r1, robot_available worker, "
                             "charger_at dock]\ngoal: [battery_full r1]\n")
    found = solve(load_scenario(scenario_file),
                  planner_named("kairos", Options(timeout_s=30))).solved()
    assert [a.name for a in found.plan.actions] == ["drive", "recharge"]
    scenario_file.write_text(scenario_file.read_text() + "objects: [{name: p, type: agent, "
                             "at: dock}]\n")
    with pytest.raises(InputError, match=r"charge\.yaml: objects\[0\]\.at: domain shop-floor "
                       r"has no predicate saying where an object is"):
        scenario_domain(load_scenario(scenario_file))


def _between(path: Path, start: str, end: str) -> str:
    text = path.read_text()
    return text[text.index(start):text.index(end)]


def test_check_lists_every_cost_term_problem_and_a_load_names_the_first(
        tmp_path: Path) -> None:
    cost = "(+ (base-cost) (+ (+ (knowledge ?r) (motivation ?r)) (capacity ?r ?to)))"
    broken = _copy(tmp_path, FACTORY / "converted", (
        ("domain.pddl", cost, "(+ (+ (knowledge ?r) (motivation ?r)) (capacity ?r ?to))"),
        ("domain.pddl", "(capacity ?r ?z)", "5"),
    ))
    report = check(broken)
    messages = [str(p) for p in report.domain.problems]
    assert report.exit_code == 3 and len(messages) == 3, messages
    assert [re.search(r"action (\w+)'s cost term", m)[1] for m in messages  # type: ignore[index]
            ] == ["drive", "transport", "recharge"]
    assert "it does not use base-cost" in messages[0] and "capacity" in messages[2]
    with pytest.raises(DomainError) as error:
        load_domain(broken)
    assert str(error.value) == f"{messages[0]} (2 more problems: hrcplan check {broken} " \
                               "lists them all)"


def test_check_reports_roles_and_who_can_act(cli: Callable[..., Any]) -> None:
    result = cli("check", ROOT / "domains" / "kitchen", KITCHEN, "--json")
    assert result.exit_code == 0, result.output
    import json

    data = json.loads(result.output)
    assert data["problems"] == [] and data["warnings"] == []
    assert data["roles"]["hands_free"] == {"name": "hands-empty", "how": "declared"}
    assert data["performers"]["human"] == ["walk", "take", "put", "chop", "cook"]
    shown = cli("check", FACTORY / "converted").output
    assert "hands_free -                declared absent" in shown
    assert "holds      -                absent: no predicate fits" in shown


def test_a_human_who_can_do_nothing_is_warned_of_and_no_experiment_is_about_them(
        tmp_path: Path, cli: Callable[..., Any], monkeypatch: pytest.MonkeyPatch) -> None:
    folder = _copy(tmp_path, FACTORY, tuple(
        ("converted/domain.pddl", f"(:durative-action {a}\n    :parameters (?r - agent",
         f"(:durative-action {a}\n    :parameters (?r - robot")
        for a in ("drive", "transport", "recharge")))
    shown = cli("check", folder / "converted", folder / "factory.yaml")
    assert shown.exit_code == 0
    assert "warning: " in shown.output and "the human worker can perform no action: every " \
        "action's acting agent (its first parameter) is of type robot" in shown.output
    assert "human  none" in shown.output
    monkeypatch.chdir(folder)
    for sweep in (["table1"], ["fig5", "--costs", "0"]):
        refused = cli("sweep", *sweep, "--scenario", "factory.yaml", "--runs", "1")
        assert refused.exit_code == 2, refused.output
        assert "the human worker can perform no action" in refused.output
        assert "an experiment about worker would measure nothing" in refused.output
    assert not (folder / "out").exists()


def _parsed(text: str, where: Path) -> tuple[object, ...]:
    problem = read_problem(text, where)
    return (problem.domain, sorted(problem.objects), problem.facts, sorted(problem.numbers),
            sorted(map(str, problem.goal)), problem.metric)


def test_an_imported_problem_renders_the_same_and_plans_at_the_same_cost(
        tmp_path: Path) -> None:
    original = load_scenario(KITCHEN)
    domain = scenario_domain(original)
    rendered = render_problem(original, domain)
    (tmp_path / "kitchen.pddl").write_text(rendered)
    out = tmp_path / "imported" / "kitchen.yaml"
    out.parent.mkdir()
    imported = import_problem(tmp_path / "kitchen.pddl", ROOT / "domains" / "kitchen", out)
    assert out.read_text() == imported.text and imported.notes == ()
    again = load_scenario(out)
    assert _parsed(render_problem(again, scenario_domain(again)), out) == \
        _parsed(rendered, out)
    planner = planner_named("kairos", Options(timeout_s=30))
    first, second = (solve(s, planner).solved() for s in (original, again))
    assert first.validation.value == second.validation.value
    assert first.plan.actions == second.plan.actions


def test_import_reports_what_a_scenario_cannot_carry(tmp_path: Path,
                                                     cli: Callable[..., Any]) -> None:
    text = (FACTORY / "original" / "problem.pddl").read_text()
    text = text.replace("(charger_at dock)", "(charger_at dock) (= (speed r1) 2) "
                        "(at 40 (charger_at storage)) (= (knowledge r2) 12)")
    text = text.replace("(piece_at p2 assembly)", "(piece_at p2 assembly) (not (piece_at p1 "
                        "dock))")
    problem = tmp_path / "problem.pddl"
    problem.write_text(text)
    result = cli("import", problem, "--domain", FACTORY / "converted", "-o",
                 tmp_path / "s.yaml")
    assert result.exit_code == 0, result.output
    notes = [line for line in result.output.splitlines() if line.startswith("note: ")]
    assert any("not carried: (= (speed r1) 2)" in n for n in notes)
    assert any("not carried: (at 40 (charger_at storage))" in n for n in notes)
    assert any("not carried: the goal (not (piece_at p1 dock))" in n for n in notes)
    assert any("not carried: the metric (minimize (total-time))" in n for n in notes)
    assert any("the scenario's max_cost is 12" in n for n in notes)
    assert load_scenario(tmp_path / "s.yaml").state.max_cost == 12
    wrong = cli("import", problem, "--domain", ROOT / "domains" / "kitchen")
    assert wrong.exit_code == 2 and "a problem of domain shop-floor, but" in wrong.output
    (tmp_path / "bad.pddl").write_text(text.replace("(robot_at r2 storage)", ""))
    missing = cli("import", tmp_path / "bad.pddl", "--domain", FACTORY / "converted", "-o",
                  tmp_path / "bad.yaml")
    assert missing.exit_code == 2 and "no (robot_at r2 LOCATION) in :init" in missing.output
    assert not (tmp_path / "bad.yaml").exists()


def test_default_sweep_folders_per_scenario() -> None:
    kind = Path("out/table1")
    assert default_out(kind, PAPER_OPTION) == kind
    assert default_out(kind, PAPER) == kind
    assert default_out(kind, KITCHEN) == Path("out/table1-kitchen")
    assert default_out(Path("out/grid"), Path("problems/grids/sensitivity.yaml")) == \
        Path("out/grid-sensitivity")


def _walk_commands() -> list[tuple[list[str], int]]:
    """The manual's walk-through: each ``hrcplan`` line of its bash blocks, and the exit
    code its ``# exit N`` comment gives (0 without one)."""
    page = (ROOT / "docs" / "peers.md").read_text()
    commands = []
    for block in re.findall(r"```bash\n(.*?)```", page, re.S):
        for line in block.splitlines():
            if line.startswith("hrcplan "):
                code = re.search(r"# exit (\d)", line)
                commands.append((shlex.split(line, comments=True)[1:],
                                 int(code[1]) if code else 0))
    return commands


def test_the_manuals_walk_from_another_projects_domain_to_table1(
        tmp_path: Path, cli: Callable[..., Any], monkeypatch: pytest.MonkeyPatch) -> None:
    folder = _copy(tmp_path, FACTORY)
    monkeypatch.chdir(folder)
    commands = _walk_commands()
    assert [c[0][0] for c in commands] == ["check", "check", "import", "check", "plan",
                                           "sweep"]
    for args, code in commands:
        result = cli(*args)
        assert result.exit_code == code, (args, result.output)
    imported = load_scenario(folder / "imported.yaml")
    final = load_scenario(folder / "factory.yaml")
    assert [a for a in final.agents if a.name != "worker"] == list(imported.agents)
    assert (final.objects, final.goal) == (imported.objects, imported.goal)
    assert set(final.init) - set(imported.init) == {("robot_available", "worker"),
                                                    ("battery_full", "worker")}
    assert (folder / "out" / "table1-factory" / "table1.csv").is_file()
