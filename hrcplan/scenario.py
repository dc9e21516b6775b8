"""Scenario files: YAML in, checked against its shape (hrcplan.scenario_file), a frozen
``Scenario`` out.

A scenario names its domain (a directory, relative to the scenario file), the
agents, locations, objects and their locations, other initial facts, the goal
and the agents' state (see hrcplan.state; an agent-state file may replace it).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import re
from collections import Counter
from dataclasses import dataclass, field, replace
from enum import Enum
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING

from hrcplan import __version__
from hrcplan.costs import CostModel
from hrcplan.errors import HrcplanError, InputError
from hrcplan.examples import Kind, locate, names, shipped
from hrcplan.files import user_cache_dir, write_whole
from hrcplan.reading import (
    MAX_NAME,
    NAME,
    RESERVED,
    Document,
    parse_document,
    read_document,
    read_text,
)
from hrcplan.reading import Atom as Atom
from hrcplan.reading import cut as cut
from hrcplan.reading import listing as listing
from hrcplan.state import COMPONENTS as COMPONENTS
from hrcplan.state import AgentState as AgentState
from hrcplan.state import StateModel as StateModel

if TYPE_CHECKING:
    from hrcplan.roles import Roles

CACHE_FORMAT = 1


class AgentKind(str, Enum):
    ROBOT = "robot"
    HUMAN = "human"


@dataclass(frozen=True)
class Agent:
    name: str
    kind: AgentKind
    location: str


@dataclass(frozen=True)
class Thing:
    """An object of the task (a box, a part, a tool) and where it starts."""

    name: str
    type: str
    location: str | None


@dataclass(frozen=True)
class Scenario:
    """A collaborative task: who and what is where, and what must become true."""

    name: str
    path: Path
    domain_dir: Path
    agents: tuple[Agent, ...]
    locations: tuple[str, ...]
    objects: tuple[Thing, ...]
    init: tuple[Atom, ...]
    goal: tuple[Atom, ...]
    state: StateModel = field(default_factory=StateModel)
    base_cost: float = 1.0
    time_weight: float = 0.1
    cost_model: CostModel = CostModel.LINEAR
    """How the agents' state values become the costs the planner weighs."""

    def __post_init__(self) -> None:
        names = Counter([a.name for a in self.agents] + list(self.locations)
                        + [o.name for o in self.objects])
        duplicates = sorted(n for n, count in names.items() if count > 1)
        if duplicates:
            raise InputError(
                f"{self.path}: names used twice: {listing(duplicates)}; "
                "every agent, location and object needs its own name"
            )

    def initial_facts(self, roles: Roles) -> frozenset[Atom]:
        """The world at time 0: where agents and objects are (in the domain's ``roles``),
        plus ``init``."""
        facts = {(roles.agent_at, a.name, a.location) for a in self.agents}
        if roles.object_at is not None:  # without it no object has a location (checked)
            facts |= {(roles.object_at, o.name, o.location) for o in self.objects
                      if o.location}
        return frozenset(facts | set(self.init))

    def with_state(self, state: StateModel) -> Scenario:
        return replace(self, state=state)


def load_scenario(path: str | Path, state_path: Path | None = None) -> Scenario:
    """Load and check a scenario (a path, or a shipped scenario's name); ``state_path``
    replaces its ``state`` section.

    A scenario checked once is kept in the user cache, named by a hash of its path,
    its text and hrcplan's reading code: the next command reads it back without
    checking it again (pydantic's start-up alone is longer than a plan of the paper's
    scenario). Its domain directory is found anew each time.
    """
    path = locate(path, Kind.SCENARIO)
    text = read_text(path)
    kept = None if state_path is not None else _cache_path(path, text)
    if kept is not None and (scenario := _read_cached(kept, path)) is not None:
        return scenario
    scenario, domain = _checked(path, text, state_path)
    if kept is not None:
        _write_cached(kept, scenario, domain)
    return scenario


def parse_scenario(path: Path, text: str) -> Scenario:
    """The scenario ``text`` holds, checked as if read from ``path`` (which need not
    exist; its domain is found relative to it), and not kept in the cache."""
    return _checked(path, text, None)[0]


def _checked(path: Path, text: str, state_path: Path | None) -> tuple[Scenario, str]:
    """The scenario ``text`` holds, checked against its shape, and its ``domain`` as
    written."""
    from hrcplan.inputs import read_state
    from hrcplan.scenario_file import ScenarioFile, check_locations

    doc = parse_document(text, path)
    shape = doc.validate(ScenarioFile)
    domain_dir = _domain_dir(path, shape.domain)
    if domain_dir is None:
        raise doc.fail(("domain",), f"{path.parent / shape.domain} is not a directory; give "
                       "the domain directory's path relative to this file, e.g. "
                       f"../domains/paper, or name a shipped domain: {names(Kind.DOMAIN)}")
    check_locations(doc, shape)
    agents = tuple(Agent(a.name, AgentKind(a.type), a.at) for a in shape.agents)
    agent_names = [a.name for a in agents]
    if state_path is not None:
        state = read_state(read_document(state_path), (), agent_names, shape.locations)
    else:
        state = read_state(doc, ("state",), agent_names, shape.locations) \
            if "state" in doc.data else StateModel()
    scenario = Scenario(
        name=shape.name or _default_name(path), path=path, domain_dir=domain_dir,
        agents=agents, locations=shape.locations,
        objects=tuple(Thing(o.name, o.type, o.at) for o in shape.objects),
        init=shape.init, goal=shape.goal, state=state,
        base_cost=shape.base_cost, time_weight=shape.time_weight,
        cost_model=CostModel(shape.cost_model))
    _check_references(scenario, doc)
    return scenario, shape.domain


def _domain_dir(path: Path, domain: str) -> Path | None:
    """The domain directory a scenario's ``domain`` names: a path relative to the
    scenario's file, or a shipped domain's name (None: neither is a directory)."""
    found = path.parent / domain
    if not found.is_dir():
        found = shipped(Path(domain), Kind.DOMAIN) or found
    return found if found.is_dir() else None


# -- checked scenarios across processes ---------------------------------------------


@cache
def _code_digest() -> str:
    # A change to the reading code invalidates what it kept, even within a version.
    here = Path(__file__).parent
    digest = hashlib.sha256()
    for name in ("scenario.py", "scenario_file.py", "inputs.py", "reading.py", "state.py"):
        digest.update((here / name).read_bytes())
    return digest.hexdigest()


def _cache_path(path: Path, text: str) -> Path | None:
    root = user_cache_dir()
    if root is None:
        return None
    key = hashlib.sha256(json.dumps([CACHE_FORMAT, __version__, _code_digest(), str(path),
                                     text]).encode("utf-8"))
    return root / "scenarios" / f"{key.hexdigest()}.json"


def _write_cached(kept: Path, scenario: Scenario, domain: str) -> None:
    state = scenario.state
    data = {
        "key": kept.stem, "domain": domain, "name": scenario.name,
        "agents": [[a.name, a.kind.value, a.location] for a in scenario.agents],
        "locations": scenario.locations,
        "objects": [[o.name, o.type, o.location] for o in scenario.objects],
        "init": scenario.init, "goal": scenario.goal,
        "base_cost": scenario.base_cost, "time_weight": scenario.time_weight,
        "max_cost": state.max_cost, "cost_model": scenario.cost_model.value,
        "state": [[agent, s.knowledge, s.motivation, s.capacity_default, s.capacity]
                  for agent, s in state.agents],
    }
    with contextlib.suppress(HrcplanError):  # an unwritable cache costs time, never a command
        write_whole(kept, json.dumps(data))


def _read_cached(kept: Path, path: Path) -> Scenario | None:
    """The scenario kept in ``kept``, or None if there is none, it is damaged, or its
    domain directory is not found (checking it again says why)."""
    try:
        data = json.loads(kept.read_text(encoding="utf-8"))
        domain_dir = _domain_dir(path, str(data["domain"]))
        if data["key"] != kept.stem or domain_dir is None:
            return None
        state = StateModel(tuple(
            (str(agent), AgentState(float(k), float(m), float(c),
                                    tuple((str(loc), float(v)) for loc, v in per)))
            for agent, k, m, c, per in data["state"]), float(data["max_cost"]))
        return Scenario(
            name=str(data["name"]), path=path, domain_dir=domain_dir,
            agents=tuple(Agent(str(n), AgentKind(k), str(at)) for n, k, at in data["agents"]),
            locations=tuple(map(str, data["locations"])),
            objects=tuple(Thing(str(n), str(t), None if at is None else str(at))
                          for n, t, at in data["objects"]),
            init=tuple(tuple(map(str, fact)) for fact in data["init"]),
            goal=tuple(tuple(map(str, fact)) for fact in data["goal"]),
            state=state, base_cost=float(data["base_cost"]),
            time_weight=float(data["time_weight"]),
            cost_model=CostModel(data["cost_model"]))
    except (OSError, ValueError, KeyError, TypeError, RecursionError):
        return None  # json.JSONDecodeError and UnicodeDecodeError are ValueErrors


def _default_name(path: Path) -> str:
    stem = re.sub(r"[^a-z0-9_-]", "-", path.stem.lower())
    stem = stem[:MAX_NAME - 2]
    return stem if NAME.fullmatch(stem) and stem not in RESERVED else f"p-{stem}"


def _check_references(scenario: Scenario, doc: Document) -> None:
    """Every argument of a fact must be a declared agent, location or object."""
    known = {a.name for a in scenario.agents} | set(scenario.locations)
    known |= {o.name for o in scenario.objects}
    for section, facts in (("init", scenario.init), ("goal", scenario.goal)):
        for i, fact in enumerate(facts):
            for arg in fact[1:]:
                if arg not in known:
                    raise doc.fail((section, i), f"{arg!r} in ({' '.join(fact)}) is not an "
                                   "agent, location or object of this scenario")
