"""Render a PDDL problem from a scenario, a world state and an agent state.

Each domain has its own Jinja2 template beside it, which may extend the
convention's template shipped with hrcplan (``agent-state-problem.pddl.j2``).
The template receives:
``name``, ``domain`` (the PDDL domain name), ``objects`` (pairs of type and
sorted names), ``facts`` (sorted ground atoms), ``goal``, ``locations``,
``state`` (pairs of agent and AgentState), ``base_cost``, ``time_weight``,
``classical`` and, for the classical twin, ``action_costs``: tuples of
(``cost-ACTION``, agent, location, cost) with cost = CLASSICAL_COST_SCALE *
(base cost + the agent's state cost at the location + time_weight * the
action's duration), rounded: classical planners (Fast Downward) take only
whole numbers as action costs.
"""

from __future__ import annotations

import contextlib
from collections import defaultdict
from collections.abc import Iterable
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING

from hrcplan.domain import Domain
from hrcplan.errors import DomainError
from hrcplan.files import user_cache_dir
from hrcplan.scenario import Atom, Scenario, StateModel

if TYPE_CHECKING:
    import jinja2

CLASSICAL_COST_SCALE = 100


def pddl_number(value: float) -> str:
    """A number as PDDL reads it: no exponent, no trailing zeros."""
    if float(value).is_integer():
        return str(int(value))
    return f"{value:.6f}".rstrip("0")


@cache
def _environment(directory: Path) -> jinja2.Environment:
    """The templates of one domain directory, kept for the process: Jinja compiles each
    template once and recompiles it only when its file changes."""
    import jinja2  # imported here: commands that render nothing need not load it

    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader([directory, Path(__file__).parent / "templates"]),
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        autoescape=False,  # PDDL, not HTML
        bytecode_cache=_compiled_cache(),
    )
    env.filters["pddl_number"] = pddl_number
    return env


def _compiled_cache() -> jinja2.BytecodeCache | None:
    """Templates compiled by earlier processes, kept in the user cache directory.

    Jinja checks each entry against its template's source and its own version; a
    damaged entry is a miss and an unwritable directory only costs the compiling.
    """
    import jinja2

    class Compiled(jinja2.FileSystemBytecodeCache):
        def load_bytecode(self, bucket: jinja2.bccache.Bucket) -> None:
            try:
                super().load_bytecode(bucket)
            except Exception:  # whatever a damaged file makes pickle or marshal raise
                bucket.reset()

        def dump_bytecode(self, bucket: jinja2.bccache.Bucket) -> None:
            with contextlib.suppress(OSError):
                super().dump_bytecode(bucket)

    root = user_cache_dir()
    if root is None:
        return None
    try:
        (root / "templates").mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    return Compiled(str(root / "templates"))


def render_problem(
    scenario: Scenario,
    domain: Domain,
    *,
    facts: Iterable[Atom] | None = None,
    state: StateModel | None = None,
    classical: bool = False,
) -> str:
    """The problem text; ``facts`` and ``state`` default to the scenario's initial ones."""
    facts = scenario.initial_facts() if facts is None else facts
    state = scenario.state if state is None else state
    grouped: dict[str, list[str]] = defaultdict(list)
    for agent in scenario.agents:
        grouped[agent.kind.value].append(agent.name)
    grouped["location"].extend(scenario.locations)
    for thing in scenario.objects:
        grouped[thing.type].append(thing.name)
    agents = [(a.name, state.of(a.name)) for a in scenario.agents]
    action_costs = [
        (f"cost-{action.name}", name, loc, round(CLASSICAL_COST_SCALE * (
            scenario.base_cost + s.cost_at(loc) + scenario.time_weight * action.duration)))
        for action in sorted(domain.actions.values(), key=lambda a: a.name)
        for name, s in agents for loc in scenario.locations
    ]
    import jinja2

    try:
        template = _environment(domain.directory).get_template(domain.template_path.name)
        return template.render(
            name=scenario.name,
            domain=domain.classical_name if classical else domain.name,
            objects=sorted((t, sorted(names)) for t, names in grouped.items()),
            facts=sorted(facts),
            goal=list(scenario.goal),
            locations=list(scenario.locations),
            state=agents,
            base_cost=scenario.base_cost,
            time_weight=scenario.time_weight,
            classical=classical,
            action_costs=action_costs,
        )
    except UnicodeDecodeError as e:
        raise DomainError(f"{domain.template_path} (or a template it extends): byte {e.start} "
                          "is not UTF-8 text; save it as UTF-8") from None
    except jinja2.TemplateError as e:
        line = getattr(e, "lineno", None)
        where = f"line {line}: " if line else ""
        raise DomainError(f"{domain.template_path}: {where}{e}") from None
