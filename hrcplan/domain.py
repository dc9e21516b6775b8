"""Domains: a directory with the durative domain, its classical twin and a template.

The action semantics the simulator and the scheduler use are read from the
domain files themselves (the durative one with pddlpy, the classical twin with
the ``pddl`` package), so a new domain that follows the agent-state convention
works without code changes:

- types ``robot`` and ``human`` (subtypes of ``agent``) and ``location``;
- ``(at ?x ?l)`` says where an agent or an object is;
- functions ``(knowledge ?a)``, ``(motivation ?a)``, ``(capacity ?a ?l)`` and
  ``(base-cost)`` in the durative domain, ``(cost-ACTION ?a ?l)`` per action in the twin;
- every action's first parameter is the agent that performs it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

from antlr4 import CommonTokenStream, InputStream, ParseTreeWalker
from antlr4.error.ErrorListener import ErrorListener
from pddl.parser.domain import DomainParser
from pddlpy.pddl import DomainListener
from pddlpy.pddlLexer import pddlLexer
from pddlpy.pddlParser import pddlParser

from hrcplan.errors import DomainError, InputError
from hrcplan.scenario import Atom, Scenario

DOMAIN_FILE = "domain.pddl"
CLASSICAL_FILE = "classical.pddl"
TEMPLATE_FILE = "problem.pddl.j2"
STATE_FUNCTIONS = ("knowledge", "motivation", "capacity", "base-cost")
CONDITION_POINTS = ("start", "over", "end")
EFFECT_POINTS = ("start", "end")


@dataclass(frozen=True)
class GroundAction:
    """One action with its arguments, and what it needs and does, split by time point.

    ``start``/``over``/``end`` hold the positive and negative conditions; an
    effect is applied at ``start`` or at ``end``. An instantaneous action has
    its preconditions at start and its effects at end.
    """

    name: str
    args: tuple[str, ...]
    duration: float
    cond_pos: Mapping[str, frozenset[Atom]]
    cond_neg: Mapping[str, frozenset[Atom]]
    add: Mapping[str, frozenset[Atom]]
    delete: Mapping[str, frozenset[Atom]]

    @property
    def agent(self) -> str:
        return self.args[0]

    def reads(self) -> frozenset[Atom]:
        return frozenset().union(*self.cond_pos.values(), *self.cond_neg.values())

    def writes(self) -> frozenset[Atom]:
        return frozenset().union(*self.add.values(), *self.delete.values())


@dataclass(frozen=True)
class ActionSchema:
    """A lifted action of the durative domain."""

    name: str
    parameters: tuple[tuple[str, str], ...]
    duration: float
    cond_pos: Mapping[str, frozenset[Atom]]
    cond_neg: Mapping[str, frozenset[Atom]]
    add: Mapping[str, frozenset[Atom]]
    delete: Mapping[str, frozenset[Atom]]

    def ground(self, args: tuple[str, ...]) -> GroundAction:
        if len(args) != len(self.parameters):
            raise ValueError(f"{self.name} takes {len(self.parameters)} arguments, got {args}")
        binding = {var: arg for (var, _), arg in zip(self.parameters, args, strict=True)}

        def sub(parts: Mapping[str, frozenset[Atom]]) -> dict[str, frozenset[Atom]]:
            return {when: frozenset(tuple(binding.get(t, t) for t in atom) for atom in atoms)
                    for when, atoms in parts.items()}

        return GroundAction(self.name, args, self.duration, sub(self.cond_pos),
                            sub(self.cond_neg), sub(self.add), sub(self.delete))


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
    cost_location: Mapping[str, int]
    """Per action, the index of the argument whose capacity counts (a move's destination)."""
    signatures: Mapping[str, tuple[frozenset[str], ...]] = field(default_factory=dict)
    """Per predicate, the types each argument may have (empty: any type)."""
    durative_text: str = field(repr=False, default="")
    classical_text: str = field(repr=False, default="")

    @property
    def pddl_path(self) -> Path:
        return self.directory / DOMAIN_FILE

    @property
    def classical_path(self) -> Path:
        return self.directory / CLASSICAL_FILE

    @property
    def template_path(self) -> Path:
        return self.directory / TEMPLATE_FILE

    def text(self, classical: bool) -> str:
        """The PDDL of the durative domain or of its classical twin, as read at load."""
        return self.classical_text if classical else self.durative_text

    def ground(self, name: str, args: tuple[str, ...]) -> GroundAction:
        return self.actions[name].ground(args)



class _RaiseOnSyntaxError(ErrorListener):  # type: ignore[misc]
    def __init__(self, path: Path) -> None:
        self.path = path

    def syntaxError(self, recognizer: Any, offending: Any, line: int, column: int,
                    msg: str, e: Any) -> None:
        # ANTLR's message repeats all the input it read; the token is what helps.
        token = getattr(offending, "text", None)
        what = f"unexpected {token!r}" if token else msg[:80]
        raise DomainError(f"{self.path}: line {line}, column {column + 1}: {what}; "
                          "check the parentheses and keywords there")


def _parse_durative(path: Path, text: str) -> tuple[str, DomainListener]:
    """The domain's name and pddlpy's model of it; a syntax error raises DomainError."""
    parser = pddlParser(CommonTokenStream(pddlLexer(InputStream(text))))
    parser.removeErrorListeners()
    parser.addErrorListener(_RaiseOnSyntaxError(path))
    tree = parser.domain()
    listener = DomainListener()
    ParseTreeWalker().walk(listener, tree)
    return str(tree.domainName().name().getText()).lower(), listener


def _freeze(parts: Mapping[str, Any], points: tuple[str, ...]) -> dict[str, frozenset[Atom]]:
    return {when: frozenset(tuple(a.predicate) for a in parts.get(when, ())) for when in points}


@cache
def load_domain(directory: Path) -> Domain:
    """Read and check the domain in ``directory`` (cached per directory)."""
    directory = directory.resolve()
    for needed in (DOMAIN_FILE, CLASSICAL_FILE, TEMPLATE_FILE):
        if not (directory / needed).is_file():
            raise DomainError(f"{directory}: no {needed}; a domain directory needs "
                              f"{DOMAIN_FILE}, {CLASSICAL_FILE} and {TEMPLATE_FILE}")
    durative_text = _read(directory / DOMAIN_FILE)
    classical_text = _read(directory / CLASSICAL_FILE)
    name, durative = _parse_durative(directory / DOMAIN_FILE, durative_text)
    try:
        classical = DomainParser()(classical_text)
    except Exception as e:  # the pddl package raises its own errors and lark's
        raise DomainError(f"{directory / CLASSICAL_FILE}: cannot parse: {str(e)[:300]}"
                          ) from None
    missing = [f for f in STATE_FUNCTIONS if f not in durative.functions]
    if missing:
        raise DomainError(f"{directory / DOMAIN_FILE}: missing the agent-state functions "
                          f"{', '.join(missing)}; see the convention in the README")
    schemas: dict[str, ActionSchema] = {}
    for action, op in {**durative.operators, **durative.durative_operators}.items():
        params = tuple(op.variable_list.items())
        if not params:
            raise DomainError(f"{directory / DOMAIN_FILE}: action {action} has no parameters; "
                              "its first parameter must be the acting agent")
        instantaneous = action in durative.operators
        schemas[action] = ActionSchema(
            name=action, parameters=params, duration=0.0 if instantaneous else float(op.duration),
            cond_pos=_freeze({"start": op.precondition_pos} if instantaneous
                             else op.condition_pos, CONDITION_POINTS),
            cond_neg=_freeze({"start": op.precondition_neg} if instantaneous
                             else op.condition_neg, CONDITION_POINTS),
            add=_freeze({"end": op.effect_pos} if instantaneous else op.effect_pos,
                        EFFECT_POINTS),
            delete=_freeze({"end": op.effect_neg} if instantaneous else op.effect_neg,
                           EFFECT_POINTS),
        )
    twin_actions = {a.name for a in classical.actions}
    cost_location = {a.name: _cost_location(a, directory / CLASSICAL_FILE)
                     for a in classical.actions}
    if twin_actions != set(schemas):
        raise DomainError(f"{directory}: {CLASSICAL_FILE} has actions {sorted(twin_actions)} "
                          f"but {DOMAIN_FILE} has {sorted(schemas)}; the twin must match")
    types = {str(k): str(v) if v is not None else "object" for k, v in classical.types.items()}
    for action in classical.actions:
        durative = [t for _, t in schemas[action.name].parameters]
        twin = ["/".join(sorted(p.type_tags)) for p in action.parameters]
        if durative != twin:
            raise DomainError(f"{directory}: action {action.name} takes ({' '.join(durative)}) "
                              f"in {DOMAIN_FILE} but ({' '.join(twin)}) in {CLASSICAL_FILE}; "
                              "the twin's parameters must be the same, in the same order")
        if not _is_subtype(types, durative[0], "agent"):
            raise DomainError(f"{directory / DOMAIN_FILE}: action {action.name}'s first "
                              f"parameter is a {durative[0]}; it must be the acting agent")
    return Domain(
        name=name,
        classical_name=str(classical.name),
        directory=directory,
        types=types,
        predicates={str(p.name): len(p.terms) for p in classical.predicates},
        actions=schemas,
        cost_location=cost_location,
        signatures={str(p.name): tuple(frozenset(map(str, t.type_tags)) for t in p.terms)
                    for p in classical.predicates},
        durative_text=durative_text,
        classical_text=classical_text,
    )


def _read(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError as e:
        raise DomainError(f"{path}: byte {e.start + 1} is not UTF-8 text; save it as UTF-8"
                          ) from None
    except OSError as e:
        raise DomainError(f"{path}: cannot read: {e.strerror}") from None


def _is_subtype(types: Mapping[str, str], kind: str, ancestor: str) -> bool:
    while kind != ancestor:
        if kind not in types:
            return False
        kind = types[kind]
    return True


def _cost_location(action: Any, path: Path) -> int:
    """Which parameter of a twin action names the location in its ``(cost-A ?a ?l)``."""
    effects = getattr(action.effect, "operands", [action.effect])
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
                      "?location) to total-cost, ?agent its first parameter; see the README")


def check_scenario(scenario: Scenario, domain: Domain) -> None:
    """Check the scenario's types and facts against the domain's vocabulary."""
    where = scenario.path
    kinds = {a.name: a.kind.value for a in scenario.agents}
    kinds |= {loc: "location" for loc in scenario.locations}
    kinds |= {o.name: o.type for o in scenario.objects}
    for i, thing in enumerate(scenario.objects):
        if thing.type not in domain.types:
            raise InputError(f"{where}: objects[{i}].type: {thing.type!r} is not a type of "
                             f"domain {domain.name}; its types: {', '.join(sorted(domain.types))}")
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
                        not any(_is_subtype(domain.types, kind, t) for t in allowed):
                    raise InputError(f"{where}: {section}[{i}]: ({' '.join(fact)}): argument "
                                     f"{n} of {fact[0]} must be a {' or '.join(sorted(allowed))}"
                                     f"; {arg} is a {kind}")
