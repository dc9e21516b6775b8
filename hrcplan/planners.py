"""Planners behind one small interface, and the one runner they share.

An adapter supplies only its command line and how to read its outcome; the
runner does the temporary directory, the subprocess, the time limit and the
parsing. ``PLANNERS`` feeds the ``--planner`` choices.
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import sysconfig
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from hrcplan.domain import Domain
from hrcplan.errors import (
    InputError,
    PlannerCrashed,
    PlannerNotFound,
    PlannerTimeout,
    PlanParseError,
    Unsolvable,
)
from hrcplan.files import write_whole
from hrcplan.plan import Plan, parse_lpg, parse_popf, parse_sequential, schedule

LPG_UNSOLVABLE = re.compile(r"problem is unsolvable|goals of the planning problem can not be "
                            r"reached", re.IGNORECASE)
LPG_ACTIONS = re.compile(r"^Actions:\s*(\d+)", re.MULTILINE)
KAIROS_STATUS = re.compile(r"^kairos: ([a-z]+(?: [a-z]+)*)", re.MULTILINE)
GRACE_S = 5.0
"""How long past its own time limit a planner that has one may run before it is killed."""


@dataclass(frozen=True)
class Options:
    """How to run a planner.

    ``patience_s``: an anytime planner (Kairos) stops when no better plan has
    come for this long. Small problems (the paper's) are searched to the end
    in milliseconds, so their plans do not depend on it or on the machine;
    on larger ones an anytime search stops on time, and its plan can.
    """

    timeout_s: float = 30.0
    seed: int = 1
    patience_s: float = 1.0


@dataclass(frozen=True)
class Finished:
    """What a planner process left behind."""

    returncode: int | None  # None: killed at the time limit
    output: str
    workdir: Path
    wall_time_s: float

    def tail(self, lines: int = 8) -> str:
        return "\n".join(self.output.strip().splitlines()[-lines:]) or "(no output)"


@dataclass(frozen=True)
class PlannerRun:
    """A plan and the planner run that produced it."""

    planner: str
    plan: Plan
    wall_time_s: float
    log: str
    stopped_at_limit: bool = False


class PlannerFlaked(PlannerCrashed):
    """A run that failed by chance, not because of the problem: worth repeating."""


class Adapter:
    """What a planner needs: its command line and how to read its outcome."""

    name: str
    classical = False  # plans on the domain's classical twin
    grace_s = 0.0  # GRACE_S for planners that stop at their own time limit
    attempts = 1  # runs to try when a run flakes (PlannerFlaked)

    def command(self, domain: Path, problem: Path, options: Options) -> list[str]:
        """The command line; the working directory is the run's own temporary one."""
        raise NotImplementedError

    def outcome(self, run: Finished, domain: Domain) -> Plan | None:
        """The plan the run produced, None if it produced none, or raise an outcome."""
        raise NotImplementedError

    def prepare_domain(self, text: str) -> str:
        """The domain text as this planner must be given it."""
        return text


def package_file(package: str, *parts: str) -> Path:
    spec = importlib.util.find_spec(package)
    if spec is None or spec.origin is None:
        raise PlannerNotFound(f"the Python package {package} is not installed; "
                              "run 'make install' (or pip install hrcplan)")
    path = Path(spec.origin).parent.joinpath(*parts)
    if not path.exists():
        raise PlannerNotFound(f"{path} is missing from the installed {package}; reinstall it")
    return path


def find_program(name: str) -> str | None:
    """A program of hrcplan's own environment, or else one on PATH (or a path)."""
    here = Path(sysconfig.get_path("scripts")) / name
    if "/" not in name and here.exists():
        return str(here)
    return shutil.which(name)


def _script(name: str) -> str:
    found = find_program(name)
    if found is None:
        raise PlannerNotFound(f"{name} is not installed; run 'make install'")
    return found


def _no_plan_or_crash(name: str, run: Finished) -> None:
    if run.returncode not in (0, None):
        raise PlannerCrashed(f"{name} exited with code {run.returncode} and no plan; "
                             f"its last output:\n{run.tail()}")


class Kairos(Adapter):
    """Kairos, temporal and numeric; prints the best plan in POPF format."""

    name = "kairos"
    grace_s = GRACE_S

    def command(self, domain: Path, problem: Path, options: Options) -> list[str]:
        return [_script("kairos"), str(domain), str(problem), "--format", "popf",
                "--timeout", f"{options.timeout_s:g}", "--threads", "1",
                "--seed", str(options.seed), "--no-improvement", f"{options.patience_s:g}"]

    def outcome(self, run: Finished, domain: Domain) -> Plan | None:
        plan = parse_popf(run.output, self.name, finished=run.returncode is not None)
        if plan is not None:
            return plan
        # With --format popf Kairos exits 0 whatever happened, as POPF does; its
        # closing 'kairos: STATUS' line on stderr says what it was.
        status = KAIROS_STATUS.findall(run.output)
        last = status[-1] if status else ""
        if last.startswith(("unsolvable", "no plan")):
            raise Unsolvable(f"kairos found no plan ({last}); check that the goal can be "
                             "reached from the initial facts")
        if last.startswith("timeout"):
            raise PlannerTimeout("kairos reached its time limit without a plan; raise --timeout")
        if run.returncode is None:
            return None
        raise PlannerCrashed(f"kairos failed ({last or f'exit code {run.returncode}'}): "
                             f"{run.tail()}")


class Lpg(Adapter):
    """LPG-td, temporal; writes its plan to a file.

    Now and then (about 1 run in 10 here, whatever the seed) LPG reports a
    plan of N actions but writes a plan without them; that run is repeated.
    Otherwise the same seed gives the same plan.
    """

    name = "lpg"
    attempts = 5
    plan_file = "plan.lpg"

    def command(self, domain: Path, problem: Path, options: Options) -> list[str]:
        return [str(package_file("up_lpg", "lpg")), "-o", str(domain), "-f", str(problem),
                "-quality", "-out", self.plan_file, "-seed", str(options.seed)]

    def outcome(self, run: Finished, domain: Domain) -> Plan | None:
        if LPG_UNSOLVABLE.search(run.output):
            raise Unsolvable("lpg proved the problem unsolvable: its goals are unreachable or "
                             "exclude one another")
        plan_path = run.workdir / self.plan_file
        if not plan_path.exists():
            _no_plan_or_crash(self.name, run)
            return None
        plan = parse_lpg(plan_path.read_text(errors="replace"), self.name)
        reported = LPG_ACTIONS.search(run.output)
        if not plan.actions and reported and int(reported.group(1)) > 0:
            raise PlannerFlaked(f"lpg reported {reported.group(1)} actions but wrote none")
        return plan


class FastDownward(Adapter):
    """Fast Downward, classical, on the domain's classical twin; the plan is then scheduled."""

    name = "fast-downward"
    classical = True
    grace_s = GRACE_S
    plan_file = "sas_plan"

    alias = "seq-opt-lmcut"

    def command(self, domain: Path, problem: Path, options: Options) -> list[str]:
        driver = package_file("up_fast_downward", "downward", "fast-downward.py")
        return [sys.executable, str(driver), "--overall-time-limit", f"{options.timeout_s:g}s",
                "--alias", self.alias, "--plan-file", self.plan_file, str(domain), str(problem)]

    def prepare_domain(self, text: str) -> str:
        # The twin declares :numeric-fluents for the pddl package; Fast Downward's
        # translator rejects that requirement but reads static cost fluents
        # under :action-costs alone.
        return re.sub(r"\s:numeric-fluents\b", "", text, count=1)

    def outcome(self, run: Finished, domain: Domain) -> Plan | None:
        # Anytime searches write sas_plan.1, sas_plan.2, ...: the last is the best.
        files = sorted(run.workdir.glob(self.plan_file + "*"),
                       key=lambda p: int(p.suffix[1:]) if p.suffix[1:].isdigit() else 0)
        if files:
            steps, cost = parse_sequential(files[-1].read_text(errors="replace"), self.name)
            return schedule(steps, domain, self.name, cost)
        # The driver's exit codes (driver/returncodes.py).
        if run.returncode in (10, 11, 13):
            raise Unsolvable(f"fast-downward proved the problem unsolvable "
                             f"(exit code {run.returncode})")
        if run.returncode == 12:
            raise Unsolvable("fast-downward's search ended without a plan, without proving "
                             "there is none (exit code 12)")
        if run.returncode in (21, 23, 24):
            raise PlannerTimeout("fast-downward reached its time limit; raise --timeout")
        if run.returncode in (20, 22):
            raise PlannerCrashed("fast-downward ran out of memory (exit code "
                                 f"{run.returncode})")
        _no_plan_or_crash(self.name, run)
        return None


class CommandTemplate(Adapter):
    """A user's POPF/OPTIC-compatible planner, ROSPlan-style: ``"optic-clp DOMAIN PROBLEM"``."""

    def __init__(self, template: str) -> None:
        try:
            words = shlex.split(template)
        except ValueError as e:
            raise InputError(f"--planner-cmd: {template!r}: {e}; check its quotes") from None
        if not words or "DOMAIN" not in words or "PROBLEM" not in words:
            raise InputError(f"--planner-cmd: {template!r} must name a program and "
                                  "contain the words DOMAIN and PROBLEM, e.g. "
                                  "'optic-clp DOMAIN PROBLEM'")
        self.words = words
        self.name = Path(words[0]).name

    def command(self, domain: Path, problem: Path, options: Options) -> list[str]:
        program = find_program(self.words[0])
        if program is None:
            raise PlannerNotFound(f"{self.words[0]} (from --planner-cmd) is not on PATH; "
                                  "install it or give its full path")
        values = {"DOMAIN": str(domain), "PROBLEM": str(problem)}
        return [program] + [values.get(w, w) for w in self.words[1:]]

    def outcome(self, run: Finished, domain: Domain) -> Plan | None:
        plan = parse_popf(run.output, self.name, finished=run.returncode is not None)
        if plan is not None:
            return plan
        if re.search(r"unsolvable|no solution|no plan", run.output, re.IGNORECASE):
            raise Unsolvable(f"{self.name} found no plan: {run.tail(2)}")
        _no_plan_or_crash(self.name, run)
        return None


class Portfolio(Adapter):
    """One planner on the problem as stated and on variants of it; the plan VAL values
    cheapest *under the problem as stated* wins.

    A variant multiplies the metric's time term by a factor. Kairos's searches
    charge the time term action by action, as if the actions ran one after
    another, so they undervalue plans in which the agents work in parallel: on
    the paper scenario, from a human cost of 2 on, Kairos alone hands
    everything to the robot (cost 32) although the split plan costs 28. With
    the time term weighted 10 times, Kairos returns the split plan, and VAL
    says which of the two is cheaper. The variant as stated comes first, and a
    later one replaces the plan in hand only if it is cheaper by more than
    ``tolerance`` (the planners' small time separations show in VAL's value),
    so the portfolio is never worse than the planner alone, ties keep its plan,
    and the choice is as deterministic as the planner is for a seed. The
    solving is done by ``pipeline.solve``.
    """

    name = "portfolio"

    def __init__(self, planner: Adapter, time_factors: tuple[float, ...] = (1.0, 10.0),
                 tolerance: float = 0.01) -> None:
        if not time_factors or time_factors[0] != 1.0:
            raise ValueError("a portfolio starts with the problem as stated (factor 1)")
        self.planner, self.time_factors, self.tolerance = planner, time_factors, tolerance
        self.classical = planner.classical


PLANNERS: dict[str, Adapter] = {
    "portfolio": Portfolio(Kairos()),
    "kairos": Kairos(),
    "lpg": Lpg(),
    "fast-downward": FastDownward(),
}
DEFAULT_PLANNER = "portfolio"


def run_process(command: list[str], workdir: Path, timeout_s: float) -> Finished:
    """Run a command in ``workdir``; on timeout kill its process group, keep its output."""
    began = time.perf_counter()
    try:
        process = subprocess.Popen(command, cwd=workdir, stdout=subprocess.PIPE,
                                   stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                   start_new_session=True)
    except FileNotFoundError:
        raise PlannerNotFound(f"{command[0]}: no such program; run 'make install'") from None
    except PermissionError:
        raise PlannerNotFound(f"{command[0]}: not executable") from None
    try:
        raw, _ = process.communicate(timeout=timeout_s)
        code: int | None = process.returncode
    except subprocess.TimeoutExpired:
        _kill_group(process)
        raw, _ = process.communicate()
        code = None
    except BaseException:  # Ctrl-C: the planner's own session does not get the signal
        _kill_group(process)
        process.communicate()
        raise
    return Finished(code, raw.decode(errors="replace"), workdir, time.perf_counter() - began)


def _kill_group(process: subprocess.Popen[bytes]) -> None:
    with contextlib.suppress(ProcessLookupError):  # the group may have gone already
        os.killpg(process.pid, signal.SIGKILL)


def run_planner(adapter: Adapter, domain: Domain, problem_text: str,
                options: Options, keep: Path | None = None) -> PlannerRun:
    """Solve one problem; raise the outcome (timeout, unsolvable, crash, ...) if no plan.

    ``keep``, if given, receives the domain, problem and raw output files.
    """
    domain_text = adapter.prepare_domain(domain.text(adapter.classical))
    attempt = 1
    while True:
        try:
            finished, plan = _attempt(adapter, domain, domain_text, problem_text, options, keep)
            break
        except PlannerFlaked:
            if attempt >= adapter.attempts:
                raise
            attempt += 1
    if plan is None:
        if finished.returncode is None:
            raise PlannerTimeout(f"{adapter.name} was killed after {options.timeout_s:g} s "
                                 "without a plan; raise --timeout")
        raise PlanParseError(f"{adapter.name} finished but printed no plan that hrcplan can "
                             f"read, nor said the problem is unsolvable; its last output:\n"
                             f"{finished.tail()}")
    return PlannerRun(adapter.name, plan, finished.wall_time_s, finished.output,
                      stopped_at_limit=finished.returncode is None)


def _attempt(adapter: Adapter, domain: Domain, domain_text: str, problem_text: str,
             options: Options, keep: Path | None) -> tuple[Finished, Plan | None]:
    with tempfile.TemporaryDirectory(prefix="hrcplan-") as tmp:
        workdir = Path(tmp)
        (workdir / "domain.pddl").write_text(domain_text, encoding="utf-8")
        (workdir / "problem.pddl").write_text(problem_text, encoding="utf-8")
        command = adapter.command(workdir / "domain.pddl", workdir / "problem.pddl", options)
        finished = run_process(command, workdir, options.timeout_s + adapter.grace_s)
        if keep is not None:
            write_whole(keep / "domain.pddl", domain_text)
            write_whole(keep / "problem.pddl", problem_text)
            write_whole(keep / "planner-output.txt", finished.output)
        return finished, adapter.outcome(finished, domain)
