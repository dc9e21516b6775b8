"""Render a PDDL problem from a scenario, a world state and an agent state.

A domain's problems come from its own Jinja2 template beside it, which may
extend the convention's template shipped with hrcplan
(``agent-state-problem.pddl.j2``), or from the convention's template itself.
Templates render in Jinja's sandbox. The template receives:
``name``, ``domain`` (the PDDL domain name), ``objects`` (pairs of type and
sorted names), ``facts`` (sorted ground atoms), ``goal``, ``locations``,
``state`` (pairs of agent and AgentState, its values the costs they stand for under the
scenario's ``cost_model``, hrcplan.costs), ``base_cost``, ``time_weight``,
``classical`` and, for the classical twin, ``action_costs``: tuples of
(``cost-ACTION``, agent, location, cost) with cost = CLASSICAL_COST_SCALE *
(the action's cost term on the agent's state at the location + time_weight *
the action's duration), rounded: classical planners (Fast Downward) take only
whole numbers as action costs.
"""

from __future__ import annotations

import contextlib
import hashlib
import math
import threading
from collections import defaultdict
from collections.abc import Iterable, Iterator
from decimal import Decimal
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hrcplan.domain import Domain
from hrcplan.errors import DomainError, InputError
from hrcplan.files import user_cache_dir
from hrcplan.scenario import Atom, Scenario, StateModel

if TYPE_CHECKING:
    import jinja2

CLASSICAL_COST_SCALE = 100
MAX_CLASSICAL_COST = 10**7
"""Largest whole action cost for Fast Downward, which sums costs in 32-bit integers."""
MAX_PROBLEM_CHARS = 64 * 1024 * 1024
"""A template whose output grows past this is stopped."""

_KEEPING = threading.Lock()
"""Held while what a domain keeps of its templates' work is dropped or added to: Dask's
threads share a domain."""


def pddl_number(value: float) -> str:
    """A number as PDDL reads it: no exponent; ``float()`` of the text gives ``value`` back.

    Whole numbers below 2**31 are written as integers, others with a decimal
    point: VAL reads integers as 32-bit ones.
    """
    number = float(value)
    if not math.isfinite(number) or number < 0:
        raise ValueError(f"{value!r} has no PDDL number (finite and not negative)")
    if number.is_integer() and number < 2**31:
        return str(int(number))
    text = format(Decimal(repr(number)), "f")  # repr: the shortest text that round-trips
    return text if "." in text else text + ".0"


@cache
def _environment(directory: Path) -> jinja2.Environment:
    """The templates of one domain directory, kept for the process: Jinja compiles each
    template once; render_problem reads them all again when one's file changes. They
    render in hrcplan.sandbox's environment: confined to the directory, every value
    bounded."""
    import jinja2  # imported here: commands that render nothing need not load it

    from hrcplan.sandbox import ConfinedLoader, Sandbox

    env = Sandbox(
        loader=ConfinedLoader(directory),
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        autoescape=False,  # PDDL, not HTML
        bytecode_cache=_compiled_cache(),
        auto_reload=False,  # render_problem checks the files, once a problem
    )
    # Unchecked: hrcplan's own filter, a number's short text (and the one a problem calls
    # most often).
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
    # Named by the sandbox's code, which compiles the templates' checks in: a template
    # compiled by another version of it is never loaded.
    code = hashlib.sha256((Path(__file__).parent / "sandbox.py").read_bytes()).hexdigest()
    where = root / f"templates-{code[:16]}"
    try:
        where.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    return Compiled(str(where))


def render_problem(
    scenario: Scenario,
    domain: Domain,
    *,
    facts: Iterable[Atom] | None = None,
    state: StateModel | None = None,
    classical: bool = False,
) -> str:
    """The problem text; ``facts`` and ``state`` default to the scenario's initial ones.

    The last RENDERED_KEPT (hrcplan.domain) problems are kept with the domain, keyed by the template
    and all that goes into it, and forgotten when a template file that Jinja has read
    (the template, one it extends or includes) changes.
    """
    from hrcplan.sandbox import Deadline  # with Jinja, which only rendering needs

    facts = frozenset(scenario.initial_facts(domain.roles) if facts is None else facts)
    state = scenario.state if state is None else state
    environment = _environment(domain.directory)
    assert environment.cache is not None  # Jinja keeps the templates it has read
    if not all(t.is_up_to_date for t in environment.cache.values()):
        # A file changed: every template is read again, and a template read again is a
        # new key, for every domain of the directory.
        with _KEEPING:
            environment.cache.clear()
            domain._rendered.clear()
    with _template_errors(domain):
        template = environment.get_template(domain.template_name)
    key = (template, scenario, facts, state, classical)
    if (text := domain._rendered.get(key)) is None:
        variables = _variables(scenario, domain, facts, state, classical)
        pieces: list[str] = []
        size = 0
        with _template_errors(domain), Deadline():
            for piece in template.generate(**variables):
                size += len(piece)
                if size > MAX_PROBLEM_CHARS:
                    raise DomainError(f"{_template_path(domain)}: renders more than "
                                      f"{MAX_PROBLEM_CHARS // 2**20} MiB; check its loops")
                pieces.append(piece)
        text = "".join(pieces)
        domain._rendered.put(key, text)
    return text


def _variables(scenario: Scenario, domain: Domain, facts: frozenset[Atom], state: StateModel,
               classical: bool) -> dict[str, Any]:
    """What the template receives (see the module's docstring)."""
    grouped: dict[str, list[str]] = defaultdict(list)
    for agent in scenario.agents:
        grouped[agent.kind.value].append(agent.name)
    grouped[domain.roles.location].extend(scenario.locations)
    for thing in scenario.objects:
        grouped[thing.type].append(thing.name)
    # The state as the costs it stands for (linear: the values themselves).
    agents = [(a.name, scenario.cost_model.agent(state, a.name)) for a in scenario.agents]
    action_costs = [
        (f"cost-{action.name}", name, loc, round(CLASSICAL_COST_SCALE * (
            domain.cost_terms[action.name].evaluate(s.knowledge, s.motivation,
                                                    s.capacity_at(loc), scenario.base_cost)
            + scenario.time_weight * action.duration)))
        for action in sorted(domain.actions.values(), key=lambda a: a.name)
        for name, s in agents for loc in scenario.locations
    ]
    if classical:
        _check_classical_range(scenario, domain)
    negative = [c for c in action_costs if c[3] < 0] if classical else []
    if negative:
        function, who, where, cost = negative[0]
        raise DomainError(f"{domain.directory / 'domain.pddl'}: the cost term of action "
                          f"{function[5:]} is negative ({cost / CLASSICAL_COST_SCALE:g}) for "
                          f"{who} at {where} with {scenario.path}'s base_cost and state; a "
                          "classical planner takes no negative action costs: write the cost "
                          "term so that it is never below 0")
    too_high = [c for c in action_costs if c[3] > MAX_CLASSICAL_COST] if classical else []
    if too_high:
        function, who, where, cost = too_high[0]
        raise InputError(f"{scenario.path}: base_cost, time_weight and the agent state make "
                         f"({function} {who} {where}) {cost} for the classical twin, above "
                         f"Fast Downward's limit of {MAX_CLASSICAL_COST}; use smaller values")
    return {"name": scenario.name,
            "domain": domain.classical_name if classical else domain.name,
            "objects": sorted((t, sorted(names)) for t, names in grouped.items()),
            "facts": sorted(facts), "goal": list(scenario.goal),
            "locations": list(scenario.locations), "state": agents,
            "base_cost": scenario.base_cost, "time_weight": scenario.time_weight,
            "classical": classical, "action_costs": action_costs}


def _check_classical_range(scenario: Scenario, domain: Domain) -> None:
    """Every state a run may meet (each component anywhere in [0, max_cost]: a timeline's
    event, a sensor's reading, the estimator's belief) keeps the classical costs within
    Fast Downward's limit: refused at the first plan, not when the run gets there."""
    top = scenario.state.max_cost
    dearest = scenario.cost_model.cost(top, top)  # a cost model's cost grows with the value
    checked = (dearest, scenario.base_cost, scenario.time_weight)
    if checked in domain._classical_ranges:
        return  # checked already: a run renders many problems of one scenario
    corners = [(k, m, c) for k in (0.0, dearest) for m in (0.0, dearest)
               for c in (0.0, dearest)]
    for action in sorted(domain.actions.values(), key=lambda a: a.name):
        term = domain.cost_terms[action.name]
        worst = max(term.evaluate(k, m, c, scenario.base_cost) for k, m, c in corners)
        cost = round(CLASSICAL_COST_SCALE * (worst + scenario.time_weight * action.duration))
        if cost > MAX_CLASSICAL_COST:
            raise InputError(
                f"{scenario.path}: state.max_cost: {top:g} lets an agent's state (a timeline "
                "event, a sensor reading, the estimated belief) make action "
                f"{action.name} cost {cost} for the classical twin, above Fast Downward's limit "
                f"of {MAX_CLASSICAL_COST}, and the run would stop there; for a classical "
                "planner, use a smaller max_cost (or base_cost, time_weight), or plan with a "
                "temporal planner")
    with _KEEPING:
        domain._classical_ranges.add(checked)


def _template_path(domain: Domain) -> Path:
    return domain.directory / domain.template_name


@contextlib.contextmanager
def _template_errors(domain: Domain) -> Iterator[None]:
    """A failure of ``domain``'s template as one DomainError that names it (its path made
    only then: a warm sweep renders thousands of problems from memory)."""
    import jinja2

    try:
        yield
    except jinja2.TemplateError as e:
        line = getattr(e, "lineno", None)
        where = f"line {line}: " if line else ""
        raise DomainError(f"{_template_path(domain)}: {where}{str(e)[:200]}") from None
    except UnicodeDecodeError as e:
        raise DomainError(f"{_template_path(domain)} (or a template it extends): byte "
                          f"{e.start + 1} is not UTF-8 text; save it as UTF-8") from None
    except RecursionError:
        raise DomainError(f"{_template_path(domain)}: the template recurses without end"
                          ) from None
    except (ArithmeticError, TypeError, ValueError, LookupError, AttributeError,
            AssertionError, RuntimeError) as e:
        # Runtime errors inside the template ({{ 1/0 }}, a filter on the wrong value, an
        # argument a filter asserts against: truncate(-1)).
        raise DomainError(f"{_template_path(domain)}: the template failed: "
                          f"{type(e).__name__}: {str(e)[:200]}") from None
