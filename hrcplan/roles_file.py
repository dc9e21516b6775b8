"""The shape of a domain's ``domain.yaml`` (pydantic), read only when a domain is not
in the user cache (hrcplan.domain keeps them there)."""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import PlainValidator, ValidationInfo

from hrcplan.inputs import Shape, problem


def _role(value: Any, info: ValidationInfo) -> str:
    roles = (info.context or {})["roles"]  # hrcplan.roles' names, given by its reader
    if value not in roles:
        raise problem(f"unknown role; the roles are {', '.join(roles)}")
    return str(value)


def _role_name(value: Any) -> str | None:
    if value is None:  # YAML's null (or ~, or nothing): the domain has no such predicate
        return None
    if not isinstance(value, str) or not value.strip():
        got = repr(value) if isinstance(value, str) else type(value).__name__
        raise problem(f"expected a type or predicate name, got {got}; write null for a "
                      "role the domain does not have (object_at, holds, hands_free)")
    return value.lower()


class RolesFile(Shape):
    """A domain's ``domain.yaml``: ``roles: {ROLE: NAME, ...}``, NAME null for a role the
    domain does not have; validated with the role names as the context's ``roles``."""

    roles: dict[Annotated[str, PlainValidator(_role)],
                Annotated[str | None, PlainValidator(_role_name)]] | None = None
