"""Plans: the model, the parsers of each planner's output, and scheduling.

Parsing is strict: blank and ``;`` lines are skipped, every other line of a
plan must match the format's one regular expression, and anything else raises
a PlanParseError that quotes the line and names the planner.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Iterator
from dataclasses import dataclass

from hrcplan.domain import Domain
from hrcplan.errors import PlanParseError

Step = tuple[str, tuple[str, ...]]
"""An action of a sequential plan: its name and arguments."""


@dataclass(frozen=True)
class PlanAction:
    """One action of a plan, scheduled: it runs from ``start`` for ``duration``."""

    start: float
    duration: float
    name: str
    args: tuple[str, ...]

    def __post_init__(self) -> None:
        if self.start < 0 or self.duration < 0:
            raise ValueError(f"negative start or duration in {self}")
        if not self.args:
            raise ValueError(f"action {self.name} has no agent argument")

    @property
    def agent(self) -> str:
        """The acting agent: by convention the first argument."""
        return self.args[0]

    @property
    def end(self) -> float:
        return self.start + self.duration

    def pddl(self) -> str:
        return f"({' '.join((self.name, *self.args))})"


@dataclass(frozen=True)
class Plan:
    """A schedule of actions in start order, and the cost the planner claimed.

    ``sequence`` keeps a classical planner's own sequential plan.
    """

    actions: tuple[PlanAction, ...]
    planner_cost: float | None = None
    sequence: tuple[Step, ...] = ()

    def __post_init__(self) -> None:
        starts = [a.start for a in self.actions]
        if starts != sorted(starts):
            raise ValueError("plan actions must be in start order")

    @property
    def makespan(self) -> float:
        return max((a.end for a in self.actions), default=0.0)

    def for_agent(self, agent: str) -> tuple[PlanAction, ...]:
        return tuple(a for a in self.actions if a.agent == agent)

    def to_val(self) -> str:
        """The plan in the timed format VAL reads."""
        return "".join(f"{a.start:.4f}: {a.pddl()} [{a.duration:.4f}]\n" for a in self.actions)


def in_start_order(actions: Iterable[PlanAction]) -> tuple[PlanAction, ...]:
    # Sorting is stable, so actions with equal starts keep the planner's order.
    return tuple(sorted(actions, key=lambda a: a.start))


_TIMED = r"^\s*(\d+(?:\.\d*)?)\s*:\s*\(\s*([^()\s][^()]*?)\s*\)\s*\[(\d+(?:\.\d*)?)\]\s*"
TIMED = re.compile(_TIMED + "$")
LPG_TIMED = re.compile(_TIMED + r"\)?\s*$")  # LPG may end a line in a stray ')'
SEQUENTIAL = re.compile(r"^\s*\(\s*([^()\s][^()]*?)\s*\)\s*$")
SEPARATION = 0.01
"""Time between dependent actions in a schedule: more than VAL's tolerance (0.001)."""
POPF_HEADER = ";;;; Solution Found"
_NUMBER = r"-?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?"
POPF_COST = re.compile(r"^;\s*Cost:\s*(\S*)")
FD_COST = re.compile(r"^;\s*cost\s*=\s*(\S*)", re.MULTILINE)
ACTION_LIKE = re.compile(r"^\s*(\d+(?:\.\d*)?\s*:|\()")


def quote(line: str, most: int = 80) -> str:
    """A line of a planner's output for a message: stripped, cut, quoted."""
    line = line.strip()
    return repr(line if len(line) <= most else line[:most - 3] + "...")


def _number(text: str, line: str, planner: str) -> float:
    """A finite number the planner printed, or a PlanParseError quoting its line."""
    value = float(text) if re.fullmatch(_NUMBER, text) else math.nan
    if not math.isfinite(value):
        raise PlanParseError(f"{planner}: cannot read the number {quote(text)} in "
                             f"{quote(line)}")
    return value


def _timed(match: re.Match[str], planner: str) -> PlanAction:
    name, *args = match.group(2).lower().split()
    if not args:
        raise PlanParseError(f"{planner}: plan line {quote(match.group(0))} has an "
                             "action without arguments; every action names its agent first")
    line = match.group(0)
    return PlanAction(_number(match.group(1), line, planner),
                      _number(match.group(3), line, planner), name, tuple(args))


def parse_popf(text: str, planner: str, finished: bool = True) -> Plan | None:
    """POPF/OPTIC/Kairos output: the last complete ``;;;; Solution Found`` block wins.

    Returns None when the output holds no complete plan. Chatter before a
    block and after it (the search reporting progress) is not part of a plan.
    A block that runs to the end of the output of a planner that did not
    finish (it was killed at its time limit) may be cut short, so it does not
    count; one that search output follows is whole.
    """
    lines = text.splitlines()
    best: Plan | None = None
    i = 0
    while i < len(lines):
        if not lines[i].startswith(POPF_HEADER):
            i += 1
            continue
        i += 1
        actions, cost, ended = [], None, False
        while i < len(lines) and not lines[i].startswith(POPF_HEADER):
            line = lines[i]
            cost_match = POPF_COST.match(line)
            if cost_match:
                cost = _number(cost_match.group(1), line, planner)
            elif not line.strip() or line.lstrip().startswith(";"):
                pass
            elif match := TIMED.match(line):
                actions.append(_timed(match, planner))
            elif not finished and i == len(lines) - 1 and ACTION_LIKE.match(line):
                i += 1  # an action line cut off when the planner was killed
                break
            elif ACTION_LIKE.match(line):
                raise PlanParseError(f"{planner}: cannot read plan line {i + 1}: {quote(line)};"
                                     " expected 'TIME: (action args) [DURATION]'")
            else:
                ended = True  # what follows is search output
                break
            i += 1
        if ended or finished or i < len(lines):  # stopped at chatter or at the next header
            best = Plan(in_start_order(actions), cost)
    return best


def _plan_lines(text: str, pattern: re.Pattern[str], planner: str,
                expected: str) -> Iterator[re.Match[str]]:
    """Each plan line matched by ``pattern``; blank and ``;`` lines skipped, others an error."""
    for number, line in enumerate(text.splitlines(), 1):
        if not line.strip() or line.lstrip().startswith(";"):
            continue
        match = pattern.match(line)
        if not match:
            raise PlanParseError(f"{planner}: cannot read plan line {number}: {quote(line)}; "
                                 f"expected {expected!r}")
        yield match


LPG_PRINTED_COST = re.compile(r";\s*C:[-\d.]+\]")


def parse_lpg(text: str, planner: str) -> Plan:
    """An LPG plan file: ``TIME: (ACTION ARGS) [DURATION]``, upper case, maybe a stray ``)``."""
    lines = _plan_lines(text, LPG_TIMED, planner, "TIME: (ACTION ARGS) [DURATION]")
    return Plan(in_start_order(_timed(match, planner) for match in lines))


def lpg_printed_plan(output: str) -> str | None:
    """The last plan LPG printed (``Plan computed:``), in its plan file's format, if any.

    LPG prints each plan as ``TIME: (ACTION ARGS) [D:DURATION; C:COST]`` lines
    under a ``Time: (ACTION) [...]`` header; on some domains it prints a plan
    and writes no plan file.
    """
    blocks = output.split("Plan computed:")
    if len(blocks) < 2:
        return None
    lines = []
    for line in blocks[-1].splitlines()[2:]:  # the rest of the marker's line, the header
        if not line.strip():
            break
        lines.append(LPG_PRINTED_COST.sub("]", line.replace("[D:", "[")))
    return "\n".join(lines) + "\n" if lines else None


def parse_sequential(text: str, planner: str) -> tuple[list[Step], float | None]:
    """A Fast Downward plan file: ``(action args)`` lines and ``; cost = N``."""
    steps = []
    for match in _plan_lines(text, SEQUENTIAL, planner, "(action args)"):
        name, *args = match.group(1).lower().split()
        steps.append((name, tuple(args)))
    costs = FD_COST.findall(text)
    return steps, _number(costs[-1], f"; cost = {costs[-1]}", planner) if costs else None


def schedule(steps: Iterable[Step], domain: Domain,
             planner: str, cost: float | None = None) -> Plan:
    """Turn a sequential plan into a parallel one, with durations from the durative domain.

    Each action starts as soon as its agent is free and every earlier action
    it interferes with (one writes a fact the other reads or writes) has ended,
    SEPARATION after it: PDDL 2.1 (and VAL) require dependent happenings to
    be apart.
    """
    steps = tuple(steps)
    placed: list[tuple[PlanAction, frozenset[tuple[str, ...]], frozenset[tuple[str, ...]]]] = []
    free_at: dict[str, float] = {}
    for name, args in steps:
        if name not in domain.actions:
            raise PlanParseError(f"{planner}: plan uses action {name!r}, which domain "
                                 f"{domain.name} does not have")
        if len(args) != len(domain.actions[name].parameters):
            raise PlanParseError(f"{planner}: plan step ({' '.join((name, *args))}) gives "
                                 f"{len(args)} arguments; {name} takes "
                                 f"{len(domain.actions[name].parameters)}")
        ground = domain.ground(name, args)
        reads, writes = ground.reads(), ground.writes()
        start = free_at.get(ground.agent, 0.0)
        for earlier, e_reads, e_writes in placed:
            if writes & (e_reads | e_writes) or reads & e_writes:
                start = max(start, earlier.end + SEPARATION)
        action = PlanAction(start, ground.duration, name, args)
        free_at[ground.agent] = action.end
        placed.append((action, reads, writes))
    return Plan(in_start_order(a for a, _, _ in placed), cost, steps)
