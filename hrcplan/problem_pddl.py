"""A PDDL problem's text, read with the durative domain's reader (hrcplan.durative):
its objects, its initial facts and numbers, its goal and its metric.

hrcplan writes problems (hrcplan.render) and reads them back only to import one
brought from elsewhere (hrcplan.importer) and to compare a rendered problem with
its original. What a problem may hold beyond facts, numbers, a goal and a metric
(timed initial literals, say) is kept as written, for the importer to report.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from hrcplan.durative import SExpr, at, conjuncts, number, read_expressions, show, typed_list
from hrcplan.errors import DomainError, InputError
from hrcplan.reading import Atom

_SECTIONS = ("problem", ":domain", ":requirements", ":objects", ":init", ":goal", ":metric")


@dataclass(frozen=True)
class ProblemSource:
    """A problem's parts (names lowercased). ``numbers`` are the initial values of
    functions, ``(= (F ARGS) VALUE)``, as (F, ARGS...) and VALUE; ``goal`` the goal's
    conjuncts as written; ``unread``: initial parts that are neither a fact nor a
    number, as written."""

    name: str
    domain: str
    objects: tuple[tuple[str, str], ...]
    facts: frozenset[Atom]
    numbers: tuple[tuple[Atom, float], ...]
    goal: tuple[SExpr, ...]
    metric: SExpr | None
    unread: tuple[str, ...] = ()


def read_problem(text: str, path: Path) -> ProblemSource:
    """The problem's parts; an InputError, with the line and column, for a text that is
    not one ``(define (problem NAME) (:domain D) ...)`` of known sections."""
    try:
        top = read_expressions(text, path)
    except DomainError as e:  # the reader's errors are a domain's: here, an input file's
        raise InputError(str(e)) from None
    if len(top) != 1 or not isinstance(top[0], list) or not top[0] or top[0][0] != "define":
        raise InputError(f"{path}: expected one (define (problem NAME) ...)")
    parts: dict[str, list[SExpr]] = {}
    for part in top[0][1:]:
        if not isinstance(part, list) or not part or part[0] not in _SECTIONS:
            raise InputError(str(at(path, part if isinstance(part, list) else top[0],
                                    f"unexpected {show(part)[:40]!r} in the problem; expected "
                                    f"({') ('.join(_SECTIONS)} ...)")))
        if str(part[0]) in parts:
            raise InputError(str(at(path, part, f"a second ({part[0]} ...); give each once")))
        parts[str(part[0])] = part
    for needed in ("problem", ":domain", ":objects", ":init", ":goal"):
        if needed not in parts:
            raise InputError(f"{path}: the problem has no ({needed} ...)")
    facts: set[Atom] = set()
    numbers: list[tuple[Atom, float]] = []
    unread: list[str] = []
    for item in parts[":init"][1:]:
        value = number(item[2]) if isinstance(item, list) and len(item) == 3 else None
        if isinstance(item, list) and item and item[0] == "=" and isinstance(item[1], list) \
                and all(isinstance(e, str) for e in item[1]) and value is not None:
            numbers.append((tuple(map(str, item[1])), value))
        elif isinstance(item, list) and item and all(isinstance(e, str) for e in item) \
                and item[0] not in ("=", "not"):
            facts.add(tuple(map(str, item)))
        else:
            unread.append(show(item))
    metric = parts.get(":metric")
    return ProblemSource(
        name=_word(parts["problem"], path), domain=_word(parts[":domain"], path),
        objects=tuple(typed_list(parts[":objects"][1:])), facts=frozenset(facts),
        numbers=tuple(numbers), goal=tuple(conjuncts(parts[":goal"][1])
                                           if len(parts[":goal"]) == 2 else ()),
        metric=metric[1:] if metric else None, unread=tuple(unread))


def _word(part: list[SExpr], path: Path) -> str:
    if len(part) != 2 or not isinstance(part[1], str):
        raise InputError(str(at(path, part, f"expected ({part[0]} NAME)")))
    return part[1]
