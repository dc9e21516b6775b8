"""Planner adapters, and the one runner they share.

An adapter supplies only its command line and how to read its outcome; the
runner does the temporary directory, the time limit (through hrcplan.process)
and the parsing. Adding a planner means writing an adapter here and naming it
in ``ADAPTERS``.
"""

from __future__ import annotations

import logging
import math
import os
import re
import shlex
import signal
import sys
import tempfile
import time
from dataclasses import dataclass, replace
from enum import Enum
from functools import cache, partial
from pathlib import Path

from hrcplan.domain import Domain
from hrcplan.errors import (
    HrcplanError,
    InputError,
    PlannerCrashed,
    PlannerNotFound,
    PlannerRejected,
    PlannerTimeout,
    PlanParseError,
    Unsolvable,
)
from hrcplan.plan import (
    Plan,
    lpg_printed_plan,
    parse_lpg,
    parse_popf,
    parse_sequential,
    schedule,
)
from hrcplan.process import (
    Finished,
    find_program,
    package_file,
    remove_ended,
    remove_later,
    run_process,
)
from hrcplan.scenario import cut

log = logging.getLogger(__name__)

LPG_UNSOLVABLE = re.compile(r"problem is unsolvable|goals of the planning problem can not be "
                            r"reached", re.IGNORECASE)
LPG_ACTIONS = re.compile(r"^Actions:\s*(\d+)", re.MULTILINE)
KAIROS_STATUS = re.compile(r"^kairos: ([a-z]+(?: [a-z]+)*)", re.MULTILINE)
KAIROS_ERROR = re.compile(r"^\S*:\d+:\d+: error: .*$", re.MULTILINE)
GRACE_S = 5.0
"""How long past its own time limit a planner that has one may run before it is killed."""
MIN_ATTEMPT_S = 0.1
"""A run that flaked is not repeated in less time than this."""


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



class PlannerFlaked(PlannerCrashed):
    """A run that failed by chance, not because of the problem: worth repeating."""


NO_PLAN = (Unsolvable, PlannerTimeout, PlannerCrashed, PlanParseError, PlannerRejected)
"""What a planner's outcome may be instead of a plan."""


class Adapter:
    """What a planner needs: its command line and how to read its outcome."""

    name: str
    classical = False  # plans on the domain's classical twin
    grace_s = 0.0  # GRACE_S for planners that stop at their own time limit (0: none)
    attempts = 1  # runs to try when a run flakes (PlannerFlaked)
    reports_metric = False  # the cost it prints is the problem's metric, as VAL computes it

    def command(self, domain: Path, problem: Path, options: Options) -> list[str]:
        """The command line; the working directory is the run's own temporary one."""
        raise NotImplementedError

    def outcome(self, run: Finished, domain: Domain) -> Plan | None:
        """The plan the run produced, None if it produced none, or raise an outcome."""
        raise NotImplementedError

    def prepare_domain(self, text: str) -> str:
        """The domain text as this planner must be given it."""
        return text


def seconds(value: float) -> str:
    """A duration for a command line, in plain decimals (no exponent)."""
    return f"{value:.3f}".rstrip("0").rstrip(".")



@cache
def _script(name: str) -> str:
    found = find_program(name)
    if found is None:
        raise PlannerNotFound(f"{name} is not installed; run 'make install'")
    return found


def _no_plan_or_crash(name: str, run: Finished) -> None:
    if run.returncode not in (0, None):
        raise PlannerCrashed(f"{name} {_ended(run.returncode)} and no plan; "
                             f"it said:\n{run.excerpt()}")


def _ended(code: int) -> str:
    """How a planner's process ended: a signal (another's kill -9, the kernel's
    out-of-memory killer) is said by name, for the user to look outside hrcplan."""
    if code >= 0:
        return f"exited with code {code}"
    try:
        name = signal.Signals(-code).name
    except ValueError:
        name = f"signal {-code}"
    return f"was killed by {name} (not by hrcplan)"


class Kairos(Adapter):
    """Kairos, temporal and numeric; prints the best plan in POPF format."""

    name = "kairos"
    grace_s = GRACE_S
    reports_metric = True

    def command(self, domain: Path, problem: Path, options: Options) -> list[str]:
        return [_script("kairos"), str(domain), str(problem), "--format", "popf",
                "--timeout", seconds(options.timeout_s), "--threads", "1",
                "--seed", str(options.seed), "--no-improvement", seconds(options.patience_s)]

    def outcome(self, run: Finished, domain: Domain) -> Plan | None:
        plan = parse_popf(run.output, self.name, finished=run.returncode is not None)
        if plan is not None:
            return plan
        # With --format popf Kairos exits 0 whatever happened, as POPF does; its
        # closing 'kairos: STATUS' line on stderr says what it was.
        status = KAIROS_STATUS.findall(run.output)
        last = status[-1] if status else ""
        rejected = KAIROS_ERROR.search(run.output)
        if rejected or last.startswith(("unsupported", "invalid")):
            raise PlannerRejected(f"kairos refused the domain or problem: "
                                  f"{rejected.group(0) if rejected else last}")
        if last.startswith(("unsolvable", "no plan")):
            raise Unsolvable(f"kairos found no plan ({last}); check that the goal can be "
                             "reached from the initial facts")
        if last.startswith("timeout"):
            raise PlannerTimeout("kairos reached its time limit without a plan; raise --timeout")
        if run.returncode is None:
            return None
        what = f"failed ({last})" if last else _ended(run.returncode) if run.returncode < 0 \
            else "ended with no plan and no status"
        raise PlannerCrashed(f"kairos {what}; it said:\n{run.excerpt()}")


class Lpg(Adapter):
    """LPG-td, temporal; writes its plan to a file.

    Now and then (about 1 run in 10 here, whatever the seed) LPG reports a
    plan of N actions but writes a plan without them; that run is repeated.
    The same seed does not always give the same plan with ``-quality`` (see
    docs/planners.md), so LPG runs are not reproducible byte for byte.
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
        text = plan_path.read_text(errors="replace") if plan_path.exists() else None
        if not text or not text.strip():
            text = lpg_printed_plan(run.output)  # a plan printed but not written
        if text is None:
            _no_plan_or_crash(self.name, run)
            return None
        plan = parse_lpg(text, self.name)
        reported = LPG_ACTIONS.search(run.output)
        if not plan.actions and reported and int(reported.group(1)) > 0:
            raise PlannerFlaked(f"lpg reported {reported.group(1)} actions but wrote none")
        return plan


def _without_numeric_fluents(text: str) -> str:
    """The classical twin as a classical planner reads it. The twin declares
    :numeric-fluents for the pddl package; Fast Downward's translator rejects that
    requirement but reads static cost fluents under :action-costs alone. Every
    occurrence goes (a hand-written twin may name it twice)."""
    return re.sub(r"\s:numeric-fluents(?![\w-])", "", text)


class FastDownward(Adapter):
    """Fast Downward, classical, on the domain's classical twin; the plan is then scheduled."""

    name = "fast-downward"
    classical = True
    grace_s = GRACE_S
    plan_file = "sas_plan"

    alias = "seq-opt-lmcut"

    def command(self, domain: Path, problem: Path, options: Options) -> list[str]:
        driver = package_file("up_fast_downward", "downward", "fast-downward.py")
        # The driver takes whole seconds only.
        limit = f"{math.ceil(options.timeout_s)}s"
        return [sys.executable, str(driver), "--overall-time-limit", limit,
                "--alias", self.alias, "--plan-file", self.plan_file, str(domain), str(problem)]

    def prepare_domain(self, text: str) -> str:
        return _without_numeric_fluents(text)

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
        # 232: the translator was stopped by its CPU limit (SIGXCPU, -24 as a byte).
        if run.returncode in (21, 23, 24, 232):
            raise PlannerTimeout("fast-downward reached its time limit; raise --timeout")
        if run.returncode in (20, 22):
            raise PlannerCrashed("fast-downward ran out of memory (exit code "
                                 f"{run.returncode})")
        if run.returncode in (31, 33, 34, 36, 37):
            raise PlannerRejected(f"fast-downward refused its input or options (exit code "
                                  f"{run.returncode}): {run.excerpt(3)}")
        _no_plan_or_crash(self.name, run)
        return None


class FastDownwardLama(FastDownward):
    """Fast Downward's greedy LAMA (``lama-first``): the first plan its landmark search
    finds, with no proof of optimality; seconds where the optimal search takes minutes."""

    name = "fast-downward-lama"
    alias = "lama-first"


class PlanFormat(str, Enum):
    """How a user's planner writes its plan."""

    POPF = "popf"
    """POPF/OPTIC: timed ``t: (action args)  [duration]`` lines, the last complete plan
    wins; the planner reads the durative domain."""
    IPC = "ipc"
    """The IPC's sequential plans: ``(action args)`` lines, ``;`` comments (``; cost = N``);
    the planner reads the classical twin, and the plan is scheduled per agent."""


class CommandTemplate(Adapter):
    """A user's planner, ROSPlan-style: ``"optic-clp DOMAIN PROBLEM"``; in ``plan_format``,
    on its standard output, or in the file the word PLAN names."""

    plan_file = "plan.txt"
    """What PLAN stands for: a file in the run's working directory."""

    def __init__(self, template: str, plan_format: PlanFormat = PlanFormat.POPF) -> None:
        try:
            words = shlex.split(template)
        except ValueError as e:
            raise InputError(f"--planner-cmd: {cut(template)}: {e}; check its quotes") from None
        if not words or "DOMAIN" not in words or "PROBLEM" not in words:
            raise InputError(f"--planner-cmd: {cut(template)} must name a program and "
                                  "contain the words DOMAIN and PROBLEM, e.g. "
                                  "'optic-clp DOMAIN PROBLEM'")
        self.words = words
        self.name = Path(words[0]).name
        self.plan_format = PlanFormat(plan_format)
        self.classical = self.plan_format is PlanFormat.IPC

    def command(self, domain: Path, problem: Path, options: Options) -> list[str]:
        program = find_program(self.words[0])
        if program is None:
            given = Path(self.words[0])
            if "/" in self.words[0] and given.is_file():
                raise PlannerNotFound(f"{given} (from --planner-cmd) is not an executable "
                                      "program; name the planner's (a script needs chmod +x)")
            raise PlannerNotFound(f"{self.words[0]} (from --planner-cmd) is not on PATH; "
                                  "install it or give its full path")
        values = {"DOMAIN": str(domain), "PROBLEM": str(problem), "PLAN": self.plan_file}
        # A relative path is the user's, from where the command runs: the planner runs in
        # a directory of its own.
        return [os.path.abspath(program)] + [values.get(w, w) for w in self.words[1:]]

    def prepare_domain(self, text: str) -> str:
        # A classical planner is given the twin as Fast Downward is: with :action-costs
        # and without :numeric-fluents, which the IPC's classical planners reject.
        return _without_numeric_fluents(text) if self.classical else text

    def outcome(self, run: Finished, domain: Domain) -> Plan | None:
        plan = self._plan(run, domain)
        if plan is not None:
            return plan
        if re.search(r"unsolvable|no solution|no plan", run.output, re.IGNORECASE):
            raise Unsolvable(f"{self.name} found no plan: {run.excerpt(2)}")
        _no_plan_or_crash(self.name, run)
        return None

    def _plan(self, run: Finished, domain: Domain) -> Plan | None:
        if self.plan_format is PlanFormat.POPF:
            return parse_popf(run.output, self.name, finished=run.returncode is not None)
        if "PLAN" in self.words:
            # A planner writes its file whole; an anytime one PLAN.1, PLAN.2, ...: the last
            # is the best (as Fast Downward's), and a run stopped at its limit keeps it.
            files = sorted(run.workdir.glob(self.plan_file + "*"),
                           key=lambda p: int(p.suffix[1:]) if p.suffix[1:].isdigit() else 0)
            if not files:
                return None
            text = files[-1].read_text(errors="replace")
        elif run.returncode is None:  # stopped mid-way: its output may end inside a plan
            return None
        else:
            text = run.output
        steps, cost = parse_sequential(text, self.name)
        return schedule(steps, domain, self.name, cost) if steps else None


ADAPTERS: dict[str, Adapter] = {
    "kairos": Kairos(),
    "lpg": Lpg(),
    "fast-downward": FastDownward(),
    "fast-downward-lama": FastDownwardLama(),
}
"""The planners hrcplan installs; hrcplan.pipeline adds the portfolio of them."""


@dataclass(frozen=True)
class PlannerRun:
    """What one planner run was given and what it said: its plan, if it gave one
    (``error`` says why not: a timeout, unsolvable, a crash, unreadable output, a
    refusal)."""

    planner: str
    domain: str
    problem: str
    output: str
    wall_time_s: float
    plan: Plan | None = None
    error: HrcplanError | None = None
    stopped_at_limit: bool = False

    def __post_init__(self) -> None:
        if (self.plan is None) == (self.error is None):
            raise ValueError("a planner run has a plan or an error, not both nor neither")


def run_planner(adapter: Adapter, domain: Domain, problem: str, options: Options) -> PlannerRun:
    """Solve one problem. A run that ends without a plan says why in its ``error`` (a
    timeout, unsolvable, a crash, unreadable output, a refusal of its input); a planner
    that cannot be run at all (not installed, not executable) raises PlannerNotFound."""
    domain_text = adapter.prepare_domain(domain.text(adapter.classical))
    # The time limit is the request's, whatever the attempts: a run that flaked is
    # repeated only in the time it left, and an attempt has only what is left.
    began = time.monotonic()
    left, spent = options.timeout_s, 0.0
    for attempt in range(1, adapter.attempts + 1):
        run = _attempt(adapter, domain, domain_text, problem, replace(options, timeout_s=left))
        spent += run.wall_time_s
        left = options.timeout_s - (time.monotonic() - began)
        if not isinstance(run.error, PlannerFlaked) or left < MIN_ATTEMPT_S:
            break
        log.info("%s flaked (attempt %d of %d); %.1f s left to repeat it", adapter.name,
                 attempt, adapter.attempts, left)
    return replace(run, wall_time_s=spent)


def _attempt(adapter: Adapter, domain: Domain, domain_text: str, problem: str,
             options: Options) -> PlannerRun:
    workdir = Path(tempfile.mkdtemp(prefix="hrcplan-"))
    try:
        (workdir / "domain.pddl").write_text(domain_text, encoding="utf-8")
        (workdir / "problem.pddl").write_text(problem, encoding="utf-8")
        command = adapter.command(workdir / "domain.pddl", workdir / "problem.pddl", options)
        finished = run_process(command, workdir, options.timeout_s + adapter.grace_s,
                               die_with_parent=not adapter.grace_s, meanwhile=remove_ended)
        run = partial(PlannerRun, adapter.name, domain_text, problem, finished.output,
                      finished.wall_time_s, stopped_at_limit=finished.returncode is None)
        try:
            plan = adapter.outcome(finished, domain)
        except NO_PLAN as no_plan:
            return run(error=no_plan)
        if plan is not None:
            return run(plan=plan)
        if finished.returncode is None:
            return run(error=PlannerTimeout(f"{adapter.name} was killed after "
                                            f"{options.timeout_s:g} s without a plan; "
                                            "raise --timeout"))
        return run(error=PlanParseError(f"{adapter.name} finished but printed no plan that "
                                        "hrcplan can read, nor said the problem is unsolvable; "
                                        f"it said:\n{finished.excerpt()}"))
    finally:
        remove_later(workdir)
