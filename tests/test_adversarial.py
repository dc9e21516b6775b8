"""Inputs a careless user or an attacker would give: each is one clear error naming the
file and where in it, with the error's exit code, never a traceback or a hang."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from hrcplan.domain import load_domain
from hrcplan.durative import MAX_DEPTH
from hrcplan.errors import DomainError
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


@pytest.mark.parametrize("value", ["nan", "inf", "-5", "1e400", "1e3", "5_0", "0x10", "1" * 50,
                                   "7.", ".5"])
def test_a_duration_is_a_pddl_number(tmp_path: Path, value: str) -> None:
    # nan and inf were internal errors; -5 sent the portfolio into Kairos for its whole
    # time limit; 5_0 (which Python reads) a planner refused, naming a temporary copy;
    # so did Kairos 7. (an unknown constant to it).
    directory = _domain(tmp_path, "(= ?duration 50)", f"(= ?duration {value})")
    with pytest.raises(DomainError, match=r"domain\.pddl: line 23, column 15: action move: "
                       r"its duration must be \(= \?duration NUMBER\), NUMBER not negative"):
        load_domain(directory)


@pytest.mark.parametrize("value", ["0", "2.5", "1000000", "7.25"])
def test_durations_pddl_reads(tmp_path: Path, value: str) -> None:
    directory = _domain(tmp_path, "(= ?duration 50)", f"(= ?duration {value})")
    assert load_domain(directory).actions["move"].duration == float(value)


@pytest.mark.parametrize("value", ["nan", "1e400", "1_0"])
def test_a_cost_term_and_a_state_effect_hold_pddl_numbers(tmp_path: Path, value: str) -> None:
    from hrcplan.durative import read_durative
    from hrcplan.twin import state_effects

    directory = _domain(tmp_path, "(+ (base-cost) (+ (+ (knowledge ?a) (motivation ?a)) "
                        "(capacity ?a ?to)))", f"(+ (* {value} (base-cost)) (+ (+ (knowledge ?a) "
                        "(motivation ?a)) (capacity ?a ?to)))")
    with pytest.raises(DomainError, match=rf"action move's cost term .*: '{value}' is not a "
                       "number; give a number like 50"):
        load_domain(directory)
    text = (ROOT / "domains" / "paper-interact" / "domain.pddl").read_text()
    assert "(assign (motivation ?h) 0)" in text
    text = text.replace("(assign (motivation ?h) 0)", f"(assign (motivation ?h) {value})")
    with pytest.raises(DomainError, match=r"action encourage: .*: the simulator applies "
                       "numeric effects by a number; give a number like 50"):
        state_effects(read_durative(text, Path("domain.pddl")), Path("domain.pddl"))


@pytest.mark.parametrize(("old", "new", "message"), [
    # Each of these went on to the generated twin, whose parser named neither the file
    # the mistake is in nor its line ("'NumericFunction' object is not iterable").
    ("(domain hrc-boxes)", "(domain)", r"line 5, column 9: expected \(domain NAME\)"),
    ("(domain hrc-boxes)", "(domain (x))", r"line 5, column 9: expected \(domain NAME\)"),
    ("(define (domain hrc-boxes)", "(define", r"line 5, column 1: the domain has no name"),
    (":strips", "(x)", r"line 6, column 3: expected \(:requirements :strips"),
    ("(hand-free ?a - agent))", "(hand-free ?a - agent) ())",
     r"line 13, column 28: '\(\)' in :predicates: expected \(NAME"),
    ("(base-cost)", "(?base-cost)", r"line 18, column 5: '\(\?base-cost\)' in :functions"),
    ("          location)", "          (location))", r"line 7, column 3: \(:types \.\.\.\) lists"),
    ("(:durative-action grasp", "(:durative-action move",
     r"line 30, column 3: a second action named move"),
])
def test_declarations_are_checked_where_they_are_written(tmp_path: Path, old: str, new: str,
                                                         message: str) -> None:
    with pytest.raises(DomainError, match=rf"domain\.pddl: {message}"):
        load_domain(_domain(tmp_path, old, new))


@pytest.mark.parametrize("twin", [False, True])
@pytest.mark.parametrize(("old", "new"), [
    ("          location)", "          location - place place - location)"),
    ("agent box - locatable", "agent box - locatable locatable - locatable"),
])
def test_types_in_a_circle_are_an_error_not_a_hang(tmp_path: Path, old: str, new: str,
                                                   twin: bool) -> None:
    # With a hand-written twin nothing else noticed: walking up the types never ended
    # (a subprocess, so that a hang fails the test).
    done = _render(tmp_path, _domain(tmp_path, old, new, twin))
    assert done.returncode == 3
    assert re.search(r"domain\.pddl: line 7, column 3: the types .* go round in a circle",
                     done.stderr), done.stderr


@pytest.mark.parametrize(("old", "new", "message"), [
    # Kairos called the first "unsolvable", LPG crashed, Fast Downward refused it.
    (CONDITION, "(at start (flies ?a))", "flies is not declared in :predicates"),
    (CONDITION, "(at start (at ?a))", r"at takes 2 argument\(s\), here 1"),
    (CONDITION, "(at start (at ?zz ?from))", r"\?zz is not a parameter of move"),
    (CONDITION, "(at start (not (hand-fre ?a)))", "hand-fre is not declared"),
])
def test_literals_use_declared_predicates_and_parameters(tmp_path: Path, old: str, new: str,
                                                         message: str) -> None:
    with pytest.raises(DomainError, match=rf"domain\.pddl: line 24, column \d+: action move: "
                       f"{message}"):
        load_domain(_domain(tmp_path, old, new))


def test_equality_is_no_predicate_to_declare(tmp_path: Path) -> None:
    directory = _domain(tmp_path, CONDITION, "(at start (and (at ?a ?from) (not (= ?from ?to))))",
                        twin=True)
    assert "move" in load_domain(directory).actions


def test_lines_are_counted_as_an_editor_counts_them(tmp_path: Path) -> None:
    # A form feed was a line end too: every line after it was named one too far.
    directory = _domain(tmp_path, "(:requirements", "\f\n(:requirements")
    text = (directory / "domain.pddl").read_text().replace("(at ?a ?from))\n    :effect",
                                                          "(at ?a ?from)\n    :effect", 1)
    (directory / "domain.pddl").write_text(text)
    with pytest.raises(DomainError, match=r"line 31, column 3: action move: unexpected"):
        load_domain(directory)


def test_bytes_that_are_not_utf8_are_named_by_line_and_column(tmp_path: Path) -> None:
    directory = _domain(tmp_path, "(domain hrc-boxes)", "(domain hrc-boxes)")
    text = (directory / "domain.pddl").read_bytes()
    (directory / "domain.pddl").write_bytes(text.replace(b"hrc-boxes", b"hrc-b\xe9xes", 1))
    with pytest.raises(DomainError, match=r"domain\.pddl: byte \d+ is not UTF-8 text \(line 5, "
                       r"column 22\); save it as UTF-8"):
        load_domain(directory)
    scenario = tmp_path / "scenario.yaml"
    scenario.write_bytes(PAPER.read_bytes().replace(b"name: paper", b"name: p\xc3\xa9p\xff"))
    done = subprocess.run([sys.executable, "-m", "hrcplan", "plan", str(scenario)],
                          capture_output=True, text=True, cwd=tmp_path, timeout=60)
    assert done.returncode == 2
    assert "scenario.yaml: byte" in done.stderr
    assert "is not UTF-8 text (line 3, column 10); save the file as UTF-8" in done.stderr


def test_a_domain_file_is_as_large_as_an_input_file_at_most(tmp_path: Path) -> None:
    from hrcplan.reading import MAX_INPUT_BYTES

    directory = _domain(tmp_path, "(define", "; " + "x" * MAX_INPUT_BYTES + "\n(define")
    with pytest.raises(DomainError, match=r"domain\.pddl: larger than 4 MiB"):
        load_domain(directory)


def test_a_directory_named_like_a_shipped_example_says_which_is_meant(tmp_path: Path) -> None:
    (tmp_path / "paper").mkdir()  # e.g. an --out directory
    done = subprocess.run([sys.executable, "-m", "hrcplan", "plan", "paper"],
                          capture_output=True, text=True, cwd=tmp_path, timeout=60)
    assert done.returncode == 2
    assert "paper: is a directory here, not a scenario file; for the shipped scenario of " \
        "that name give its path, " in done.stderr
    assert str(PAPER.resolve()) in done.stderr.replace("\n", "")
