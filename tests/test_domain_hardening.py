"""A domain directory as an attacker or a careless author writes it: durative patterns the
generated twin cannot carry, numbers planners do not read, templates that reach out of
their directory or grow without bound."""

from __future__ import annotations

import os
import re
import shutil
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import pytest

from hrcplan.domain import load_domain
from hrcplan.errors import DomainError, InputError, OutputError
from hrcplan.pipeline import PlanStatus, planner_named, solve
from hrcplan.planners import Options
from hrcplan.render import render_problem
from hrcplan.scenario import load_scenario
from tests.conftest import FIXTURES

WORKSHOP = FIXTURES / "domains" / "workshop"


def _workshop(tmp_path: Path, old: str = "", new: str = "") -> Path:
    """A copy of the workshop domain, ``old`` replaced by ``new`` (``|`` separates pairs)."""
    directory = tmp_path / "workshop"
    shutil.copytree(WORKSHOP, directory)
    text = (directory / "domain.pddl").read_text()
    for before, after in zip(old.split("|"), new.split("|"), strict=True):
        assert before in text
        text = text.replace(before, after, 1)
    (directory / "domain.pddl").write_text(text)
    return directory


def test_an_in_progress_marker_is_no_precondition_of_the_twin() -> None:
    # Once, (welding ?x) was a precondition of the twin's weld: Fast Downward "proved"
    # the problem unsolvable. Now it plans, and VAL accepts the plan as scheduled.
    twin = load_domain(WORKSHOP).classical_text
    weld = twin[twin.index("(:action weld"):]
    precondition, effect = weld.split(":effect")
    assert "(welding ?x)" not in precondition.replace("(not (welding ?x))", "")
    assert "(not (welding ?x))" in effect and "(welded ?x)" in effect
    assert "(welding ?x)" not in effect.replace("(not (welding ?x))", "")
    result = solve(load_scenario(FIXTURES / "workshop.yaml"),
                   planner_named("fast-downward", Options(timeout_s=60, seed=1)))
    assert result.status is PlanStatus.SOLVED  # VAL accepted it, against domain.pddl
    assert {a.args[1] for a in result.plan.actions if a.name == "weld"} == {"frame", "bracket"}


WINDOW = """  (:durative-action hold
    :parameters (?a - agent ?x - part ?p - place)
    :duration (= ?duration 30)
    :condition (over all (at ?a ?p))
    :effect (and (at start (steady ?x)) (at end (not (steady ?x)))
                 (at end (increase (total-cost)
                   (+ (base-cost) (+ (+ (knowledge ?a) (motivation ?a)) (capacity ?a ?p)))))))

  (:durative-action weld"""


@pytest.mark.parametrize(("old", "new", "message"), [
    # A fact that holds only while hold runs, needed by weld: the old twin kept
    # (steady ?x) for good, and its plan failed VAL.
    ("(welded ?x - part))|  (:durative-action weld|(at start (part-at ?x ?p))",
     f"(welded ?x - part) (steady ?x - part))|{WINDOW}|(at start (part-at ?x ?p)) "
     "(at start (steady ?x))",
     r"action hold makes \(steady \.\.\.\) hold only while it runs, and action weld needs"),
    # Its own start undoes what it needs: only another action could give it back.
    ("(at start (welding ?x))|(over all (at ?a ?p))",
     "(at start (welding ?x)) (at start (not (part-at ?x ?p)))|(over all (at ?a ?p)) "
     "(over all (part-at ?x ?p))",
     r"action weld: it needs \(part-at \?x \?p\) over all, and its own start changes "
     r"\(part-at \?x \?p\)"),
    ("(at end (welding ?x)))", "(at end (not (welding ?x))))",
     r"action weld: it needs \(not \(welding \?x\)\) at end, and its own start changes"),
    # Two parts of one type: an end deleting another part's marker may delete its own.
    ("(at end (not (welding ?x)))|:parameters (?a - agent ?x - part ?p - place)",
     "(at end (not (welding ?y)))|:parameters (?a - agent ?x - part ?p - place ?y - part)",
     r"action weld: it adds \(welding \?x\) at start and deletes \(welding \?y\) at end, "
     r"which may be one fact"),
    # Fast Downward refused the twin's comparison at plan time (exit 12, "Error in
    # requirements"), after the load had passed.
    ("(over all (at ?a ?p))", "(over all (at ?a ?p)) (at start (<= (knowledge ?a) 5))",
     r"action weld has the numeric condition \(<= \(knowledge \?a\) 5\)"),
], ids=["concurrency", "start-undoes-over-all", "start-undoes-at-end", "aliasing", "numeric"])
def test_what_the_twin_cannot_carry_is_refused_at_load(tmp_path: Path, old: str, new: str,
                                                      message: str) -> None:
    directory = _workshop(tmp_path, old, new)
    with pytest.raises(DomainError, match=message) as error:
        load_domain(directory)
    assert "write classical.pddl by hand" in str(error.value)
    assert str(directory / "domain.pddl") in str(error.value)


def test_parameters_declared_different_are_not_one_fact(tmp_path: Path) -> None:
    directory = _workshop(
        tmp_path, "(at end (not (welding ?x)))|:parameters (?a - agent ?x - part ?p - place)"
        "|(at start (part-at ?x ?p))|:negative-preconditions",
        "(at end (not (welding ?y)))|:parameters (?a - agent ?x - part ?p - place ?y - part)"
        "|(at start (part-at ?x ?p)) (at start (not (= ?x ?y)))|:negative-preconditions :equality")
    twin = load_domain(directory).classical_text
    assert "(not (welding ?y))" in twin and "(welding ?x)" in twin


COST = "(+ (base-cost) (+ (+ (knowledge ?a) (motivation ?a)) (capacity ?a ?p)))"


@pytest.mark.parametrize("value", [".5", "1.", "+2", "1e3", "1_0", "inf", "nan", "-.5"])
def test_a_cost_term_holds_numbers_planners_read(tmp_path: Path, value: str) -> None:
    # Python reads each of these; Kairos refused 1. as an unknown constant, mid-run.
    directory = _workshop(tmp_path, COST, f"(+ {value} {COST})")
    with pytest.raises(DomainError, match=rf"domain\.pddl: line 42, column 20: action weld's "
                       rf"cost term .*'{re.escape(value)}' is not a number"):
        load_domain(directory)


@pytest.mark.parametrize("value", [".5", "1.", "+2", "1e3", "1_0"])
def test_every_number_of_an_action_is_one_planners_read(tmp_path: Path, value: str) -> None:
    directory = _workshop(tmp_path, "(over all (at ?a ?p))",
                          f"(over all (at ?a ?p)) (at start (>= (knowledge ?a) {value}))")
    with pytest.raises(DomainError, match=rf"domain\.pddl: line 35, column 53: action weld: "
                       rf"'{re.escape(value)}' is not a number that planners read"):
        load_domain(directory)


@pytest.mark.parametrize("value", ["1000001", "-99999999", "1." + "0" * 40 + "1"])
def test_every_number_of_an_action_is_of_bounded_size(tmp_path: Path, value: str) -> None:
    # Taken before whatever its size: LPG crashes on long numbers.
    directory = _workshop(tmp_path, "(over all (at ?a ?p))",
                          f"(over all (at ?a ?p)) (at start (>= (knowledge ?a) {value}))")
    with pytest.raises(DomainError, match=r"domain\.pddl: line 35, column 53: action weld: "
                       r".* is larger than 1e\+06 in size, or longer than 40 characters"):
        load_domain(directory)


@pytest.mark.parametrize(("old", "new", "line"), [
    ("?a - agent ?x - part ?p - place)\n    :duration (= ?duration 20)",
     "?a - (either robot human) ?x - part ?p - place)\n    :duration (= ?duration 20)", 31),
    ("(welded ?x - part))", "(welded ?x - part) (near ?x - (either part place)))", 13),
])
def test_an_either_type_is_refused_naming_its_line(tmp_path: Path, old: str, new: str,
                                                   line: int) -> None:
    # It was read as object: the twin's parameter lost its type (the twin did not parse,
    # blaming classical.pddl), and facts of any type were taken.
    with pytest.raises(DomainError, match=rf"domain\.pddl: line {line}, column \d+: .*the type "
                       r"'\(either .*not \(either \.\.\.\); declare a type"):
        load_domain(_workshop(tmp_path, old, new))


def test_the_generated_twin_carries_domain_pddl_requirements(tmp_path: Path) -> None:
    # Without :equality the generated twin does not parse: the error says the cause is
    # domain.pddl's, not the generated file's.
    directory = _workshop(tmp_path, "(at start (part-at ?x ?p))",
                          "(at start (part-at ?x ?p)) (at start (not (= ?a ?a)))")
    with pytest.raises(DomainError, match=r"classical\.pddl \(generated\): cannot parse: .*"
                       r":equality.*the twin is generated from .*domain\.pddl, so the cause "
                       "is there"):
        load_domain(directory)
    # A requirement given twice is written once: Fast Downward refused the twin (exit 12).
    directory = _workshop(tmp_path / "twice", ":negative-preconditions)",
                          ":negative-preconditions :typing :negative-preconditions)")
    assert load_domain(directory).classical_text.count(":negative-preconditions") == 1
    scenario = replace(load_scenario(FIXTURES / "workshop.yaml"), domain_dir=directory)
    result = solve(scenario, planner_named("fast-downward", Options(timeout_s=60, seed=1)))
    assert result.status is PlanStatus.SOLVED


def test_a_roles_file_is_small_and_said_as_written(tmp_path: Path) -> None:
    directory = _workshop(tmp_path)
    (directory / "domain.yaml").write_text("roles:\n" + "  holds: null\n" * 10_000)
    with pytest.raises(DomainError, match=r"domain\.yaml: larger than 64 KiB; a domain\.yaml "
                       "holds its roles"):
        load_domain(directory)
    (directory / "domain.yaml").write_text("roles:\n  location: null\n")
    with pytest.raises(DomainError, match=r"roles\.location: null, but \(capacity"):
        load_domain(directory)


def test_a_negative_cost_is_refused(tmp_path: Path) -> None:
    directory = _workshop(tmp_path, COST, f"(+ -5 {COST})")
    with pytest.raises(DomainError, match=r"action weld's cost term .*: it is -5 with the state "
                       "and base-cost at 0; an action's cost is never negative"):
        load_domain(directory)
    # Not negative at 0, but below 0 with the scenario's base cost: said at rendering,
    # naming the domain (it was a template's ValueError).
    directory = _workshop(tmp_path / "b", COST, "(- (+ (+ (knowledge ?a) (motivation ?a)) "
                          "(capacity ?a ?p)) (base-cost))")
    scenario = replace(load_scenario(FIXTURES / "workshop.yaml"), domain_dir=directory,
                       base_cost=1.0, time_weight=0.0)
    with pytest.raises(DomainError, match=r"workshop/domain\.pddl: the cost term of action "
                       r"weld is negative \(-1\) for robot at bench"):
        render_problem(scenario, load_domain(directory), classical=True)


def test_a_max_cost_beyond_the_classical_limit_is_refused_at_the_first_plan() -> None:
    # The estimated belief (or a timeline, or a sensor) can reach max_cost: with it at 1e6,
    # a run with Fast Downward stopped when the belief got there, blaming the scenario.
    scenario = load_scenario(FIXTURES / "workshop.yaml")
    big = replace(scenario, state=replace(scenario.state, max_cost=1e6))
    domain = load_domain(WORKSHOP)
    render_problem(big, domain)  # the durative problem: the planners take such costs
    with pytest.raises(InputError, match=r"workshop\.yaml: state\.max_cost: 1e\+06 lets an "
                       r"agent's state .* make action walk cost 300000400 for the classical "
                       "twin, above Fast Downward's limit"):
        render_problem(big, domain, classical=True)
    render_problem(replace(scenario, state=replace(scenario.state, max_cost=3e4)), domain,
                   classical=True)


def _templated(tmp_path: Path, template: str) -> tuple[Path, str]:
    directory = _workshop(tmp_path)
    (directory / "problem.pddl.j2").write_text(template)
    scenario = replace(load_scenario(FIXTURES / "workshop.yaml"), domain_dir=directory)
    with pytest.raises(DomainError) as error:
        render_problem(scenario, load_domain(directory))
    assert str(directory / "problem.pddl.j2") in str(error.value)
    return directory, str(error.value)


@pytest.mark.parametrize(("name", "make"), [
    ("domain.pddl", lambda path: path.mkdir()),
    ("problem.pddl.j2", lambda path: os.mkfifo(path)),  # reading it would wait for ever
    ("classical.pddl", lambda path: path.symlink_to(path.parent / "nowhere")),
])
def test_a_domain_file_that_is_not_a_file_is_refused(tmp_path: Path, name: str,
                                                     make: Callable[[Path], None]) -> None:
    # Each was taken for a file that is not there (the shipped template, a generated twin).
    directory = _workshop(tmp_path)
    path = directory / name
    if path.exists():
        path.unlink()
    make(path)
    with pytest.raises(DomainError, match=r"(not a regular file|a broken link) \(a domain "
                       r"file must be a file\): make it one, or remove it"):
        load_domain(directory)


def test_a_template_reads_nothing_outside_its_directory(tmp_path: Path) -> None:
    outside = tmp_path / "secret.txt"
    outside.write_text("the machine's own file")
    directory = _workshop(tmp_path)
    (directory / "notes.j2").symlink_to(outside)
    (directory / "problem.pddl.j2").write_text('{% include "notes.j2" %}')
    scenario = replace(load_scenario(FIXTURES / "workshop.yaml"), domain_dir=directory)
    with pytest.raises(DomainError, match=r"problem\.pddl\.j2: the template 'notes\.j2' is a "
                       "link to .*secret.txt, outside the domain directory"):
        render_problem(scenario, load_domain(directory))


@pytest.mark.parametrize(("template", "message"), [
    ('{% set a = "x" * 10000 %}{{ a * 10000 }}', r"\* would build a value larger"),
    ('{% set a = "x" * 300000 %}{{ (a ~ a ~ a ~ a)|length }}', r"~ builds a value larger"),
    ('{% set a = ["x"] * 600000 %}{{ (a + a)|length }}', r"\+ would build a value larger"),
    ('{{ "x"|center(1000000000) }}', r"the filter center: 1000000000 is larger"),
    ('{{ "x".ljust(1000000000) }}', r"ljust\(\): 1000000000 is larger"),
    ('{{ "%1000000000d" % 1 }}', r"% with a format width"),
    ('{{ "{:>1000000000}".format(1) }}', r"format\(\): a format width"),
    ('{{ range(100000)|join("x" * 100) }}', r"the filter join would build"),
    ('{{ ("a" * 10000).replace("a", "b" * 1000) }}', r"replace\(\) would build"),
    ('{{ ((10 ** 64) ** 64) ** 64 }}', r"\*\* would build"),
])
def test_no_value_a_template_builds_grows_past_the_bound(tmp_path: Path, template: str,
                                                        message: str) -> None:
    # Each once took hundreds of megabytes (a MemoryError traceback) or minutes.
    _, error = _templated(tmp_path, template)
    assert re.search(message, error), error


def test_a_filter_that_asserts_against_its_argument_is_a_template_error(
        tmp_path: Path) -> None:
    _, error = _templated(tmp_path, '{{ "a b"|truncate(-1) }}')  # was an internal error
    assert "the template failed: AssertionError: expected length >= 3" in error


def test_a_template_that_renders_for_ever_is_stopped(tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    import hrcplan.sandbox

    monkeypatch.setattr(hrcplan.sandbox, "MAX_SECONDS", 0.2)
    for template in ("{% for i in range(100000) %}{% for j in range(100000) %}{% endfor %}"
                     "{% endfor %}",
                     "{% macro f(n) %}{% if n %}{{ f(n - 1) }}{{ f(n - 1) }}{% endif %}"
                     "{% endmacro %}{{ f(40) }}"):
        _, error = _templated(tmp_path / str(len(template)), template)
        assert "renders for more than 0.2 s; check its loops" in error


def test_a_poisoned_plan_cache_entry_is_a_miss(tmp_path: Path) -> None:
    import hashlib
    import json
    import os
    import stat

    from hrcplan.cache import KEY_FILE, Entry, PlanCache
    from hrcplan.files import user_cache_dir
    from hrcplan.plan import Plan, PlanAction

    cache = PlanCache(tmp_path / "shared")
    key_file = user_cache_dir() / KEY_FILE  # type: ignore[operator]
    assert stat.S_IMODE(key_file.stat().st_mode) == 0o600
    assert not key_file.is_relative_to(tmp_path)
    honest = Entry("kairos", Plan((PlanAction(0.0, 10.0, "weld", ("robot", "frame", "bench")),
                                   )), 2.0, 0.1, False)
    key = cache.key("a problem")
    cache.put(key, honest)
    assert cache.get(key) == honest
    # Someone who can write the directory puts another problem's plan under the key,
    # with its hash recomputed as it was computed before it was keyed.
    path = next((tmp_path / "shared").rglob(f"{key}.json"))
    stored = json.loads(path.read_text())
    stored["data"]["value"] = 0.5
    for digest in (hashlib.sha256(json.dumps(stored["data"], sort_keys=True).encode()),
                   hashlib.sha256(json.dumps([key, stored["data"]], sort_keys=True).encode())):
        stored["hash"] = digest.hexdigest()
        path.write_text(json.dumps(stored))
        assert cache.get(key) is None
    # Nor can they name a problem's entry: the file name is keyed too.
    assert key != hashlib.sha256(b"a problem").hexdigest()
    # A key others could read proves nothing: refused, saying what to do.
    os.chmod(key_file, 0o644)
    try:
        from hrcplan.cache import _secret

        _secret.cache_clear()
        with pytest.raises(OutputError, match=r"plan-cache\.key: the plan cache's key is not "
                           r"yours alone .*chmod 600"):
            PlanCache(tmp_path / "other")
    finally:
        os.chmod(key_file, 0o600)
        _secret.cache_clear()


def test_a_plan_cache_key_that_is_a_pipe_is_refused_at_once(tmp_path: Path) -> None:
    from hrcplan.cache import _secret

    key_file = tmp_path / "plan-cache.key"
    os.mkfifo(key_file, 0o600)  # reading it would wait for a writer for ever
    with pytest.raises(OutputError, match=r"plan-cache\.key: the plan cache's key is not a "
                       "file; remove it"):
        _secret(key_file)
