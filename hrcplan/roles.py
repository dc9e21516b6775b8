"""Roles: which of a domain's own names mean what hrcplan needs to know.

hrcplan touches the world through roles, never through one domain's names:
the ``location`` type (the type of capacity's second argument), the
predicate saying where an agent is (``agent_at``) and where an object is
(``object_at``), what an agent holds (``holds``) and whether its hands are
free (``hands_free``). Each role is inferred from the predicates' signatures
where exactly one predicate fits it, and otherwise read from ``roles:`` in a
``domain.yaml`` beside ``domain.pddl``. ``holds`` and ``hands_free`` may be
absent (then agents have nothing to put down).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

from hrcplan.errors import DomainError, InputError
from hrcplan.reading import parse_document

ROLES_FILE = "domain.yaml"
ROLE_NAMES = ("location", "agent_at", "object_at", "holds", "hands_free")
OPTIONAL = ("holds", "hands_free")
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
    object_at: str
    holds: str | None = None
    hands_free: str | None = None


def declared_roles(directory: Path, text: str) -> dict[str, str]:
    """The ``roles:`` of a domain's domain.yaml (its ``text``; empty: none declared)."""
    from hrcplan.roles_file import RolesFile  # pydantic: only when a domain is parsed

    try:
        doc = parse_document(text, directory / ROLES_FILE)
        if doc.data is None:
            return {}
        return dict(doc.validate(RolesFile, context={"roles": ROLE_NAMES}).roles or {})
    except InputError as e:  # a domain's file: a domain error
        raise DomainError(str(e)) from None


def infer_roles(predicates: Mapping[str, tuple[str, ...]], types: Mapping[str, str],
                agent_type: str, location_type: str, declared: Mapping[str, str],
                path: Path) -> Roles:
    """Each role: the declared name, checked, or the one predicate whose signature fits."""

    def sub(kind: str, ancestor: str) -> bool:
        while kind != ancestor:
            if kind not in types:
                return ancestor == "object"
            kind = types[kind]
        return True

    agents = [t for t in types if sub(t, agent_type)] or [agent_type]
    things = [t for t in types if not sub(t, agent_type) and not sub(t, location_type)
              and not sub(location_type, t)]

    def holds_agent(kind: str) -> bool:
        return any(sub(a, kind) for a in agents)

    def holds_thing(kind: str) -> bool:
        return any(sub(t, kind) for t in things)

    fits: dict[str, Callable[[tuple[str, ...]], bool]] = {
        "agent_at": lambda s: len(s) == 2 and holds_agent(s[0]) and sub(location_type, s[1]),
        "object_at": lambda s: len(s) == 2 and holds_thing(s[0]) and sub(location_type, s[1]),
        "holds": lambda s: len(s) == 2 and holds_agent(s[0]) and holds_thing(s[1])
        and not sub(location_type, s[1]),
        "hands_free": lambda s: len(s) == 1 and holds_agent(s[0]),
    }
    if declared.get("location", location_type) != location_type:
        raise DomainError(f"{path.parent / ROLES_FILE}: roles.location: "
                          f"{declared['location']!r}, but (capacity ?a ?l) takes a "
                          f"{location_type} as ?l; the location type is capacity's")
    chosen: dict[str, str | None] = {}
    for role, fit in fits.items():
        if role in declared:
            name = declared[role]
            if name not in predicates or not fit(predicates[name]):
                raise DomainError(f"{path.parent / ROLES_FILE}: roles.{role}: {name!r} is not "
                                  f"a predicate saying {MEANING[role]}")
            chosen[role] = name
            continue
        candidates = sorted(p for p, s in predicates.items() if fit(s))
        if len(candidates) == 1:
            chosen[role] = candidates[0]
        elif not candidates and role in OPTIONAL:
            chosen[role] = None
        else:
            found = f"{', '.join(candidates)} all fit" if candidates else "no predicate fits"
            raise DomainError(f"{path}: which predicate says {MEANING[role]}? {found}; "
                              f"declare it in {ROLES_FILE} beside {path.name}: "
                              f"roles: {{{role}: NAME}}")
    return Roles(location=location_type, agent_at=str(chosen["agent_at"]),
                 object_at=str(chosen["object_at"]), holds=chosen["holds"],
                 hands_free=chosen["hands_free"])
