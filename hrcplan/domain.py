"""Domains: a directory with the durative domain, and what hrcplan derives from it.

The action semantics the simulator and the scheduler use are read from the
domain files themselves (the durative one by hrcplan.durative, the classical
twin by the ``pddl`` package), so a new domain that follows the agent-state
convention works without code changes. The convention, checked when a domain is loaded:

- functions ``(knowledge ?a)``, ``(motivation ?a)``, ``(capacity ?a ?l)`` and
  ``(base-cost)``; capacity's argument types are the agent and location types;
- types ``robot`` and ``human``, subtypes of the agent type;
- every action's first parameter is the agent that performs it, and it adds
  one cost term of the agent's state to total-cost (see hrcplan.twin);
- the roles (where agents and objects are, what an agent holds) are
  predicates of the domain's own choosing (see hrcplan.roles).

Beside ``domain.pddl`` a directory may hold ``classical.pddl`` (a twin written
by hand, checked against the durative domain; otherwise it is generated),
``problem.pddl.j2`` (a problem template; otherwise the convention's) and
``domain.yaml`` (roles that cannot be inferred).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, replace
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hrcplan import __version__
from hrcplan.durative import (
    ActionSchema,
    DurativeSource,
    GroundAction,
    action_schemas,
    first_problem,
    is_a,
    literal_problems,
    number_problems,
    read_durative,
    signatures_of,
    types_of,
)
from hrcplan.errors import DomainError, HrcplanError, InputError
from hrcplan.files import user_cache_dir, write_whole
from hrcplan.memo import Recent
from hrcplan.reading import MAX_INPUT_BYTES, not_utf8
from hrcplan.roles import ROLES_FILE, RoleReading, Roles, declared_roles, read_roles
from hrcplan.twin import CostTerm, classical_twin, cost_terms

if TYPE_CHECKING:
    from hrcplan.scenario import Atom, Scenario

DOMAIN_FILE = "domain.pddl"
CLASSICAL_FILE = "classical.pddl"
TEMPLATE_FILE = "problem.pddl.j2"
DEFAULT_TEMPLATE = "agent-state-problem.pddl.j2"
STATE_FUNCTIONS = ("knowledge", "motivation", "capacity", "base-cost")
CACHE_FORMAT = 1


GROUNDED_KEPT = 4096
RENDERED_KEPT = 256


@dataclass(frozen=True)
class Domain:
    """A domain directory, checked against the agent-state convention."""

    name: str
    classical_name: str
    directory: Path
    types: Mapping[str, str]
    """Every type of the domain and its parent (``object`` for the roots)."""
    predicates: Mapping[str, int]
    actions: Mapping[str, ActionSchema]
    cost_terms: Mapping[str, CostTerm]
    """Per action, what it adds to total-cost, and which argument's capacity counts."""
    roles: Roles
    generated_twin: bool = False
    """The classical twin was generated from the durative domain (no classical.pddl)."""
    own_template: bool = True
    """The directory has its own problem.pddl.j2; otherwise the convention's is used."""
    signatures: Mapping[str, tuple[frozenset[str], ...]] = field(default_factory=dict)
    """Per predicate, the types each argument may have (empty: any type)."""
    durative_text: str = field(repr=False, default="")
    classical_text: str = field(repr=False, default="")
    _grounded: dict[tuple[str, tuple[str, ...]], GroundAction] = field(
        default_factory=dict, init=False, repr=False, compare=False)
    """Actions grounded so far: a run grounds the same few actions again and again."""
    _rendered: Recent[tuple[object, ...], str] = field(
        default_factory=lambda: Recent(RENDERED_KEPT), init=False, repr=False, compare=False)
    """Problems rendered lately (see render.render_problem): a sweep's runs plan the same
    few problems again and again."""
    _classical_ranges: set[tuple[float, float, float]] = field(
        default_factory=set, init=False, repr=False, compare=False)
    """The (max_cost, base_cost, time_weight) whose states keep every classical cost within
    Fast Downward's limit (see render._check_classical_range)."""

    @property
    def cost_location(self) -> dict[str, int]:
        """Per action, the index of the argument whose capacity counts (a move's destination)."""
        return {name: term.location for name, term in self.cost_terms.items()}

    @property
    def template_name(self) -> str:
        return TEMPLATE_FILE if self.own_template else DEFAULT_TEMPLATE

    def text(self, classical: bool) -> str:
        """The PDDL of the durative domain or of its classical twin, as read at load."""
        return self.classical_text if classical else self.durative_text

    def ground(self, name: str, args: tuple[str, ...]) -> GroundAction:
        if (known := self._grounded.get((name, args))) is None:
            known = self.actions[name].ground(args)
            if len(self._grounded) < GROUNDED_KEPT:  # a world's peer may send any arguments
                self._grounded[name, args] = known
        return known



_LOADED: dict[tuple[Path, str, str, str, bool], Domain] = {}


def load_domain(directory: Path) -> Domain:
    """Read and check the domain in ``directory``.

    Only ``domain.pddl`` is needed: without ``classical.pddl`` the twin is
    generated, without ``problem.pddl.j2`` the convention's template is used,
    and ``domain.yaml`` declares the roles that cannot be inferred. The files
    are read on every call, but parsed once per process for the same
    contents, and across processes the parsed semantics are kept in the
    user's cache directory (see ``_cache_path``).
    """
    directory = directory.resolve()
    if not _present(directory / DOMAIN_FILE):
        raise DomainError(f"{directory}: no {DOMAIN_FILE}; a domain directory needs at least "
                          f"{DOMAIN_FILE} (see the manual's Domains, docs/formats.md)")
    durative, classical, roles = (_read(directory / name)
                                  for name in (DOMAIN_FILE, CLASSICAL_FILE, ROLES_FILE))
    own_template = _present(directory / TEMPLATE_FILE)
    loaded = (directory, durative, classical, roles, own_template)
    if (known := _LOADED.get(loaded)) is not None:
        return known
    stored = _cache_path(durative, classical, roles)
    domain = _read_cached(stored, *loaded) if stored else None
    if domain is None:
        domain = _parse(*loaded)
        if stored:
            _write_cached(stored, domain)
    _LOADED[loaded] = domain
    return domain


def _present(path: Path) -> bool:
    """Whether the domain file ``path`` is there; DomainError if something other than a
    file is there (a directory, a pipe, a device, a broken link), which would otherwise
    be taken silently for a file that is not there."""
    if path.is_file():
        return True
    if not os.path.lexists(path):
        return False
    what = "a broken link" if not path.exists() else "not a regular file"
    raise DomainError(f"{path}: {what} (a domain file must be a file): make it one, or "
                      "remove it")


def _read(path: Path) -> str:
    """A domain file's text; "" for an optional file that is not there."""
    if not _present(path):
        return ""
    try:
        with path.open("rb") as f:
            raw = f.read(MAX_INPUT_BYTES + 1)
    except OSError as e:
        raise DomainError(f"{path}: cannot read: {e.strerror}") from None
    if len(raw) > MAX_INPUT_BYTES:  # every planner call would copy it
        raise DomainError(f"{path}: larger than {MAX_INPUT_BYTES // 2**20} MiB; is this the "
                          "right file?")
    try:  # as read_text reads it: "\r\n" and "\r" are line ends
        return raw.decode("utf-8").replace("\r\n", "\n").replace("\r", "\n")
    except UnicodeDecodeError as e:
        raise DomainError(f"{path}: {not_utf8(raw, e)}; save it as UTF-8") from None


def _parse(directory: Path, durative_text: str, classical_text: str, roles_text: str,
           own_template: bool) -> Domain:
    """The domain of these texts, checked against the convention (a DomainError: the
    first problem, and how many more there are)."""
    checked = _check(directory, durative_text, classical_text, roles_text, own_template)
    if checked.domain is None:
        raise first_problem(checked.problems, directory)
    return checked.domain


@dataclass(frozen=True)
class DomainCheck:
    """A domain directory checked against the convention: every problem found (in the
    order a load meets them), the domain if there is none, and what was read of it on
    the way (empty where a problem stopped the reading)."""

    directory: Path
    problems: tuple[DomainError, ...]
    domain: Domain | None = None
    actions: Mapping[str, ActionSchema] = field(default_factory=dict)
    types: Mapping[str, str] = field(default_factory=dict)
    agent_type: str | None = None
    roles: RoleReading | None = None


def check_directory(directory: Path) -> DomainCheck:
    """Check the domain in ``directory`` (see load_domain), listing every problem."""
    directory = directory.resolve()
    if not (directory / DOMAIN_FILE).is_file():
        load_domain(directory)  # its error says what a domain directory needs
    durative, classical, roles = (_read(directory / name)
                                  for name in (DOMAIN_FILE, CLASSICAL_FILE, ROLES_FILE))
    return _check(directory, durative, classical, roles, (directory / TEMPLATE_FILE).is_file())


def _check(directory: Path, durative_text: str, classical_text: str, roles_text: str,
           own_template: bool) -> DomainCheck:
    """The domain of these texts, or every problem with it; a stage that needs what a
    problem left unread is passed over."""
    path = directory / DOMAIN_FILE
    try:
        source = read_durative(durative_text, path)
        schemas = action_schemas(source, path)
    except DomainError as e:
        return DomainCheck(directory, (e,))
    problems = literal_problems(source, path)
    types, agent_type, location_type, wrong = _agent_types(source, path)
    problems += wrong
    if agent_type is None or location_type is None:
        return DomainCheck(directory, tuple(problems), actions=schemas, types=types)
    terms, wrong = cost_terms(source, path, lambda t: is_a(types, t, location_type),
                              lambda t: is_a(types, t, agent_type))
    problems += wrong + number_problems(source, path)
    try:
        declared = declared_roles(directory, roles_text)
    except DomainError as e:
        return DomainCheck(directory, (*problems, e), None, schemas, types, agent_type)
    roles = read_roles(signatures_of(source, ":predicates"), types, agent_type,
                       location_type, declared, path, schemas)
    seen = DomainCheck(directory, (), None, schemas, types, agent_type, roles)
    if problems:  # the twin is made of every action's cost term
        return replace(seen, problems=(*problems, *roles.problems))
    generated = not classical_text
    twin_path = directory / (CLASSICAL_FILE if not generated else f"{CLASSICAL_FILE} (generated)")
    try:
        if generated:
            classical_text = classical_twin(source, terms, agent_type, location_type, path)
        classical = _parse_twin(classical_text, twin_path, path if generated else None)
        if roles.problems:
            return replace(seen, problems=roles.problems)
        _check_twin(classical, schemas, terms, twin_path)
    except DomainError as e:
        return replace(seen, problems=(e, *roles.problems))
    return replace(seen, domain=Domain(
        name=source.name,
        classical_name=str(classical.name),
        directory=directory,
        types=types,
        predicates={str(p.name): len(p.terms) for p in classical.predicates},
        actions=schemas,
        cost_terms=terms,
        roles=roles.roles,
        generated_twin=generated,
        own_template=own_template,
        signatures={str(p.name): tuple(frozenset(map(str, t.type_tags)) for t in p.terms)
                    for p in classical.predicates},
        durative_text=durative_text,
        classical_text=classical_text,
    ))


def _agent_types(source: DurativeSource, path: Path) -> tuple[
        dict[str, str], str | None, str | None, list[DomainError]]:
    """The domain's types, its agent and location types (capacity's arguments; None
    where the convention's functions or types do not give them), and the problems with
    them."""
    functions = signatures_of(source, ":functions")
    types = types_of(source)
    missing = [f for f in STATE_FUNCTIONS if f not in functions]
    if missing:
        return types, None, None, [DomainError(
            f"{path}: the agent-state function(s) {', '.join(missing)} not declared in "
            ":functions; see the convention in docs/formats.md")]
    if len(functions["capacity"]) != 2:
        return types, None, None, [DomainError(
            f"{path}: declare capacity as (capacity ?a - AGENT ?l - LOCATION)")]
    agent_type, location_type = functions["capacity"]
    for kind, what in ((agent_type, "agent"), (location_type, "location")):
        if kind not in types:
            return types, None, None, [DomainError(
                f"{path}: the {what} type {kind!r} (capacity's argument) is not declared "
                "in :types")]
    problems = [DomainError(f"{path}: declare the agent types as robot human - {agent_type} "
                            "in :types; scenarios name agents of type robot or human")
                for kind in ("robot", "human") if not is_a(types, kind, agent_type)]
    return types, agent_type, location_type, problems[:1]


def _parse_twin(text: str, path: Path, source: Path | None) -> Any:
    """The ``pddl`` package's model of the classical twin (generated from ``source``)."""
    # The parser takes much of a command's start-up: imported only on a cache miss.
    from pddl.parser.domain import DomainParser

    try:
        return DomainParser()(text)
    except Exception as e:  # the pddl package raises its own errors and lark's
        # A generated twin copies domain.pddl's declarations: what it lacks (a
        # requirement such as :equality or :typing) is domain.pddl's to fix.
        cause = "" if source is None else (
            f"; the twin is generated from {source}, so the cause is there (a requirement "
            "it does not declare, say): fix it there, or write classical.pddl")
        raise DomainError(f"{path}: cannot parse: {str(e)[:300]}{cause}") from None


def _check_twin(classical: Any, schemas: Mapping[str, ActionSchema],
                terms: Mapping[str, CostTerm], twin_path: Path) -> None:
    """The twin has the durative domain's actions, parameters and cost locations."""
    twin_actions = {a.name for a in classical.actions}
    if twin_actions != set(schemas):
        raise DomainError(f"{twin_path}: has actions {sorted(twin_actions)} but {DOMAIN_FILE} "
                          f"has {sorted(schemas)}; the twin must match")
    for action in classical.actions:
        durative_types = [t for _, t in schemas[action.name].parameters]
        twin = ["/".join(sorted(p.type_tags)) for p in action.parameters]
        if durative_types != twin:
            raise DomainError(f"{twin_path}: action {action.name} takes ({' '.join(twin)}) but "
                              f"({' '.join(durative_types)}) in {DOMAIN_FILE}; the twin's "
                              "parameters must be the same, in the same order")
        where = _cost_location(action, twin_path)
        if where != terms[action.name].location:
            names = [v for v, _ in schemas[action.name].parameters]
            raise DomainError(f"{twin_path}: action {action.name} charges the capacity at "
                              f"{names[where]} but {DOMAIN_FILE} charges it at "
                              f"{names[terms[action.name].location]}; make them the same")


# -- the parsed semantics across processes ---------------------------------------


@cache
def _code_digest() -> str:
    # A change to the parsing code (this module, the reader, the cost terms and twin,
    # the roles)
    # invalidates the cache even within a version.
    here = Path(__file__).parent
    digest = hashlib.sha256()
    for name in ("domain.py", "durative.py", "twin.py", "roles.py", "roles_file.py",
                 "reading.py", "inputs.py"):
        digest.update((here / name).read_bytes())
    return digest.hexdigest()


def _cache_path(durative_text: str, classical_text: str, roles_text: str) -> Path | None:
    """Where the semantics of these texts are kept in the user cache directory, named
    by a hash of the texts and of hrcplan's version and parsing code, so a change to
    any of them is a miss."""
    root = user_cache_dir()
    if root is None:
        return None
    key = hashlib.sha256(json.dumps([CACHE_FORMAT, __version__, _code_digest(),
                                     durative_text, classical_text, roles_text]
                                    ).encode("utf-8"))
    return root / "domains" / f"{key.hexdigest()}.json"


def _atoms(parts: Mapping[str, frozenset[Atom]]) -> dict[str, list[list[str]]]:
    return {when: sorted(list(atom) for atom in atoms) for when, atoms in parts.items()}


def _write_cached(path: Path, domain: Domain) -> None:
    data = {
        "key": path.stem, "name": domain.name, "classical_name": domain.classical_name,
        "types": domain.types, "predicates": domain.predicates,
        "cost_terms": [[t.action, t.expression, t.location] for t in domain.cost_terms.values()],
        "roles": asdict(domain.roles), "generated_twin": domain.generated_twin,
        "classical_text": domain.classical_text,
        "signatures": {p: [sorted(kinds) for kinds in args]
                       for p, args in domain.signatures.items()},
        "actions": [{"name": a.name, "parameters": a.parameters, "duration": a.duration,
                     "cond_pos": _atoms(a.cond_pos), "cond_neg": _atoms(a.cond_neg),
                     "add": _atoms(a.add), "delete": _atoms(a.delete)}
                    for a in domain.actions.values()],
    }
    with contextlib.suppress(HrcplanError):  # an unwritable cache costs time, never a command
        write_whole(path, json.dumps(data))


def _read_cached(path: Path, directory: Path, durative_text: str, classical_text: str,
                 roles_text: str, own_template: bool) -> Domain | None:
    """The domain kept in ``path``, or None if there is none or it is damaged."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        if data["key"] != path.stem:
            return None

        def atoms(parts: dict[str, list[list[str]]]) -> dict[str, frozenset[Atom]]:
            return {str(when): frozenset(tuple(map(str, atom)) for atom in atoms)
                    for when, atoms in parts.items()}

        actions = {a["name"]: ActionSchema(
            name=str(a["name"]),
            parameters=tuple((str(var), str(kind)) for var, kind in a["parameters"]),
            duration=float(a["duration"]), cond_pos=atoms(a["cond_pos"]),
            cond_neg=atoms(a["cond_neg"]), add=atoms(a["add"]), delete=atoms(a["delete"]),
        ) for a in data["actions"]}
        return Domain(
            name=str(data["name"]), classical_name=str(data["classical_name"]),
            directory=directory,
            types={str(k): str(v) for k, v in data["types"].items()},
            predicates={str(k): int(v) for k, v in data["predicates"].items()},
            actions=actions,
            cost_terms={str(a): CostTerm(str(a), e, int(i)) for a, e, i in data["cost_terms"]},
            roles=Roles(**data["roles"]), generated_twin=bool(data["generated_twin"]),
            own_template=own_template, durative_text=durative_text,
            classical_text=str(data["classical_text"]),
            signatures={str(p): tuple(frozenset(map(str, kinds)) for kinds in args)
                        for p, args in data["signatures"].items()},
        )
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError, AttributeError):
        return None  # a missing or damaged entry is a miss; it is written anew


def _cost_location(action: Any, path: Path) -> int:
    """Which parameter of a twin action names the location in its ``(cost-A ?a ?l)``."""
    # An action with one effect has no (and ...): the pddl package gives the effect itself.
    single = type(action.effect).__name__ != "And"
    effects = [action.effect] if single else getattr(action.effect, "operands", [])
    for effect in effects:
        if type(effect).__name__ != "Increase":
            continue
        function = effect.operands[1]
        terms = [str(t) for t in getattr(function, "terms", ())]
        params = [str(p) for p in action.parameters]
        named = str(getattr(function, "name", "")) == f"cost-{action.name}"
        if named and len(terms) == 2 and terms[0] == params[0] and terms[1] in params:
            return params.index(terms[1])
    raise DomainError(f"{path}: action {action.name} must add (cost-{action.name} ?agent "
                      "?location) to total-cost, ?agent its first parameter; see docs/formats.md")


def check_scenario(scenario: Scenario, domain: Domain) -> None:
    """Check the scenario's types and facts against the domain's vocabulary."""
    where = scenario.path
    kinds = {a.name: a.kind.value for a in scenario.agents}
    kinds |= {loc: domain.roles.location for loc in scenario.locations}
    kinds |= {o.name: o.type for o in scenario.objects}
    for i, thing in enumerate(scenario.objects):
        if thing.type not in domain.types:
            raise InputError(f"{where}: objects[{i}].type: {thing.type!r} is not a type of "
                             f"domain {domain.name}; its types: {', '.join(sorted(domain.types))}")
        if thing.location is not None and domain.roles.object_at is None:
            raise InputError(f"{where}: objects[{i}].at: domain {domain.name} has no predicate "
                             "saying where an object is (roles.object_at is absent); leave "
                             "out at, and give the object's facts in init")
    for section, facts in (("init", scenario.init), ("goal", scenario.goal)):
        for i, fact in enumerate(facts):
            arity = domain.predicates.get(fact[0])
            if arity is None:
                raise InputError(f"{where}: {section}[{i}]: {fact[0]!r} is not a predicate of "
                                 f"domain {domain.name}; its predicates: "
                                 f"{', '.join(sorted(domain.predicates))}")
            if arity != len(fact) - 1:
                raise InputError(f"{where}: {section}[{i}]: ({' '.join(fact)}) gives "
                                 f"{len(fact) - 1} arguments; {fact[0]} takes {arity}")
            for n, (arg, allowed) in enumerate(zip(fact[1:], domain.signatures.get(fact[0], ()),
                                                   strict=False), 1):
                kind = kinds.get(arg)
                if allowed and "object" not in allowed and kind is not None and \
                        not any(is_a(domain.types, kind, t) for t in allowed):
                    raise InputError(f"{where}: {section}[{i}]: ({' '.join(fact)}): argument "
                                     f"{n} of {fact[0]} must be a {' or '.join(sorted(allowed))}"
                                     f"; {arg} is a {kind}")


def scenario_domain(scenario: Scenario) -> Domain:
    """The scenario's domain, read and checked against the scenario."""
    domain = load_domain(scenario.domain_dir)
    check_scenario(scenario, domain)
    return domain
