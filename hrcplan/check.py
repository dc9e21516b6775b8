"""``hrcplan check``: a domain directory (and a scenario) against the agent-state
convention, every problem at once, with what hrcplan reads of the domain: its roles,
and which agent types can perform which actions.

A load stops at a domain's first problem; this report goes on wherever the reading
allows (every action's cost term, every literal, every role), so a domain brought
from another project is fixed in one pass. It also refuses an experiment about a
human who can perform no action (``refuse_idle``): such a human's state changes
nothing, and a Table I about it would measure nothing.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from hrcplan.domain import DomainCheck, check_directory, check_scenario, scenario_domain
from hrcplan.durative import is_a
from hrcplan.errors import DomainError, HrcplanError, InputError
from hrcplan.roles import ROLE_NAMES
from hrcplan.scenario import AgentKind, load_scenario

if TYPE_CHECKING:
    from hrcplan.durative import ActionSchema
    from hrcplan.scenario import Scenario

AGENT_KINDS = ("robot", "human")


def performable(actions: Mapping[str, ActionSchema], types: Mapping[str, str],
                kind: str) -> tuple[str, ...]:
    """The actions an agent of type ``kind`` can perform: those whose first parameter
    (the acting agent) admits the type."""

    def below(ancestor: str) -> bool:
        return ancestor == "object" or is_a(types, kind, ancestor)  # every type is an object

    return tuple(name for name, action in actions.items()
                 if action.parameters and below(action.parameters[0][1]))


@dataclass(frozen=True)
class CheckReport:
    """What ``hrcplan check`` found: the domain's check, the actions each agent type can
    perform, and for a scenario its problems and warnings."""

    domain: DomainCheck
    performers: Mapping[str, tuple[str, ...]]
    scenario: Path | None = None
    scenario_problems: tuple[HrcplanError, ...] = ()
    warnings: tuple[str, ...] = ()

    @property
    def exit_code(self) -> int:
        """3 for a domain problem, 2 for a scenario problem (as a load would end), 0."""
        if self.domain.problems:
            return DomainError.exit_code
        return InputError.exit_code if self.scenario_problems else 0

    def to_json(self) -> dict[str, object]:
        roles = self.domain.roles
        return {
            "domain": str(self.domain.directory),
            "problems": [str(p) for p in self.domain.problems],
            "roles": {role: {"name": roles.chosen.get(role), "how": roles.how.get(role)}
                      for role in ROLE_NAMES} if roles else None,
            "performers": {kind: list(names) for kind, names in self.performers.items()},
            "scenario": str(self.scenario) if self.scenario else None,
            "scenario_problems": [str(p) for p in self.scenario_problems],
            "warnings": list(self.warnings),
        }

    def lines(self) -> list[str]:
        """The report as text, a line each."""
        checked = self.domain
        name = checked.domain.name if checked.domain else checked.directory.name
        count = len(checked.problems)
        out = [f"domain {name} ({checked.directory}): " + (
            "follows the agent-state convention" if not count else
            f"{count} problem{'s' if count > 1 else ''}")]
        out += [f"  problem: {p}" for p in checked.problems]
        if checked.roles is not None:
            out.append("roles:")
            out += [f"  {role:<10} {checked.roles.chosen.get(role) or '-':<16} "
                    f"{checked.roles.how.get(role, '')}" for role in ROLE_NAMES]
        if self.performers:
            out.append("actions each agent type can perform:")
            out += [f"  {kind:<6} {', '.join(names) or 'none'}"
                    for kind, names in self.performers.items()]
        if self.scenario is not None:
            out.append(f"scenario {self.scenario}: " + (
                f"{len(self.scenario_problems)} problem(s)" if self.scenario_problems
                else "fits the domain"))
            out += [f"  problem: {p}" for p in self.scenario_problems]
        out += [f"warning: {w}" for w in self.warnings]
        return out


def check(domain_dir: Path, scenario_path: Path | None = None) -> CheckReport:
    """Check the domain in ``domain_dir`` and, if given, a scenario against it."""
    checked = check_directory(domain_dir)
    performers = {kind: performable(checked.actions, checked.types, kind)
                  for kind in AGENT_KINDS} if checked.agent_type else {}
    if scenario_path is None:
        return CheckReport(checked, performers)
    problems: list[HrcplanError] = []
    warnings: list[str] = []
    try:
        scenario = load_scenario(scenario_path)
    except HrcplanError as e:
        return CheckReport(checked, performers, scenario_path, (e,))
    if scenario.domain_dir.resolve() != checked.directory:
        warnings.append(f"{scenario.path} names the domain {scenario.domain_dir}, not "
                        f"{checked.directory}; it was checked against {checked.directory}")
    if checked.domain is not None:
        try:
            check_scenario(scenario, checked.domain)
        except HrcplanError as e:
            problems.append(e)
    if performers:
        warnings += [idle_message(scenario, agent.name, checked.actions)
                     for agent in scenario.agents
                     if not performers[agent.kind.value]]
    return CheckReport(checked, performers, scenario.path, tuple(problems), tuple(warnings))


def idle_message(scenario: Scenario, agent: str, actions: Mapping[str, ActionSchema]) -> str:
    """Why ``agent`` of ``scenario`` can perform none of ``actions``."""
    kind = next(a.kind.value for a in scenario.agents if a.name == agent)
    firsts = sorted({a.parameters[0][1] for a in actions.values() if a.parameters})
    return (f"{scenario.path}: the {kind} {agent} can perform no action: every action's "
            f"acting agent (its first parameter) is of type {' or '.join(firsts) or '-'}, "
            f"which a {kind} is not; type it with the agent type (capacity's first "
            f"argument) in each action a {kind} may perform")


def refuse_idle(scenario: Scenario, human: str) -> None:
    """An experiment about ``human`` is refused (InputError, exit 2) when the human can
    perform no action of the scenario's domain: its state would change nothing."""
    domain = scenario_domain(scenario)
    kind = next((a.kind for a in scenario.agents if a.name == human), AgentKind.HUMAN)
    if not performable(domain.actions, domain.types, kind.value):
        raise InputError(f"{idle_message(scenario, human, domain.actions)}; an experiment "
                         f"about {human} would measure nothing (hrcplan check "
                         f"{domain.directory} {scenario.path} says who can do what)")
