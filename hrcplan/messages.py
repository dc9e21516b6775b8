"""The messages between the plan controller and a world: events in, commands out.

A world tells the controller what happens (an action done, an agent's state
sensed, facts observed, time advanced, stop); the controller answers with
commands (a plan, a dispatch, a cancel, waiting until a time, the end, and an
error for a message it could not use). The same models serve in process
(``hrcplan simulate``) and on the wire (``hrcplan run``: one JSON object per
line, UTF-8, the fields named as here). World messages are checked strictly:
an unknown field, a number given as a string, a negative or non-finite time is
an error, and numbers follow the input files' rules (hrcplan.reading: at most
MAX_VALUE, 0 or at least MIN_MAGNITUDE). Times are in the world's time units
(the domain's durations). Names are at most MAX_NAME characters; free text
(``why``) is kept cut to MAX_WHY characters. ``visible`` is how such text
reaches a terminal.
"""

from __future__ import annotations

import json
import re
from enum import Enum
from typing import Annotated, Literal, Union

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    Tag,
    TypeAdapter,
    ValidationError,
)

from hrcplan.inputs import StateValues, problem
from hrcplan.reading import MAX_NAME, MAX_VALUE, MIN_MAGNITUDE, cut
from hrcplan.state import Change

MAX_TIME = 1e12
"""The latest time a world's message may give. Times reach no planner (a plan starts
at 0), so they may pass MAX_VALUE, as a clock's seconds since 1970 do (the wall
clock ignores them); a float this large still counts milliseconds exactly."""
MAX_STAMP = 1e15
"""The latest time or duration of a controller's message a world takes: a sum of two
stays finite."""
MAX_WHY = 1000
"""Characters of a message's free text (``why``) kept; the rest is cut, and counted."""


def _at_most(high: float) -> AfterValidator:
    """A number (already finite, at least 0) of at most ``high``, and 0 or at least
    MIN_MAGNITUDE: a planner reads a bounded number of digits."""

    def check(value: float) -> float:
        if value > high:
            raise problem(f"{cut(value)} is outside [0, {high:g}]")
        if 0 < value < MIN_MAGNITUDE:
            raise problem(f"{value!r} is too small: give 0 or at least {MIN_MAGNITUDE:g}")
        return value

    return AfterValidator(check)


def keep(text: str) -> str:
    """Free text as a run keeps it: at most MAX_WHY characters, and how many were cut."""
    if len(text) <= MAX_WHY:
        return text
    return f"{text[:MAX_WHY]}... [{len(text) - MAX_WHY} more characters cut]"


_HIDDEN = re.compile("[\x00-\x1f\x7f-\x9f\u2028\u2029\u202a-\u202e\u2066-\u2069]")


def visible(text: str) -> str:
    """Text a world or a tab sent, as it may reach a terminal: control characters (ESC
    and OSC sequences, BEL, newlines) and bidirectional overrides as escapes (``\\x1b``),
    so that it cannot move the cursor, retitle the window or fake a line."""
    return _HIDDEN.sub(lambda m: m.group().encode("unicode_escape").decode("ascii"), text)


Time = Annotated[float, Field(ge=0, allow_inf_nan=False), _at_most(MAX_TIME)]
Value = Annotated[float, Field(ge=0, allow_inf_nan=False), _at_most(MAX_VALUE)]
Text = Annotated[str, Field(max_length=MAX_NAME)]
"""A name: an action's id, an agent, a location, a fact's predicate or argument."""
Why = Annotated[str, AfterValidator(keep)]
Fact = Annotated[tuple[Text, ...], Field(min_length=1)]
Capacity = Annotated[
    Annotated[Value, Tag("everywhere")] | Annotated[dict[Text, Value], Tag("per location")],
    Discriminator(lambda v: "per location" if isinstance(v, dict) else "everywhere")]
"""One number for everywhere, or a number per location (``default``: the others)."""
Stamp = Annotated[float, Field(ge=0, le=MAX_STAMP, allow_inf_nan=False)]
"""A time or duration of a controller's message."""


class Reason(str, Enum):
    """Why a plan was made."""

    INITIAL = "initial"
    STATE_CHANGE = "state-change"
    WORLD_CHANGE = "world-change"
    FAILURE = "failure"
    REQUESTED = "requested"
    """The world asked for it (``replan``: the operator's Replan now)."""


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
    why: Why | None = None


class State(Message):
    """An agent's state as sensed: any of its components (capacity per location, with
    ``default`` for everywhere, or one number for everywhere), the fields of
    ``StateValues`` (here with the protocol's numbers: finite, at least 0)."""

    type: Literal["state"] = "state"
    agent: Text
    time: Time | None = None
    knowledge: Value | None = None
    motivation: Value | None = None
    capacity: Capacity | None = None
    why: Why | None = None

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
    why: Why | None = None


class Advance(Message):
    """Virtual clock: everything up to ``time`` has been sent; act at ``time``."""

    type: Literal["advance"] = "advance"
    time: Time


class Stop(Message):
    type: Literal["stop"] = "stop"
    why: Why | None = None


class Replan(Message):
    """Replan at the next safe point: once no action is running, as after a state change
    (the queued actions are cancelled now); ``why`` says why (the plan's ``why``)."""

    type: Literal["replan"] = "replan"
    time: Time | None = None
    why: Why | None = None


Event = Annotated[Union[Done, State, Facts, Advance, Stop, Replan],  # noqa: UP007
                  Field(discriminator="type")]


# -- the console's operator -> the console (hrcplan serve; not for the controller) ----------


class Start(Message):
    """Start the run (the operator pressed Start); the console sends it on to every tab
    with the run's time, 0."""

    type: Literal["start"] = "start"
    time: Time | None = None


class Pause(Message):
    """Stop the run's clock (a break); the console sends it on with the time it stopped."""

    type: Literal["pause"] = "pause"
    time: Time | None = None


class Resume(Message):
    """Run the clock again from where it stopped."""

    type: Literal["resume"] = "resume"
    time: Time | None = None


class Pending(Message):
    """The console to its tabs: a replan is due (for ``reason``: ``why``), and the
    controller waits for the running actions ``ids`` to end before it replans."""

    type: Literal["pending"] = "pending"
    time: Stamp
    reason: Reason
    why: str
    ids: tuple[str, ...]


class Hello(Message):
    """A client says what it is: ``bridge``, a robot bridge (the console then leaves the
    robots' outcomes to it), or ``tab``, an operator's page (the default of a client that
    says nothing)."""

    type: Literal["hello"] = "hello"
    role: Literal["bridge", "tab"]
    name: Text | None = None


class Note(Message):
    """The operator's note, typed into the log; the console sends it on to every tab with
    the run's time and the connection that sent it (``source``)."""

    type: Literal["note"] = "note"
    text: Annotated[Why, Field(min_length=1)]
    time: Time | None = None
    source: Text | None = None


class Bridges(Message):
    """The console to its tabs: how many robot bridges are connected, now."""

    type: Literal["bridges"] = "bridges"
    connected: int


class Notice(Message):
    """The console to its tabs: something the operator must know (said once), e.g. that
    the session's journal can no longer be written."""

    type: Literal["notice"] = "notice"
    text: str


Control = Annotated[Union[Start, Pause, Resume, Hello, Note],  # noqa: UP007
                    Field(discriminator="type")]
CONTROLS = frozenset({"start", "pause", "resume", "hello", "note"})


# -- controller -> world ----------------------------------------------------------


class Action(Message):
    """A planned action, in the world's time."""

    id: Text
    agent: str
    name: str
    args: tuple[str, ...]
    start: Stamp
    duration: Stamp
    after: dict[Text, Literal["start", "end"]] = {}
    """What it waits for (hrcplan.dispatch): each action of the plan it follows, and
    whether that action's start or its end."""


class Plan(Message):
    type: Literal["plan"] = "plan"
    index: int
    reason: Reason
    why: str
    time: Stamp
    cost: float
    actions: tuple[Action, ...]


class Dispatch(Message):
    """Start this action now."""

    type: Literal["dispatch"] = "dispatch"
    id: Text  # a world answers with a done of this id
    agent: str
    name: str
    args: tuple[str, ...]
    time: Stamp
    duration: Stamp


class Cancel(Message):
    """Actions that will not be dispatched (or, once overdue, are no longer waited for)."""

    type: Literal["cancel"] = "cancel"
    ids: tuple[str, ...]
    time: Stamp
    why: str


class Forecast(Message):
    """Action ``id`` ended later than planned, at ``time``: the plan in force is now
    forecast to end at ``makespan``."""

    type: Literal["forecast"] = "forecast"
    id: Text
    time: Stamp
    makespan: Stamp


class Waiting(Message):
    """The controller has done all it does at ``time``; it next needs the world at
    ``until`` (a planned start, an overdue deadline), or only on the world's next event."""

    type: Literal["waiting"] = "waiting"
    time: Stamp
    until: Annotated[float, Field(ge=0)] | None
    """Infinite on the wall clock when nothing can be overdue (the console's clock)."""


class End(Message):
    type: Literal["end"] = "end"
    time: Stamp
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


Command = Annotated[Union[Plan, Dispatch, Cancel, Forecast, Waiting, End, Error],  # noqa: UP007
                    Field(discriminator="type")]

_EVENTS: TypeAdapter[Event] = TypeAdapter(Event)
_COMMANDS: TypeAdapter[Command] = TypeAdapter(Command)
_CONTROLS: TypeAdapter[Control] = TypeAdapter(Control)


def parse_event(line: str | bytes) -> Event:
    """A world's message; ValueError says what is wrong with it (a key given twice too,
    as in the input files: which one would count is no one's guess)."""
    try:
        event = _EVENTS.validate_json(line)
    except ValidationError as e:
        raise ValueError(_explain(e)) from None
    json.loads(line, object_pairs_hook=_once_each)
    return event


def _once_each(pairs: list[tuple[str, object]]) -> dict[str, object]:
    keys = [key for key, _ in pairs]
    if len(set(keys)) < len(keys):
        twice = next(key for i, key in enumerate(keys) if key in keys[:i])
        raise ValueError(f"{_short(twice)!r} is given twice; give each field once")
    return dict(pairs)


def parse_control(line: str | bytes) -> Control:
    """An operator's message to the console; ValueError says what is wrong with it."""
    try:
        return _CONTROLS.validate_json(line)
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
    """The first three failures; what they quote of the line (a field's name, a ``type``)
    cut, so that an answer is never much longer than this."""
    parts = []
    for item in error.errors(include_input=False)[:3]:
        where = ".".join(_short(str(p)) for p in item["loc"])
        message = _short(item["msg"], 200)
        if item["type"] == "union_tag_not_found":
            message = "no 'type' field: every message is a JSON object with a 'type'"
        elif item["type"] == "union_tag_invalid":
            ctx = item.get("ctx", {})
            message = (f"type {_short(str(ctx.get('tag')))!r} does not match any of the "
                       f"expected tags: {ctx.get('expected_tags')}")
        elif item["type"] == "model_type" or item["type"] == "dict_type":
            message = "expected a JSON object"
        parts.append(f"{where}: {message}" if where else message)
    return "; ".join(parts)


def _short(text: str, most: int = MAX_NAME) -> str:
    return text if len(text) <= most else f"{text[:most - 3]}..."
