"""The durative domain's text, read: its s-expressions, its declarations, and each
action's conditions and effects split by time point.

One small reader serves all of hrcplan's reading of ``domain.pddl``: the action
semantics the simulator and the scheduler apply (this module) and the cost terms
and the classical twin (hrcplan.twin). It reads what the agent-state convention
uses: literals and their negations, in conjunctions, at start, over all and at
end; numeric comparisons and numeric effects are the planner's (and the cost
terms' and state effects' in hrcplan.twin), so the action semantics leave them
out. A construct the semantics would misread (``or``, ``forall``, ``when``, ...)
is a DomainError that names the line and column, as is a misplaced parenthesis;
VAL checks every plan against the whole file.

The ``pddl`` package rejects durative actions, and pddlpy, which reads them,
is driven only through its private ANTLR classes and takes many times longer
(bench/readers.py measures both on every shipped domain, and checks that they
ground every action of every shipped scenario the same).
"""

from __future__ import annotations

import re
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Union

from hrcplan.errors import DomainError
from hrcplan.reading import MAX_VALUE

if TYPE_CHECKING:
    from hrcplan.reading import Atom

SExpr = Union[str, list["SExpr"]]  # noqa: UP007 (a recursive alias needs the string)
CONDITION_POINTS = ("start", "over", "end")
EFFECT_POINTS = ("start", "end")
_TOKEN = re.compile(r"\(|\)|[^\s()]+")
_NUMBER = re.compile(r"-?[0-9]+(\.[0-9]+)?")
"""A number as PDDL writes it: Kairos reads no ``7.``, and planners no exponent, ``+``,
``_``, ``nan`` or ``inf``."""
_NUMBER_LIKE = re.compile(r"[-+]?\.?[0-9]")
"""What begins like a number (a PDDL name begins with a letter)."""
NUMBERS = f"a number like 50 or 2.5, at most {MAX_VALUE:g}"
_SECTIONS = ("domain", ":requirements", ":types", ":constants", ":predicates", ":functions",
             ":durative-action", ":action")
_KEYS = {":durative-action": (":parameters", ":duration", ":condition", ":effect"),
         ":action": (":parameters", ":precondition", ":effect")}
_TIMED = {("at", "start"): "start", ("over", "all"): "over", ("at", "end"): "end"}
_COMPARISONS = ("<", ">", "<=", ">=", "=")
_NUMERIC_EFFECTS = ("assign", "increase", "decrease", "scale-up", "scale-down")
MAX_DEPTH = 64
"""Deepest nesting of parentheses read: what reads the lists recurses (this module, the
twin's rewrites, the ``pddl`` package), and a domain needs a dozen levels at most."""


class Located(list[SExpr]):
    """A parenthesised list of a PDDL text, with where its ``(`` stands."""

    def __init__(self, line: int, column: int) -> None:
        super().__init__()
        self.line = line
        self.column = column


def at(path: Path, expr: SExpr, message: str) -> DomainError:
    """A DomainError about ``expr``, naming its line and column when they are known."""
    where = f" line {expr.line}, column {expr.column}:" if isinstance(expr, Located) else ""
    return DomainError(f"{path}:{where} {message}")


def _read(text: str, path: Path) -> tuple[list[SExpr], list[Located]]:
    """Every top-level s-expression (names lowercased, comments dropped), and the lists
    left open at the end of the text (closed there, so that their contents can say
    where a parenthesis went astray)."""
    stack: list[list[SExpr]] = [[]]
    opened: list[Located] = []
    # Lines end at "\n" alone, as in an editor and in the planners' readers (splitlines
    # would end them at a form feed too, and miscount every line after one).
    for number, line in enumerate(text.split("\n"), 1):
        for token in _TOKEN.finditer(line.split(";", 1)[0]):
            if token[0] == "(":
                if len(opened) == MAX_DEPTH:
                    raise DomainError(f"{path}: line {number}, column {token.start() + 1}: "
                                      f"parentheses nested more than {MAX_DEPTH} deep; "
                                      "write the expression flatter")
                opened.append(Located(number, token.start() + 1))
                stack.append(opened[-1])
            elif token[0] == ")":
                if len(stack) == 1:
                    raise DomainError(f"{path}: line {number}, column {token.start() + 1}: "
                                      "a ')' closes nothing; check the parentheses")
                done = stack.pop()
                opened.pop()
                stack[-1].append(done)
            else:
                stack[-1].append(token[0].lower())
    while len(stack) > 1:
        done = stack.pop()
        stack[-1].append(done)
    return stack[0], opened


def read_expressions(text: str, path: Path) -> list[SExpr]:
    """Every top-level s-expression of a PDDL text (names lowercased, comments dropped);
    a DomainError, with the line and column, for a parenthesis astray."""
    top, opened = _read(text, path)
    if opened:
        raise at(path, opened[0], "this '(' is never closed; check the parentheses")
    return top


def number(expr: SExpr | None) -> float | None:
    """The number ``expr`` is, if it is one PDDL and the planners read (at most MAX_VALUE
    in size, as for every number hrcplan gives a planner); None otherwise."""
    if not isinstance(expr, str) or not _NUMBER.fullmatch(expr) or len(expr) > 40:
        return None
    value = float(expr)
    return value if abs(value) <= MAX_VALUE else None


def show(expr: SExpr) -> str:
    """The s-expression as PDDL text."""
    return expr if isinstance(expr, str) else f"({' '.join(show(e) for e in expr)})"


@dataclass(frozen=True)
class DurativeSource:
    """The durative domain's parts, as written (names lowercased)."""

    name: str
    requirements: tuple[str, ...]
    blocks: tuple[SExpr, ...]  # :types, :constants, :predicates, as written
    functions: SExpr
    actions: tuple[list[SExpr], ...]


def read_durative(text: str, path: Path) -> DurativeSource:
    """The domain's parts; a DomainError, with the line and column, for a text that is
    not one ``(define (domain NAME) ...)`` of known sections and well-formed actions."""
    top, opened = _read(text, path)
    if len(top) != 1 or not isinstance(top[0], list) or not top[0] or top[0][0] != "define":
        raise DomainError(f"{path}: expected one (define (domain NAME) ...)")
    name, blocks, functions = "", [], []
    actions: list[list[SExpr]] = []
    requirements: tuple[str, ...] = ()
    for part in top[0][1:]:
        if not isinstance(part, list) or not part or part[0] not in _SECTIONS:
            raise at(path, part if isinstance(part, list) else top[0],
                     f"unexpected {_brief(part)} in the domain; expected one of "
                     f"({') ('.join(_SECTIONS)} ...); check the parentheses and keywords there")
        head = part[0]
        _check_declaration(part, path)
        if head == "domain":
            name = str(part[1])
        elif head == ":requirements":
            requirements = tuple(str(r) for r in part[1:])
        elif head in (":types", ":constants", ":predicates"):
            blocks.append(part)
        elif head == ":functions":
            functions = part
        elif head in _KEYS:
            _check_action(part, path)
            if any(a[1] == part[1] for a in actions):
                raise at(path, part, f"a second action named {part[1]}; name each once")
            actions.append(part)
    if opened:
        raise at(path, opened[0], "this '(' is never closed; check the parentheses")
    if not name:
        raise at(path, top[0], "the domain has no name: begin it with (define (domain NAME)")
    source = DurativeSource(name, requirements, tuple(blocks), functions, tuple(actions))
    _check_types(source, path)
    return source


def _check_declaration(part: list[SExpr], path: Path) -> None:
    """``(domain NAME)``, ``(:requirements :R ...)``, and each entry of ``:predicates``
    and ``:functions`` a ``(NAME ?x ...)``, as the classical twin copies them."""
    head = part[0]
    if head == "domain" and (len(part) != 2 or not _is_name(part[1])):
        raise at(path, part, "expected (domain NAME), NAME a word")
    if head == ":requirements" and not all(isinstance(r, str) and r.startswith(":")
                                           for r in part[1:]):
        raise at(path, part, "expected (:requirements :strips :typing ...), each a keyword")
    if head in (":types", ":constants") and any(
            isinstance(item, list) and part[i - 1] != "-" for i, item in enumerate(part)):
        raise at(path, part, f"({head} ...) lists names, each group followed by - TYPE")
    if head in (":types", ":constants"):
        _check_one_type(part[1:], path, f"({head} ...)")
    if head in (":predicates", ":functions"):
        for entry in part[1:]:
            if not (isinstance(entry, list) and entry and _is_name(entry[0])) and \
                    not (head == ":functions" and entry in ("-", "number")):
                raise at(path, entry if isinstance(entry, list) else part,
                         f"{_brief(entry)} in {head}: expected (NAME ?x - TYPE ...)")
            if isinstance(entry, list):
                _check_one_type(entry[1:], path, f"{_brief(entry[0])} in {head}")


def _check_one_type(items: Sequence[SExpr], path: Path, where: str) -> None:
    """One type per name: everything that reads types (the fact checks, the roles, the
    classical twin's parameters) takes a type as one name, and ``(either A B)`` would be
    read as ``object``, any object at all."""
    for i, item in enumerate(items):
        if isinstance(item, list) and i > 0 and items[i - 1] == "-":
            raise at(path, item, f"{where}: the type {_brief(item)}: hrcplan reads one type "
                     "per name, not (either ...); declare a type with these below it "
                     "(A B - COMMON in :types) and use that")


def _is_name(expr: SExpr) -> bool:
    return isinstance(expr, str) and not expr.startswith(("?", ":", "-")) and expr != ""


def _check_types(source: DurativeSource, path: Path) -> None:
    """No type is its own ancestor: what walks up the hierarchy would never end."""
    types = types_of(source)
    for kind in types:
        seen = [kind]
        while (kind := types.get(kind, "object")) != "object":
            if kind in seen:
                block = next(b for b in source.blocks if isinstance(b, list) and
                             b[0] == ":types")
                raise at(path, block, f"the types {' - '.join([*seen, kind])} go round in a "
                         "circle; give each type a parent above it")
            seen.append(kind)


def _brief(expr: SExpr) -> str:
    text = show(expr)
    return repr(text if len(text) <= 40 else text[:37] + "...")


def _check_action(action: list[SExpr], path: Path) -> None:
    """An action is ``(:durative-action NAME :key value ...)`` with its section's keys."""
    keys = _KEYS[str(action[0])]
    if len(action) < 2 or not isinstance(action[1], str):
        raise at(path, action, f"{action[0]} needs a name")
    for i in range(2, len(action), 2):
        key = action[i]
        if key not in keys or i + 1 == len(action):
            raise at(path, key if isinstance(key, list) else action,
                     f"action {action[1]}: unexpected {_brief(key)}; expected "
                     f"{' '.join(keys)}, each followed by its value; check the parentheses "
                     "and keywords there")
    missing = [k for k in keys[:2] if k not in action[2::2]]
    if missing:
        raise at(path, action, f"action {action[1]} has no {missing[0]}")
    params = keyword(action, ":parameters")
    if isinstance(params, list):
        _check_one_type(params, path, f"action {action[1]}'s parameters")


def number_problems(source: DurativeSource, path: Path) -> list[DomainError]:
    """Per action, the first word that begins like a number but is not one that planners
    read: Python reads ``.5``, ``1e3``, ``+2`` and ``1_0``, the planners do not, each
    failing its own way, about a temporary copy of the file. (Durations, cost terms and
    state effects are checked first, with their own messages.)"""
    problems = []
    for action in source.actions:
        try:
            _check_numbers(str(action[1]), action, action, path)
        except DomainError as e:
            problems.append(e)
    return problems


def _check_numbers(action: str, expr: SExpr, within: SExpr, path: Path) -> None:
    if isinstance(expr, str):
        if _NUMBER_LIKE.match(expr) and not _NUMBER.fullmatch(expr):
            raise at(path, within, f"action {action}: {_brief(expr)} is not a number that "
                     "planners read; write digits with an optional decimal part, like 50 "
                     "or 2.5 (no exponent, no '+', no '_', no point without digits after it)")
        if _NUMBER.fullmatch(expr) and number(expr) is None:  # LPG crashes on long numbers
            raise at(path, within, f"action {action}: {_brief(expr)} is larger than {MAX_VALUE:g} "
                     "in size, or longer than 40 characters; planners read numbers of bounded "
                     "size")
        return
    for part in expr:
        _check_numbers(action, part, part if isinstance(part, Located) else within, path)


def keyword(action: Sequence[SExpr], key: str) -> SExpr | None:
    """The value of ``key`` in an action (``:parameters``, ``:effect``, ...), if given."""
    for i in range(2, len(action) - 1, 2):
        if action[i] == key:
            return action[i + 1]
    return None


def typed_list(items: SExpr | None) -> list[tuple[str, str]]:
    """A PDDL typed list, ``?a - agent ?from ?to - location``, as [(?a, agent), (?from,
    location), (?to, location)]; names without a type are of type ``object``."""
    names: list[str] = []
    typed: list[tuple[str, str]] = []
    items = items if isinstance(items, list) else []
    i = 0
    while i < len(items):
        item = items[i]
        if item == "-" and i + 1 < len(items):
            kind = items[i + 1]
            typed += [(n, kind if isinstance(kind, str) else "object") for n in names]
            names, i = [], i + 2
            continue
        names.append(str(item))
        i += 1
    return typed + [(n, "object") for n in names]


def parameters(action: Sequence[SExpr]) -> list[tuple[str, str]]:
    return typed_list(keyword(action, ":parameters"))


def conjuncts(expr: SExpr | None) -> list[SExpr]:
    """The parts of a conjunction (nested ones flattened); [] for none or ``()``."""
    if expr is None or expr == []:
        return []
    if isinstance(expr, list) and expr and expr[0] == "and":
        return [c for part in expr[1:] for c in conjuncts(part)]
    return [expr]


def untimed(expr: SExpr) -> SExpr:
    """``(at start X)``, ``(over all X)``, ``(at end X)`` -> X."""
    return timed(expr)[1]


def timed(expr: SExpr) -> tuple[str | None, SExpr]:
    """The time point of ``(at start X)``, ``(over all X)``, ``(at end X)``, and X."""
    if isinstance(expr, list) and len(expr) == 3 and isinstance(expr[0], str) and \
            isinstance(expr[1], str) and (expr[0], expr[1]) in _TIMED:
        return _TIMED[expr[0], expr[1]], expr[2]
    return None, expr


def is_a(types: Mapping[str, str], kind: str, ancestor: str) -> bool:
    """Whether type ``kind`` is ``ancestor`` or below it (``types``: each declared type's
    parent, as types_of gives them; a type not declared has no parent; no type is its own
    ancestor, checked at reading)."""
    while kind != ancestor:
        if kind not in types:
            return False
        kind = types[kind]
    return True


def types_of(source: DurativeSource) -> dict[str, str]:
    """Every declared type and its parent (``object`` for the roots)."""
    types: dict[str, str] = {}
    for block in source.blocks:
        if isinstance(block, list) and block[0] == ":types":
            types.update(typed_list(block[1:]))
    for parent in set(types.values()) - set(types) - {"object"}:
        types[parent] = "object"  # a parent named only after a '-' is a root type
    return types


def signatures_of(source: DurativeSource, block_name: str) -> dict[str, tuple[str, ...]]:
    """Each predicate's (``:predicates``) or function's (``:functions``) argument types."""
    blocks = [source.functions] if block_name == ":functions" else \
        [b for b in source.blocks if isinstance(b, list) and b[0] == block_name]
    return {str(entry[0]): tuple(t for _, t in typed_list(entry[1:]))
            for block in blocks if isinstance(block, list)
            for entry in block[1:] if isinstance(entry, list) and entry}


# -- the action semantics ----------------------------------------------------------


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


def action_schemas(source: DurativeSource, path: Path) -> dict[str, ActionSchema]:
    """Each action's parameters, duration, and literals by time point (see the module's
    docstring for what is left out and what is an error)."""
    schemas = {}
    for action in source.actions:
        name = str(action[1])
        durative = action[0] == ":durative-action"
        condition = keyword(action, ":condition" if durative else ":precondition")
        cond_pos, cond_neg = _literals(name, condition, None if durative else "start",
                                       CONDITION_POINTS, path)
        add, delete = _literals(name, keyword(action, ":effect"), None if durative else "end",
                                EFFECT_POINTS, path)
        schemas[name] = ActionSchema(
            name=name, parameters=tuple(parameters(action)),
            duration=_duration(action, path) if durative else 0.0,
            cond_pos=cond_pos, cond_neg=cond_neg, add=add, delete=delete)
    return schemas


def _duration(action: list[SExpr], path: Path) -> float:
    value = keyword(action, ":duration")
    if isinstance(value, list) and len(value) == 3 and value[:2] == ["=", "?duration"]:
        duration = number(value[2])
        if duration is not None and duration >= 0:
            return duration
    raise at(path, value if value is not None else action,
             f"action {action[1]}: its duration must be (= ?duration NUMBER), NUMBER not "
             f"negative, {NUMBERS}; the simulator runs each action for a fixed time")


Parts = dict[str, frozenset["Atom"]]


def _literals(action: str, expr: SExpr | None, point: str | None, points: tuple[str, ...],
              path: Path) -> tuple[Parts, Parts]:
    """The positive and the negative literals of a condition or an effect, by time point.
    A durative action's parts are timed (``point`` None); an instantaneous action's are
    all at ``point`` (its precondition at start, its effects at end)."""
    positive: dict[str, set[Atom]] = {when: set() for when in points}
    negative: dict[str, set[Atom]] = {when: set() for when in points}
    for part in conjuncts(expr):
        when, body = timed(part) if point is None else (point, part)
        if when not in points:
            raise at(path, part, f"action {action}: {_brief(part)} needs a time point: "
                     f"{', '.join(f'at {p}' if p != 'over' else 'over all' for p in points)}")
        for literal, negated in _each_literal(action, body, path):
            (negative if negated else positive)[when].add(tuple(map(str, literal)))
    return ({when: frozenset(atoms) for when, atoms in positive.items()},
            {when: frozenset(atoms) for when, atoms in negative.items()})


def _each_literal(action: str, expr: SExpr, path: Path) -> Iterator[tuple[list[SExpr], bool]]:
    """The literals of one timed part, each with whether it is negated; numeric
    comparisons and effects are left out."""
    for part in conjuncts(expr):
        head = part[0] if isinstance(part, list) and part else None
        inner = part[1] if isinstance(part, list) and len(part) == 2 else None
        if head in _COMPARISONS or head in _NUMERIC_EFFECTS:
            continue
        if head == "not" and _is_atom(inner) and isinstance(inner, list):
            yield inner, True
        elif _is_atom(part) and isinstance(part, list):
            yield part, False
        else:
            raise at(path, part, f"action {action}: {_brief(part)} is not a literal; hrcplan "
                     "reads conjunctions of literals, (P ...) and (not (P ...)), at start, "
                     "over all and at end")


def literal_problems(source: DurativeSource, path: Path) -> list[DomainError]:
    """Each literal of an action that does not name a declared predicate, with its number
    of arguments, and only the action's parameters as variables: planners report such a
    slip each their own way (Kairos as "unsolvable"), and about a temporary copy."""
    predicates = signatures_of(source, ":predicates")
    problems = []
    for action in source.actions:
        name, variables = str(action[1]), {v for v, _ in parameters(action)}
        parts = [p for key in (":condition", ":precondition", ":effect")
                 for p in conjuncts(keyword(action, key))]
        for literal, _ in (each for part in parts
                           for each in _each_literal(name, timed(part)[1], path)):
            head = str(literal[0])
            if head == "=":  # (not (= ?a ?b)): equality, PDDL's own
                continue
            if head not in predicates:
                problems.append(at(path, literal, f"action {name}: {head} is not declared "
                                   "in :predicates; declare it, or check its spelling"))
            elif len(literal) - 1 != len(predicates[head]):
                problems.append(at(path, literal, f"action {name}: {head} takes "
                                   f"{len(predicates[head])} argument(s), here "
                                   f"{len(literal) - 1}"))
            problems += [at(path, literal, f"action {name}: {arg} is not a parameter of "
                            f"{name}") for arg in literal[1:]
                         if str(arg).startswith("?") and arg not in variables]
    return problems


def first_problem(problems: Sequence[DomainError], directory: Path) -> DomainError:
    """The error a domain's load ends with: its first problem, saying how many more
    there are and where all of them are listed."""
    if len(problems) == 1:
        return problems[0]
    more = len(problems) - 1
    return DomainError(f"{problems[0]} ({more} more problem{'s' if more > 1 else ''}: "
                       f"hrcplan check {directory} lists them all)")


def _is_atom(expr: SExpr | None) -> bool:
    return isinstance(expr, list) and bool(expr) and all(isinstance(e, str) for e in expr) \
        and expr[0] not in ("and", "not", "or", "imply", "exists", "forall", "when")
