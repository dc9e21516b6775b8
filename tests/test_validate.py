"""VAL: a plan it rejects is an error with its reason; its working directory is kept
for the process, and never removed by another process."""

from __future__ import annotations

import shutil
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import pytest

from hrcplan import validate as validate_module
from hrcplan.domain import scenario_domain
from hrcplan.errors import InvalidPlan
from hrcplan.pipeline import planner_named, solve
from hrcplan.planners import Options
from hrcplan.scenario import load_scenario
from hrcplan.validate import validate
from tests.conftest import PAPER


def _paper() -> tuple[str, str, str]:
    scenario = load_scenario(PAPER)
    result = solve(scenario, planner_named("kairos", Options()))
    return scenario_domain(scenario).text(False), result.problem, result.plan.to_val()


def _value_elsewhere(domain: str, problem: str, plan: str) -> tuple[float, str]:
    return validate(domain, problem, plan).value, str(validate_module._workdir())


def test_a_rejected_plan_says_why() -> None:
    domain, problem, plan = _paper()
    with pytest.raises(InvalidPlan, match="VAL rejected the plan"):
        validate(domain, problem, plan.splitlines()[0] + "\n")


def test_the_working_directory_is_kept_and_made_anew_if_removed() -> None:
    domain, problem, plan = _paper()
    value = validate(domain, problem, plan).value
    workdir = validate_module._workdir()
    assert validate(domain, problem, plan).value == value
    assert validate_module._workdir() == workdir
    shutil.rmtree(workdir)
    assert validate(domain, problem, plan).value == value
    assert validate_module._workdir() != workdir and validate_module._workdir().is_dir()


def test_workers_have_their_own_and_leave_the_parents_alone() -> None:
    domain, problem, plan = _paper()
    value = validate(domain, problem, plan).value
    mine = validate_module._workdir()
    with ProcessPoolExecutor(max_workers=2) as pool:
        got = list(pool.map(_value_elsewhere, [domain] * 4, [problem] * 4, [plan] * 4))
    assert {v for v, _ in got} == {value}
    theirs = {Path(w) for _, w in got}
    assert mine not in theirs and mine.is_dir()
    assert not any(w.exists() for w in theirs)  # each worker removed its own at its end
