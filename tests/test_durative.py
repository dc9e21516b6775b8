"""The durative domain's reader: what it reads, and what it refuses with the line and column."""

from __future__ import annotations

from pathlib import Path

import pytest

from hrcplan.durative import ActionSchema, action_schemas, read_durative
from hrcplan.errors import DomainError

PATH = Path("d.pddl")
HEAD = "(define (domain d)\n  (:requirements :durative-actions)\n"


def _schemas(actions: str) -> dict[str, ActionSchema]:
    return dict(action_schemas(read_durative(HEAD + actions + ")\n", PATH), PATH))


def test_literals_by_time_point_numeric_parts_left_out() -> None:
    (act,) = _schemas("""  (:durative-action act :parameters (?a ?b - thing)
    :duration (= ?duration 7)
    :condition (and (at start (and (p ?a) (not (q ?b)))) (over all (r ?a))
                    (at start (< (f ?a) 5)))
    :effect (and (at start (not (p ?a))) (at end (q ?b)) (at end (increase (f ?a) 1))))
""").values()
    assert act.parameters == (("?a", "thing"), ("?b", "thing"))
    assert act.duration == 7
    assert act.cond_pos == {"start": {("p", "?a")}, "over": {("r", "?a")}, "end": set()}
    assert act.cond_neg["start"] == {("q", "?b")}
    assert act.add == {"start": set(), "end": {("q", "?b")}}
    assert act.delete == {"start": {("p", "?a")}, "end": set()}


def test_an_instantaneous_action_needs_at_start_and_does_at_end() -> None:
    (act,) = _schemas("  (:action go :parameters (?a) :precondition (p ?a)\n"
                      "    :effect (and (not (p ?a)) (q ?a)))\n").values()
    assert act.duration == 0
    assert act.cond_pos["start"] == {("p", "?a")}
    assert act.add["end"] == {("q", "?a")}
    assert act.delete["end"] == {("p", "?a")}


ACTION = ("  (:durative-action act :parameters (?a)\n    :duration (= ?duration 7)\n"
          "    :condition (at start (p ?a))\n    :effect (at end (q ?a)))\n")


@pytest.mark.parametrize(("old", "new", "message"), [
    ("(at start (p ?a))", "(at start (or (p ?a) (q ?a)))",
     r"line 6, column 26: action act: '\(or \(p \?a\) \(q \?a\)\)' is not a literal"),
    ("(at end (q ?a))", "(at end (forall (?b) (q ?b)))",
     r"line 7, column 21: action act: '\(forall"),
    ("(at start (p ?a))", "(p ?a)", r"line 6, column 16: action act: '\(p \?a\)' needs a time"),
    ("(= ?duration 7)", "(<= ?duration 7)",
     r"line 5, column 15: action act: its duration must be \(= \?duration NUMBER\)"),
    (":effect", ":effects", r"line 4, column 3: action act: unexpected ':effects'"),
    (":parameters (?a)", ":parameters (?a) (",
     r"line 4, column 42: action act: unexpected '\(:duration"),
    (":duration (= ?duration 7)\n", "", r"line 4, column 3: action act has no :duration"),
])
def test_what_the_reader_refuses(old: str, new: str, message: str) -> None:
    assert old in ACTION
    with pytest.raises(DomainError, match=message):
        _schemas("\n" + ACTION.replace(old, new, 1))


def test_parentheses_and_sections() -> None:
    with pytest.raises(DomainError, match=r"line 4, column 1: a '\)' closes nothing"):
        read_durative(HEAD + ")\n)\n", PATH)
    with pytest.raises(DomainError, match=r"line 1, column 1: this '\(' is never closed"):
        read_durative(HEAD, PATH)
    with pytest.raises(DomainError, match=r"line 3, column 3: unexpected '\(:derived"):
        read_durative(HEAD + "  (:derived (p ?a) (q ?a)))\n", PATH)
