"""Experiments about a team: the humans an experiment names, the one each run's event
hits (drawn from the run's own stream, so the others can cover), and how the named
humans shared the work.
"""

from __future__ import annotations

import random
from collections.abc import Sequence
from dataclasses import asdict, dataclass

from hrcplan.errors import InputError
from hrcplan.reading import cut, listing
from hrcplan.scenario import AgentKind, Scenario
from hrcplan.sweep import Row, pct
from hrcplan.sweep.row import Scalar
from hrcplan.sweep.stats import Interval, Ratio, bootstrap
from hrcplan.timeline import Event


def human_of(scenario: Scenario, name: str | None = None) -> str:
    """The human the paper's experiments are about: ``name`` (``--human``), or the
    scenario's only human."""
    humans = [a.name for a in scenario.agents if a.kind is AgentKind.HUMAN]
    if name is not None:
        if name not in humans:
            raise InputError(f"--human: {name!r} is not a human agent of {scenario.path}; its "
                             f"humans: {', '.join(humans) or 'none'}")
        return name
    if not humans:
        raise InputError(f"{scenario.path}: the paper's experiments need a human agent")
    if len(humans) > 1:
        raise InputError(f"{scenario.path} has several humans ({', '.join(humans)}); say which "
                         "one the experiment is about with --human NAME (or several: --human "
                         "repeated, or --humans all)")
    return humans[0]


ALL_HUMANS = "all"
"""``--humans all``: every human of the scenario."""


def humans_of(scenario: Scenario, names: Sequence[str] = (), every: bool = False
              ) -> tuple[str, ...]:
    """The humans an experiment is about: ``names`` (``--human``, repeated), each of the
    scenario's humans with ``every`` (``--humans all``), else the scenario's only human."""
    if every:
        if names:
            raise InputError("give --human NAME (repeated) or --humans all, not both")
        found = tuple(a.name for a in scenario.agents if a.kind is AgentKind.HUMAN)
        if not found:
            raise InputError(f"{scenario.path}: the paper's experiments need a human agent")
        return found
    if not names:
        return (human_of(scenario),)
    twice = sorted({n for n in names if list(names).count(n) > 1})
    if twice:
        raise InputError(f"--human: {listing(twice)} given more than once; name each human "
                         "once")
    return tuple(human_of(scenario, name) for name in names)


def parse_humans(text: str) -> bool:
    """``--humans``: only ``all`` (every human of the scenario) is a value."""
    if text != ALL_HUMANS:
        raise InputError(f"--humans: {cut(text)}; give --humans all, or name each human with "
                         "--human NAME (repeated)")
    return True


def struck(humans: Sequence[str], draw: str) -> str:
    """Which of ``humans`` a run's event hits: drawn from its own stream ``draw`` (one human:
    no draw, so a single --human's runs are those of before several could be named)."""
    return humans[0] if len(humans) == 1 else random.Random(f"{draw}/human").choice(humans)


def named(scenario: Scenario, human: str | Sequence[str] | None) -> tuple[str, ...]:
    """The humans ``human`` names (one name, several, or None: the only human)."""
    if human is None or isinstance(human, str):
        return (human_of(scenario, human),)
    return humans_of(scenario, human)


def hit_param(humans: Sequence[str], event: Event) -> tuple[tuple[str, Scalar], ...]:
    """The run's parameter that says whom its event hit, when it could hit several."""
    return (("human", event.agent),) if len(humans) > 1 else ()


@dataclass(frozen=True)
class TeamShares:
    """How the humans an experiment names shared the work over a group of runs, each run's
    event hitting one of them: percentages of the actions assigned (and succeeded),
    summed over the runs, with 95% bootstrap intervals (as Aggregate's)."""

    humans: tuple[str, ...]
    hits: dict[str, int]
    """Runs whose event hit each human."""
    struck_assigned_pct: float
    """The share of the human the run's event hit."""
    struck_assigned_ci: Interval
    struck_succeeded_pct: float
    others_assigned_pct: float
    """The share of the named humans the run's event did not hit: who covered."""
    others_assigned_ci: Interval
    others_succeeded_pct: float
    team_assigned_pct: float
    """The share of all the named humans: the paper's H."""
    team_assigned_ci: Interval
    team_succeeded_pct: float

    def to_json(self) -> dict[str, object]:
        return {**asdict(self), "humans": list(self.humans)}


def struck_human(row: Row, humans: Sequence[str]) -> str:
    """The human ``row``'s event hit: its parameter ``human``, else the only one named."""
    hit = dict(row.params).get("human", humans[0])
    return str(hit)


def team_shares(rows: Sequence[Row], humans: Sequence[str]) -> TeamShares:
    """The named ``humans``' shares of the work over ``rows`` (see TeamShares)."""
    hit = [struck_human(r, humans) for r in rows]
    per: dict[str, dict[str, list[float]]] = {"assigned": {}, "succeeded": {}}
    for kind, counts in (("assigned", [r.tally.assigned for r in rows]),
                         ("succeeded", [r.tally.succeeded for r in rows])):
        team = [float(sum(c.get(h, 0) for h in humans)) for c in counts]
        own = [float(c.get(h, 0)) for c, h in zip(counts, hit, strict=True)]
        per[kind] = {"all": [float(sum(c.values())) for c in counts], "team": team,
                     "struck": own, "others": [t - o for t, o in zip(team, own, strict=True)]}

    def share(kind: str, who: str) -> float:
        return pct(sum(per[kind][who]), sum(per[kind]["all"]))

    wholes = per["assigned"]["all"]
    ci = bootstrap({who: Ratio(per["assigned"][who], wholes, percent=True)
                    for who in ("struck", "others", "team")}, len(rows))
    return TeamShares(
        humans=tuple(humans), hits={h: hit.count(h) for h in humans},
        struck_assigned_pct=share("assigned", "struck"), struck_assigned_ci=ci["struck"],
        struck_succeeded_pct=share("succeeded", "struck"),
        others_assigned_pct=share("assigned", "others"), others_assigned_ci=ci["others"],
        others_succeeded_pct=share("succeeded", "others"),
        team_assigned_pct=share("assigned", "team"), team_assigned_ci=ci["team"],
        team_succeeded_pct=share("succeeded", "team"))
