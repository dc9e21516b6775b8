"""The messages between the plan controller and a world: events in, commands out.

A world tells the controller what happens (an action done, an agent's state
sensed, facts observed, time advanced, stop); the controller answers with
commands (a plan, a dispatch, a cancel, waiting until a time, the end, and an
error for a message it could not use). The same models serve in process
(``hrcplan simulate``) and on the wire (``hrcplan run``: one JSON object per
line, UTF-8, the fields named as here). World messages are checked strictly:
an unknown field, a number given as a string, a negative or non-finite time is
an error. Times are in the world's time units (the domain's durations).
"""

from __future__ import annotations

from enum import Enum
from typing import Annotated, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError

from hrcplan.inputs import StateValues
from hrcplan.state import Change

Time = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Value = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Text = Annotated[str, Field(max_length=10_000)]
Fact = Annotated[tuple[str, ...], Field(min_length=1)]


class Reason(str, Enum):
    """Why a plan was made."""

    INITIAL = "initial"
    STATE_CHANGE = "state-change"
    WORLD_CHANGE = "world-change"
    FAILURE = "failure"


class Outcome(str, Enum):
    SUCCEEDED = "succeeded"
    FAILED = "failed"


class Message(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


# -- world -> controller --------------------------------------------------------


class Done(Message):
    """Action ``id`` ended at ``time`` with ``outcome``; ``why`` explains it, if the world can."""

    type: Literal["done"] = "done"
    id: Text
    outcome: Outcome
    time: Time | None = None
    why: Text | None = None


class State(Message):
    """An agent's state as sensed: any of its components (capacity per location, with
    ``default`` for everywhere, or one number for everywhere), the fields of
    ``StateValues`` (here with the protocol's numbers: finite, at least 0)."""

    type: Literal["state"] = "state"
    agent: Text
    time: Time | None = None
    knowledge: Value | None = None
    motivation: Value | None = None
    capacity: Value | dict[str, Value] | None = None
    why: Text | None = None

    def changes(self) -> tuple[Change, ...]:
        """The message as changes of the state, in the order they apply."""
        return StateValues.model_construct(knowledge=self.knowledge, motivation=self.motivation,
                                           capacity=self.capacity).changes()

    @classmethod
    def of(cls, agent: str, time: float, changes: tuple[Change, ...], why: str) -> State:
        """The message that reports ``changes`` of ``agent``'s state."""
        values = StateValues.of(changes)
        return cls(agent=agent, time=time, why=why, knowledge=values.knowledge,
                   motivation=values.motivation, capacity=values.capacity)


class Facts(Message):
    """An observed change of the world: facts that became true, and false."""

    type: Literal["facts"] = "facts"
    time: Time | None = None
    add: tuple[Fact, ...] = ()
    delete: tuple[Fact, ...] = ()
    why: Text | None = None


class Advance(Message):
    """Virtual clock: everything up to ``time`` has been sent; act at ``time``."""

    type: Literal["advance"] = "advance"
    time: Time


class Stop(Message):
    type: Literal["stop"] = "stop"
    why: Text | None = None


Event = Annotated[Union[Done, State, Facts, Advance, Stop], Field(discriminator="type")]  # noqa: UP007


# -- controller -> world ----------------------------------------------------------


class Action(Message):
    """A planned action, in the world's time."""

    id: str
    agent: str
    name: str
    args: tuple[str, ...]
    start: float
    duration: float


class Plan(Message):
    type: Literal["plan"] = "plan"
    index: int
    reason: Reason
    why: str
    time: float
    cost: float
    actions: tuple[Action, ...]


class Dispatch(Message):
    """Start this action now."""

    type: Literal["dispatch"] = "dispatch"
    id: str
    agent: str
    name: str
    args: tuple[str, ...]
    time: float
    duration: float


class Cancel(Message):
    """Actions that will not be dispatched (or, once overdue, are no longer waited for)."""

    type: Literal["cancel"] = "cancel"
    ids: tuple[str, ...]
    time: float
    why: str


class Waiting(Message):
    """The controller has done all it does at ``time``; it next needs the world at
    ``until`` (a planned start, an overdue deadline), or only on the world's next event."""

    type: Literal["waiting"] = "waiting"
    time: float
    until: float | None


class End(Message):
    type: Literal["end"] = "end"
    time: float
    success: bool
    why: str
    replans: int
    executed: int
    failed: int
    assigned: dict[str, int]
    succeeded: dict[str, int]


class Error(Message):
    """Line ``line`` of the world's messages could not be used; it changed nothing."""

    type: Literal["error"] = "error"
    line: int
    error: str


Command = Annotated[Union[Plan, Dispatch, Cancel, Waiting, End, Error],  # noqa: UP007
                    Field(discriminator="type")]

_EVENTS: TypeAdapter[Event] = TypeAdapter(Event)
_COMMANDS: TypeAdapter[Command] = TypeAdapter(Command)


def parse_event(line: str | bytes) -> Event:
    """A world's message; ValueError says what is wrong with it."""
    try:
        return _EVENTS.validate_json(line)
    except ValidationError as e:
        raise ValueError(_explain(e)) from None


def parse_command(line: str | bytes) -> Command:
    """A controller's message; ValueError says what is wrong with it."""
    try:
        return _COMMANDS.validate_json(line)
    except ValidationError as e:
        raise ValueError(_explain(e)) from None


def dump(message: Message) -> str:
    """One line of the protocol (without its newline)."""
    return message.model_dump_json()


def _explain(error: ValidationError) -> str:
    parts = []
    for item in error.errors()[:3]:
        where = ".".join(str(p) for p in item["loc"])
        message = item["msg"]
        if item["type"] == "union_tag_not_found":
            message = "no 'type' field: every message is a JSON object with a 'type'"
        elif item["type"] == "model_type" or item["type"] == "dict_type":
            message = "expected a JSON object"
        parts.append(f"{where}: {message}" if where else message)
    return "; ".join(parts)
