"""Roles: which of a domain's own names mean what hrcplan needs to know.

hrcplan touches the world through roles, never through one domain's names:
the ``location`` type (the type of capacity's second argument), the
predicate saying where an agent is (``agent_at``) and where an object is
(``object_at``), what an agent holds (``holds``) and whether its hands are
free (``hands_free``). Each role is inferred from the predicates' signatures
where exactly one predicate fits it, and otherwise read from ``roles:`` in a
``domain.yaml`` beside ``domain.pddl``. ``object_at``, ``holds`` and
``hands_free`` may be absent: inferred so when no predicate fits, or declared
so with ``null``. Without ``holds`` agents have nothing to put down; without
``object_at`` a scenario's objects start at no location.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from hrcplan.durative import is_a
from hrcplan.errors import DomainError, InputError
from hrcplan.reading import parse_document

if TYPE_CHECKING:
    from hrcplan.durative import ActionSchema

ROLES_FILE = "domain.yaml"
ROLE_NAMES = ("location", "agent_at", "object_at", "holds", "hands_free")
MAX_ROLES_CHARS = 64 * 1024
"""A domain.yaml's largest size: its roles, with comments, are a few lines."""
OPTIONAL = ("object_at", "holds", "hands_free")
"""The roles a domain may lack (declared ``null``, or inferred absent when nothing fits)."""
MEANING = {
    "agent_at": "where an agent is, (P ?agent ?location)",
    "object_at": "where an object is, (P ?object ?location)",
    "holds": "what an agent holds, (P ?agent ?object)",
    "hands_free": "that an agent's hands are free, (P ?agent)",
}


@dataclass(frozen=True)
class Roles:
    """What a domain's names mean: a type and predicates (None: the domain has none)."""

    location: str
    agent_at: str
    object_at: str | None
    holds: str | None = None
    hands_free: str | None = None


@dataclass(frozen=True)
class RoleReading:
    """The roles read for a domain: each one's name (None: absent), how it was found
    (``declared``, ``inferred``, ``declared absent``, ``absent: no predicate fits``),
    and every problem with them (the domain loads only without one)."""

    chosen: Mapping[str, str | None]
    how: Mapping[str, str]
    problems: tuple[DomainError, ...]

    @property
    def roles(self) -> Roles:
        return Roles(location=str(self.chosen["location"]), agent_at=str(self.chosen["agent_at"]),
                     object_at=self.chosen["object_at"], holds=self.chosen["holds"],
                     hands_free=self.chosen["hands_free"])


def declared_roles(directory: Path, text: str) -> dict[str, str | None]:
    """The ``roles:`` of a domain's domain.yaml (its ``text``; empty: none declared);
    a role declared ``null`` is None."""
    from hrcplan.roles_file import RolesFile  # pydantic: only when a domain is parsed

    if len(text) > MAX_ROLES_CHARS:  # YAML reads some 100 kB a second, in 250x the memory
        raise DomainError(f"{directory / ROLES_FILE}: larger than {MAX_ROLES_CHARS // 1024} "
                          "KiB; a domain.yaml holds its roles (five names at most): is this "
                          "the right file?")
    try:
        doc = parse_document(text, directory / ROLES_FILE)
        if doc.data is None:
            return {}
        return dict(doc.validate(RolesFile, context={"roles": ROLE_NAMES}).roles or {})
    except InputError as e:  # a domain's file: a domain error
        raise DomainError(str(e)) from None


def _fits(types: Mapping[str, str], agent_type: str,
          location_type: str) -> dict[str, Callable[[tuple[str, ...]], bool]]:
    """Per predicate role, whether a signature fits it."""

    def sub(kind: str, ancestor: str) -> bool:
        return ancestor == "object" or is_a(types, kind, ancestor)  # every type is an object

    agents = [t for t in types if sub(t, agent_type)] or [agent_type]
    things = [t for t in types if not sub(t, agent_type) and not sub(t, location_type)
              and not sub(location_type, t)]

    def holds_agent(kind: str) -> bool:
        return any(sub(a, kind) for a in agents)

    def holds_thing(kind: str) -> bool:
        return any(sub(t, kind) for t in things)

    return {
        "agent_at": lambda s: len(s) == 2 and holds_agent(s[0]) and sub(location_type, s[1]),
        "object_at": lambda s: len(s) == 2 and holds_thing(s[0]) and sub(location_type, s[1]),
        "holds": lambda s: len(s) == 2 and holds_agent(s[0]) and holds_thing(s[1])
        and not sub(location_type, s[1]),
        "hands_free": lambda s: len(s) == 1 and holds_agent(s[0]),
    }


def read_roles(predicates: Mapping[str, tuple[str, ...]], types: Mapping[str, str],
               agent_type: str, location_type: str, declared: Mapping[str, str | None],
               path: Path, actions: Mapping[str, ActionSchema]) -> RoleReading:
    """Every role as declared or inferred, with every problem found (see RoleReading)."""
    file = path.parent / ROLES_FILE
    problems: list[DomainError] = []
    if (given := declared.get("location", location_type)) != location_type:
        problems.append(DomainError(
            f"{file}: roles.location: {'null' if given is None else repr(given)}, but "
            f"(capacity ?a ?l) takes a {location_type} as ?l; the location type is capacity's"))
    chosen: dict[str, str | None] = {"location": location_type}
    how = {"location": "capacity's location type"}
    fits = _fits(types, agent_type, location_type)
    for role, fit in fits.items():
        chosen[role] = None
        if role in declared:
            name = declared[role]
            how[role] = "declared" if name is not None else "declared absent"
            if name is None and role not in OPTIONAL:
                problems.append(DomainError(
                    f"{file}: roles.{role}: null, but every domain says {MEANING[role]}; "
                    "name its predicate"))
            elif name is not None and (name not in predicates or not fit(predicates[name])):
                problems.append(DomainError(f"{file}: roles.{role}: {name!r} is not a "
                                            f"predicate saying {MEANING[role]}"))
            else:
                chosen[role] = name
            continue
        candidates = sorted(p for p, s in predicates.items() if fit(s))
        how[role] = "inferred"
        if len(candidates) == 1:
            chosen[role] = candidates[0]
        elif not candidates and role in OPTIONAL:
            how[role] = "absent: no predicate fits"
        else:
            found = f"{', '.join(candidates)} all fit" if candidates else "no predicate fits"
            how[role] = f"not inferred: {found}"
            absent = f", or {{{role}: null}} if none of them means it" \
                if candidates and role in OPTIONAL else ""
            problems.append(DomainError(
                f"{path}: which predicate says {MEANING[role]}? {found}; declare it in "
                f"{ROLES_FILE} beside {path.name}: roles: {{{role}: NAME}}{absent}"))
    problems += _needed(chosen, how, fits, predicates, actions, file)
    return RoleReading(chosen, how, tuple(problems))


def _needed(chosen: Mapping[str, str | None], how: Mapping[str, str],
            fits: Mapping[str, Callable[[tuple[str, ...]], bool]],
            predicates: Mapping[str, tuple[str, ...]], actions: Mapping[str, ActionSchema],
            file: Path) -> list[DomainError]:
    """A role that is absent but that an action needs: what an agent picks up needs
    ``holds`` (to be put down again), what it holds needs ``object_at`` (to be put
    somewhere), and free hands taken by picking up need ``hands_free`` (given back)."""
    object_at, holds, hands_free = (chosen[r] for r in ("object_at", "holds", "hands_free"))
    problems = []
    if holds is not None and object_at is None:
        problems.append(DomainError(
            f"{file}: roles.object_at is absent ({how['object_at']}), but {holds} says what "
            "an agent holds (roles.holds), and what it puts down is then at a location; "
            "declare roles.object_at, or roles.holds: null"))
    for name, action in actions.items():
        added = {a for atoms in action.add.values() for a in atoms}
        deleted = {a for atoms in action.delete.values() for a in atoms}
        agent = action.parameters[0][0] if action.parameters else ""
        gives = [a for a in added if len(a) == 3 and a[1] == agent and a[0] in predicates
                 and fits["holds"](predicates[a[0]])]
        if holds is None and object_at is not None and how["holds"] == "declared absent":
            taken = [(g, d) for g in gives for d in deleted
                     if d[0] == object_at and len(d) == 3 and d[1] == g[2]]
            if taken:
                (given, off) = taken[0]
                problems.append(DomainError(
                    f"{file}: roles.holds: null, but action {name} moves {given[2]} from "
                    f"({' '.join(off)}) to ({' '.join(given)}), so its agent holds it; "
                    f"declare roles.holds: {given[0]}"))
        if hands_free is None and how["hands_free"] == "declared absent" and holds is not None:
            busy = [d for d in deleted if len(d) == 2 and d[1] == agent and d not in added
                    and d[0] in predicates and fits["hands_free"](predicates[d[0]])]
            if busy and any(g[0] == holds for g in gives):
                problems.append(DomainError(
                    f"{file}: roles.hands_free: null, but action {name} takes "
                    f"({' '.join(busy[0])}) away as its agent comes to hold something, and "
                    "putting it down must give that back; declare roles.hands_free: "
                    f"{busy[0][0]}"))
    return problems
