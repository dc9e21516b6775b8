"""Input files' shapes: pydantic models and field types whose failures read as
hrcplan's errors (hrcplan.reading turns them into file, field and line), and
``StateValues``, the one shape of agent-state values in every input.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Annotated, Any

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    PlainValidator,
    Tag,
    TypeAdapter,
    ValidationInfo,
    model_validator,
)
from pydantic_core import PydanticCustomError

from hrcplan.reading import (
    MAX_NAME,
    MAX_VALUE,
    MIN_MAGNITUDE,
    NAME,
    RESERVED,
    Atom,
    Document,
    Loc,
    cut,
    kind,
    listing,
)
from hrcplan.state import DEFAULT_MAX_COST, AgentState, Change, StateModel

# -- shapes -------------------------------------------------------------------------


def problem(message: str, **ctx: Any) -> PydanticCustomError:
    """A validation failure whose message is ``message`` as it is."""
    # The message goes in as a value, not as the template: braces in it stay text.
    return PydanticCustomError("hrcplan", "{message}", {"message": message, **ctx})


class Shape(BaseModel):
    """The shape of (part of) an input file: known fields only, frozen."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    @model_validator(mode="before")
    @classmethod
    def _known_fields(cls, data: Any) -> Any:
        """An unknown field is named with the fields there are (``extra="forbid"`` alone
        would not list them)."""
        if isinstance(data, dict):
            unknown = sorted(set(data) - set(cls.model_fields))
            if unknown:
                raise PydanticCustomError(
                    "unknown_field", "{message}",
                    {"message": f"unknown field {cut(unknown[0])}; expected one of: "
                                f"{', '.join(cls.model_fields)}", "key": unknown[0]})
        return data


def number(value: Any, low: float, high: float) -> float:
    """``value`` as a number in [low, high]; high is at most MAX_VALUE, and a value other
    than 0 is at least MIN_MAGNITUDE."""
    high = min(high, MAX_VALUE)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise problem(f"expected a number, got {kind(value)}")
    # A huge int overflows float(): compare it as it is.
    if not isinstance(value, int) and not math.isfinite(value):
        raise problem(f"expected a finite number, got {value}")
    if not low <= value <= high:
        raise problem(f"{cut(value)} is outside [{low:g}, {high:g}]")
    if value != 0 and abs(value) < MIN_MAGNITUDE:
        raise problem(f"{value!r} is too small: give 0 or at least {MIN_MAGNITUDE:g}")
    return float(value)


def between(low: float, high: float) -> PlainValidator:
    """A number field in [low, high] (see ``number``)."""
    return PlainValidator(lambda value: number(value, low, high))


def whole(low: int, high: int) -> PlainValidator:
    """A whole-number field in [low, high]."""

    def check(value: Any) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise problem(f"expected a whole number, got {kind(value)}")
        if not low <= value <= high:
            raise problem(f"{cut(value)} is outside [{low}, {high}]")
        return value

    return PlainValidator(check)


def non_empty(message: str) -> AfterValidator:
    """A list that must hold something; ``message`` says what."""

    def check(values: Sequence[Any]) -> Sequence[Any]:
        if not values:
            raise problem(message)
        return values

    return AfterValidator(check)


def valid(test: Callable[[Any], bool], message: str) -> PlainValidator:
    """A field whose value passes ``test``; ``message`` says what is expected, with
    ``{value}`` for the value given."""

    def check(value: Any) -> Any:
        if not test(value):
            raise problem(message.format(value=cut(value)))
        return value

    return PlainValidator(check)


def is_text(value: Any) -> bool:
    """Whether ``value`` is text, and not empty."""
    return isinstance(value, str) and value != ""


def _name(value: Any) -> str:
    if not isinstance(value, str) or not NAME.fullmatch(value) or len(value) > MAX_NAME:
        raise problem(f"{cut(value)} is not a valid PDDL name: use lowercase letters, digits, "
                      f"'-' and '_', starting with a letter, at most {MAX_NAME} characters")
    if value in RESERVED:
        raise problem(f"{value!r} is a PDDL keyword; choose another name")
    return value


def _word(value: Any) -> str:
    if not isinstance(value, str) or not NAME.fullmatch(value) or len(value) > MAX_NAME:
        raise problem(f"{cut(value)} is not a valid PDDL name")
    return value


def _fact(value: Any) -> Atom:
    if isinstance(value, list):
        parts = value
    elif isinstance(value, str):
        parts = value.strip().removeprefix("(").removesuffix(")").split()
    else:
        raise problem(f"expected a fact like 'at blue wp5', got {kind(value)}")
    if not parts:
        raise problem("empty fact; write it like 'at blue wp5'")
    return (_word(parts[0]), *(_name(p) for p in parts[1:]))


def _flag(value: Any) -> bool:
    if not isinstance(value, bool):
        raise problem(f"expected true or false, got {cut(value)}")
    return value


Name = Annotated[str, PlainValidator(_name)]
"""An object's, agent's or location's name: a PDDL name, not a keyword."""
Word = Annotated[str, PlainValidator(_word)]
"""A name of the domain's vocabulary (a predicate, type or action), checked against the
domain later: keywords such as ``at`` may be among them."""
Fact = Annotated[Atom, PlainValidator(_fact)]
"""A fact as ``at blue wp5``, ``(at blue wp5)`` or ``[at, blue, wp5]``."""
Flag = Annotated[bool, PlainValidator(_flag)]
"""true or false (not 1, not "yes")."""
FilePath = Annotated[str, valid(is_text, "expected a file path, got {value}")]
"""A file's path, relative to the file that names it."""


# -- agent state ----------------------------------------------------------------


def _level(value: Any, info: ValidationInfo) -> float:
    return number(value, 0, (info.context or {}).get("max_cost", MAX_VALUE))


Level = Annotated[float, PlainValidator(_level)]
"""A state component's value, in [0, max_cost] (max_cost: the validation's context)."""
Capacity = Annotated[
    Annotated[Level, Tag("everywhere")] | Annotated[dict[str, Level], Tag("per location")],
    Discriminator(lambda v: "per location" if isinstance(v, dict) else "everywhere")]
"""One number for everywhere, or a number per location, ``default`` for the others."""


class StateValues(Shape):
    """Some of an agent's state components, as an input gives them."""

    knowledge: Level | None = None
    motivation: Level | None = None
    capacity: Capacity | None = None

    def levels(self) -> Iterator[tuple[Loc, str | None, float]]:
        """Each value given: where it is, its location (None: everywhere) and the value;
        capacity's default before the per-location values, as it resets them."""
        for component in ("knowledge", "motivation"):
            value = getattr(self, component)
            if value is not None:
                yield (component,), None, value
        if isinstance(self.capacity, dict):
            if "default" in self.capacity:
                yield ("capacity", "default"), None, self.capacity["default"]
            for loc, value in self.capacity.items():
                if loc != "default":
                    yield ("capacity", loc), loc, value
        elif self.capacity is not None:
            yield ("capacity",), None, self.capacity

    def changes(self) -> tuple[Change, ...]:
        """The values as changes of an agent's state, in the order they apply."""
        return tuple(Change(str(at[0]), value, location)
                     for at, location, value in self.levels())

    def unknown_location(self, locations: Sequence[str]) -> tuple[Loc, str] | None:
        """Where a capacity names a location not in ``locations``, and the message."""
        for at, location, _ in self.levels():
            if location is not None and location not in locations:
                return at, f"unknown location {cut(location)}; known: {listing(locations)}"
        return None

    @classmethod
    def of(cls, changes: Iterable[Change]) -> StateValues:
        """The values that make ``changes`` (already checked: they are not validated)."""
        values: dict[str, Any] = {}
        capacity: dict[str, float] = {}
        for change in changes:
            if change.component == "capacity":
                capacity[change.location or "default"] = change.value
            else:
                values[change.component] = change.value
        everywhere = list(capacity) == ["default"]
        values["capacity"] = capacity["default"] if everywhere else capacity or None
        return cls.model_construct(None, **values)


_AGENT_VALUES = TypeAdapter(dict[str, StateValues])


class StateFile(Shape):
    """An agent-state file, or a scenario's ``state``; ``agents`` is checked against
    ``max_cost`` by ``read_state``."""

    max_cost: Annotated[float, between(MIN_MAGNITUDE, MAX_VALUE)] = DEFAULT_MAX_COST
    agents: dict[str, Any] = Field(default_factory=dict)


def read_state(doc: Document, at: Loc, agents: Sequence[str],
               locations: Sequence[str]) -> StateModel:
    """The agent state at ``at`` in ``doc``, for a scenario's ``agents`` and
    ``locations``."""
    shape = doc.validate(StateFile, at)
    values = doc.validate(_AGENT_VALUES, (*at, "agents"), {"max_cost": shape.max_cost})
    states = []
    for name, entry in values.items():
        if name not in agents:
            raise doc.fail((*at, "agents", name),
                           f"unknown agent {cut(name)}; known: {listing(sorted(agents))}")
        unknown = entry.unknown_location(locations)
        if unknown:
            raise doc.fail((*at, "agents", name, *unknown[0]), unknown[1])
        state = AgentState()
        for change in entry.changes():
            state = change.apply(state)
        states.append((name, state))
    return StateModel(agents=tuple(sorted(states)), max_cost=shape.max_cost)
