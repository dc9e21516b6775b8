"""Planner faults a real planner will not produce on demand, through a stand-in script."""

from __future__ import annotations

import os
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hrcplan.domain import Domain, load_domain
from hrcplan.errors import (
    InputError,
    PlannerCrashed,
    PlannerNotFound,
    PlannerTimeout,
    PlanParseError,
    Unsolvable,
)
from hrcplan.pipeline import PlanResult, PlanStatus, planner_named, solve
from hrcplan.plan import Plan
from hrcplan.planners import (
    CommandTemplate,
    Lpg,
    Options,
    PlannerFlaked,
    PlannerRun,
    run_planner,
)
from hrcplan.process import Finished, run_process
from hrcplan.scenario import load_scenario
from tests.conftest import PAPER
from tests.test_planners import fake


def _solve(template: CommandTemplate, timeout_s: float = 30) -> None:
    solve(load_scenario(PAPER), planner_named(template, Options(timeout_s=timeout_s))).solved()


def test_crash() -> None:
    with pytest.raises(PlannerCrashed, match=r"(?s)exited with code 3 .*Segmentation fault"):
        _solve(fake("crash"))


def test_garbage_output() -> None:
    with pytest.raises(PlanParseError, match=r"(?s)printed no plan that hrcplan can read.*not a"):
        _solve(fake("garbage"))


def test_unreadable_plan_line() -> None:
    with pytest.raises(PlanParseError, match=r"cannot read plan line 3: '0\.000: \(move"):
        _solve(fake("badline"))


def test_planner_says_unsolvable() -> None:
    with pytest.raises(Unsolvable, match=r"found no plan"):
        _solve(fake("noplan"))


def test_missing_program() -> None:
    with pytest.raises(PlannerNotFound, match=r"no-such-planner .* is not on PATH"):
        _solve(CommandTemplate("no-such-planner DOMAIN PROBLEM"))


def test_a_program_path_that_is_not_executable(tmp_path: Path) -> None:
    (tmp_path / "planner.sh").write_text("echo no\n")  # no chmod +x
    with pytest.raises(PlannerNotFound, match=r"planner\.sh \(from --planner-cmd\) is not an "
                                              "executable program"):
        _solve(CommandTemplate(f"{tmp_path / 'planner.sh'} DOMAIN PROBLEM"))


def test_template_must_name_domain_and_problem() -> None:
    with pytest.raises(InputError, match=r"must .* contain the words DOMAIN and PROBLEM"):
        CommandTemplate("optic-clp")


def test_hang_is_killed_with_its_whole_process_group(tmp_path: Path) -> None:
    pidfile = tmp_path / "child.pid"
    began = time.monotonic()
    # The hanging planner printed a plan block but was cut off: it does not count.
    with pytest.raises(PlannerTimeout, match=r"killed after 1 s without a plan"):
        _solve(fake("hang", str(pidfile)), timeout_s=1)
    assert time.monotonic() - began < 20
    child = int(pidfile.read_text())
    for _ in range(50):  # the orphaned child is reaped by init shortly after the kill
        try:
            os.kill(child, 0)
        except ProcessLookupError:
            break
        time.sleep(0.1)
    else:
        pytest.fail(f"the planner's child process {child} survived the timeout")


def test_a_planner_that_closes_its_output_and_hangs_is_killed_at_the_limit() -> None:
    script = Path(__file__).parent / "fakes" / "planner.py"
    began = time.monotonic()
    finished = run_process([sys.executable, str(script), "mute", "D", "P"], Path("."), 1.0)
    assert finished.returncode is None, "killed at the time limit, not waited for"
    assert 1.0 <= time.monotonic() - began < 10
    assert "; Cost: 22.000" in finished.output


def test_lpg_run_that_reports_a_plan_but_writes_none_is_repeated(tmp_path: Path) -> None:
    (tmp_path / Lpg.plan_file).write_text("; Version LPG-td-1.4\n; MetricValue 74.20\n\n")
    run = Finished(0, "Solution found:\nActions:         7\n", tmp_path, 0.01)
    domain = load_domain(load_scenario(PAPER).domain_dir)
    with pytest.raises(PlannerFlaked, match="reported 7 actions but wrote none"):
        Lpg().outcome(run, domain)
    assert Lpg.attempts > 1


class _Flaky(CommandTemplate):
    """The stand-in planner, each of whose runs counts as a flake (as LPG's that wrote no
    plan), with the time limit each run was given."""

    attempts = 5

    def __init__(self, mode: str) -> None:
        super().__init__(shlex.join(fake(mode).words))
        self.limits: list[float] = []

    def command(self, domain: Path, problem: Path, options: Options) -> list[str]:
        self.limits.append(options.timeout_s)
        return super().command(domain, problem, options)

    def outcome(self, run: Finished, domain: Domain) -> Plan | None:
        raise PlannerFlaked("flaked")


def test_a_flaked_run_is_repeated_while_time_is_left() -> None:
    flaky = _Flaky("crash")
    run = run_planner(flaky, _paper_domain(), "(define)", Options(timeout_s=30))
    assert isinstance(run.error, PlannerFlaked)
    assert len(flaky.limits) == flaky.attempts
    assert flaky.limits[0] == 30 and sorted(flaky.limits, reverse=True) == flaky.limits


def test_the_time_limit_is_the_total_of_the_attempts() -> None:
    flaky = _Flaky("mute")  # each run takes the whole time it is given
    run = run_planner(flaky, _paper_domain(), "(define)", Options(timeout_s=1))
    assert flaky.limits == [1], "no time was left to repeat the run"
    assert run.stopped_at_limit and isinstance(run.error, PlannerFlaked)


def _paper_domain() -> Domain:
    return load_domain(load_scenario(PAPER).domain_dir)


def test_ctrl_c_kills_the_planner_too(tmp_path: Path) -> None:
    pidfile = tmp_path / "child.pid"
    script = Path(__file__).parent / "fakes" / "planner.py"
    code = ("import pathlib, sys; from hrcplan.process import run_process; "
            f"run_process([sys.executable, {str(script)!r}, 'hang', 'D', 'P', {str(pidfile)!r}],"
            " pathlib.Path('.'), 600)")
    process = subprocess.Popen([sys.executable, "-c", code], cwd=tmp_path,
                               stderr=subprocess.PIPE)
    for _ in range(200):
        if pidfile.exists() and pidfile.read_text():
            break
        time.sleep(0.05)
    process.send_signal(signal.SIGINT)
    process.wait(timeout=30)
    child = int(pidfile.read_text())
    for _ in range(50):
        try:
            os.kill(child, 0)
        except ProcessLookupError:
            return
        time.sleep(0.1)
    pytest.fail(f"the planner's child process {child} survived Ctrl-C")


@pytest.mark.parametrize(("mode", "status"), [
    ("crash", PlanStatus.CRASHED), ("garbage", PlanStatus.UNREADABLE),
    ("noplan", PlanStatus.UNSOLVABLE), ("hang", PlanStatus.TIMEOUT)])
def test_no_plan_is_a_result_with_its_status(mode: str, status: PlanStatus,
                                              tmp_path: Path) -> None:
    """Outcomes are data: a planner that gives no plan makes a result that says why."""
    extra = [str(tmp_path / "pid")] if mode == "hang" else []
    result = solve(load_scenario(PAPER), planner_named(fake(mode, *extra), Options(timeout_s=1)))
    assert result.status is status and result.found is None and result.error is not None
    with pytest.raises(type(result.error)):
        result.solved()


def test_a_result_is_solved_exactly_when_it_has_a_plan() -> None:
    with pytest.raises(ValueError, match="exactly when"):
        PlanResult(PlanStatus.SOLVED, "kairos", "(problem)")
    with pytest.raises(ValueError, match="exactly when"):
        PlanResult(PlanStatus.TIMEOUT, "kairos", "(problem)")


def test_a_planner_run_has_a_plan_or_an_error() -> None:
    with pytest.raises(ValueError, match="a plan or an error"):
        PlannerRun("kairos", "(domain)", "(problem)", "", 0.1)
    with pytest.raises(ValueError, match="a plan or an error"):
        PlannerRun("kairos", "(domain)", "(problem)", "", 0.1, Plan(()), Unsolvable("none"))


def test_a_planner_killed_by_another_is_said_so() -> None:
    # kill -9 by someone else (or the kernel's out-of-memory killer) was "exited with
    # code -9": the signal is named, and that it did not come from hrcplan.
    with pytest.raises(PlannerCrashed, match=r"was killed by SIGKILL \(not by hrcplan\) and no "
                       "plan"):
        _solve(CommandTemplate("sh -c 'kill -9 $$' DOMAIN PROBLEM"))


def test_val_killed_is_no_verdict_on_the_plan(tmp_path: Path,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    # It was "VAL rejected the plan" (exit 9), a verdict VAL never gave.
    import hrcplan.validate

    killed = tmp_path / "Validate"
    killed.write_text("#!/bin/sh\nkill -9 $$\n")
    killed.chmod(0o755)
    monkeypatch.setattr(hrcplan.validate, "_validator", lambda: killed)
    with pytest.raises(PlannerCrashed, match=r"VAL was killed by signal 9 while checking the "
                       r"plan \(not by hrcplan\): no verdict"):
        hrcplan.validate.validate("(define)", "(define)", "")
