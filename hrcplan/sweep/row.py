"""A run's row: what one run of a sweep gave, as runs.jsonl stores it, and as CSV."""

from __future__ import annotations

import csv
import io
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

from hrcplan.controller import Ending

Scalar = str | int | float | bool | None
"""A value of a spec's parameter (a grid's values are YAML scalars)."""
FIELDS = ("model", "sensing")
"""Fields of a row that a grid may vary too: the run's value is written in the
parameter's place (as a dict merge of the two does)."""


@dataclass(frozen=True)
class Tally:
    """What a run counted: the numbers Table I aggregates over runs."""

    success: bool
    replans: int
    executed: int
    failed: int
    assigned: Mapping[str, int]
    """Actions dispatched to each agent."""
    succeeded: Mapping[str, int]

    def to_json(self) -> dict[str, object]:
        return {"success": self.success, "replans": self.replans, "executed": self.executed,
                "failed": self.failed, "assigned": dict(self.assigned),
                "succeeded": dict(self.succeeded)}

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> Tally:
        """The tally in a row's JSON; ValueError if a field is missing or of another type."""
        return cls(_typed(data, "success", bool), _typed(data, "replans", int),
                   _typed(data, "executed", int), _typed(data, "failed", int),
                   _counts(data, "assigned"), _counts(data, "succeeded"))


@dataclass(frozen=True)
class Draw:
    """What an experiment drew for a run: its index among the runs of its draws (a and b
    cases share it), and the human's state change: the component, its level and when
    (None where the run draws no change, as a grid that varies no case)."""

    index: int
    component: str | None = None
    level: float | None = None
    at: float | None = None

    def to_json(self) -> dict[str, object]:
        return {"index": self.index, "component": self.component, "level": self.level,
                "at": self.at}

    @classmethod
    def from_json(cls, data: object) -> Draw:
        """The draw ``to_json`` wrote; ValueError if ``data`` is not one."""
        if not isinstance(data, dict) or set(data) != {"index", "component", "level", "at"}:
            raise ValueError("a draw has index, component, level and at")
        index, component = data["index"], data["component"]
        numbers = [data["level"], data["at"]]
        named = component is None or isinstance(component, str)
        if not (_is_count(index) and index >= 0 and named) or \
                not all(v is None or (isinstance(v, int | float) and not isinstance(v, bool))
                        for v in numbers):
            raise ValueError("a draw's index is a count, its level and time numbers")
        level, at = (None if v is None else float(v) for v in numbers)
        return cls(index, component, level, at)


@dataclass(frozen=True)
class Row:
    """One run of a sweep: its spec's key, group and parameters, then what happened."""

    key: str
    spec: str
    """The digest of the run's spec and inputs (a resumed sweep reruns a key whose changed)."""
    group: str
    params: tuple[tuple[str, Scalar], ...]
    """The spec's parameters, in order; one named model or sensing holds the run's value."""
    model: bool
    sensing: str | None
    seed: int
    tally: Tally
    first_replan_assigned: Mapping[str, int] | None
    """Actions each agent has in the plan of the first replan (None: no replan)."""
    makespan: float
    planner_time_s: float
    ended: Ending
    why: str
    """The controller's words for the ending (the JSON's ``ended``)."""
    interactions: int | None = None
    """Successful actions with effects on an agent's state (None: the domain has none)."""
    cached_plans: int = 0
    """The run's plans that came from the plan cache: ``planner_time_s`` is the planner
    time the run spent, and such a plan cost it none."""
    draw: Draw | None = None
    """What the experiment drew for the run (None: a row written before runs recorded it)."""
    busy: Mapping[str, float] | None = None
    """Simulated time each agent spent in its dispatched actions: the rest of the
    makespan it was idle (None: a row written before runs recorded it)."""

    def idle(self, agent: str) -> float | None:
        """The simulated time of the run ``agent`` spent in no action (None: not recorded)."""
        return None if self.busy is None else round(self.makespan - self.busy.get(agent, 0.0), 6)

    def number(self, name: str) -> float:
        """The value of the parameter ``name``, a number."""
        return number(self.params, name)

    def with_spec(self, spec: str) -> Row:
        return replace(self, spec=spec)

    def to_json(self) -> dict[str, object]:
        """The row as runs.jsonl holds it, in its order: key, spec, group, the parameters,
        model, sensing (when set), seed, the tally, ..., planner_time_s, cached_plans (when
        any), ended, interactions (when counted)."""
        return {"key": self.key, "spec": self.spec, "group": self.group, **dict(self.params),
                "model": self.model, **({"sensing": self.sensing} if self.sensing else {}),
                "seed": self.seed, **self.tally.to_json(),
                "first_replan_assigned": (None if self.first_replan_assigned is None
                                          else dict(self.first_replan_assigned)),
                "makespan": self.makespan, "planner_time_s": self.planner_time_s,
                **({"cached_plans": self.cached_plans} if self.cached_plans else {}),
                "ended": self.why,
                **({} if self.interactions is None else {"interactions": self.interactions}),
                **({} if self.draw is None else {"draw": self.draw.to_json()}),
                **({} if self.busy is None else {"busy": dict(self.busy)})}

    @classmethod
    def from_json(cls, data: object) -> Row:
        """The row ``to_json`` wrote; ValueError if ``data`` is not one."""
        if not isinstance(data, dict):
            raise ValueError("a row is a JSON object")
        names = list(data)
        if names[:3] != ["key", "spec", "group"] or "seed" not in names:
            raise ValueError("a row begins with key, spec and group, and has a seed")
        sensing = data.get("sensing")
        after = data.get("first_replan_assigned")
        interactions = data.get("interactions")
        if not (sensing is None or isinstance(sensing, str)) or \
                not (interactions is None or _is_count(interactions)):
            raise ValueError("sensing is a name, interactions a count")
        why = _typed(data, "ended", str)
        cached = data.get("cached_plans", 0)
        if not _is_count(cached):
            raise ValueError("cached_plans is a count")
        draw = None if data.get("draw") is None else Draw.from_json(data["draw"])
        busy = None if data.get("busy") is None else _times(data, "busy")
        return cls(_typed(data, "key", str), _typed(data, "spec", str),
                   _typed(data, "group", str),
                   params(list(data.items())[3:names.index("seed")]),
                   _typed(data, "model", bool), sensing, _typed(data, "seed", int),
                   Tally.from_json(data),
                   None if after is None else _counts(data, "first_replan_assigned"),
                   _typed(data, "makespan", (int, float)),
                   _typed(data, "planner_time_s", (int, float)), Ending.of(why), why,
                   interactions, cached, draw, busy)


def params(written: Sequence[tuple[str, Any]]) -> tuple[tuple[str, Scalar], ...]:
    """A row's parameters from what it lists before its seed: the model and sensing
    fields at the end are the row's own, not parameters (one in a parameter's place is
    that parameter, which the row writes there)."""
    end = len(written)
    for name in reversed(FIELDS):
        if end and written[end - 1][0] == name:
            end -= 1
    return tuple(written[:end])


def number(setting: Sequence[tuple[str, Scalar]], name: str) -> float:
    """The value ``setting`` gives ``name``, a number (KeyError: none)."""
    value = dict(setting)[name]
    if not isinstance(value, int | float) or isinstance(value, bool):
        raise ValueError(f"{name} is {value!r}, not a number")
    return float(value)


def _typed(data: Mapping[str, Any], name: str, kind: type | tuple[type, ...]) -> Any:
    """``data[name]`` if it is of ``kind`` (a bool is no number here)."""
    value = data.get(name)
    if not isinstance(value, kind) or (kind is not bool and isinstance(value, bool)):
        raise ValueError(f"{name}: not of its type")
    return value


def _is_count(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _counts(data: Mapping[str, Any], name: str) -> dict[str, int]:
    counts = _typed(data, name, dict)
    if not all(_is_count(v) for v in counts.values()):
        raise ValueError(f"{name}: counts are whole numbers")
    return dict(counts)


def _times(data: Mapping[str, Any], name: str) -> dict[str, float]:
    times = _typed(data, name, dict)
    if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in times.values()):
        raise ValueError(f"{name}: times are numbers")
    return {k: float(v) for k, v in times.items()}


def rows_csv(rows: Sequence[Row], agents: Sequence[str]) -> str:
    """One line per run; per-agent counts and idle times in their own columns, and the
    draw's fields as ``draw_...`` columns."""
    flat = []
    for row in rows:
        line = {k: v for k, v in row.to_json().items()
                if k not in ("spec", "assigned", "succeeded", "first_replan_assigned", "draw",
                             "busy")}
        for a in agents:
            line[f"assigned_{a}"] = row.tally.assigned.get(a, 0)
            line[f"succeeded_{a}"] = row.tally.succeeded.get(a, 0)
        if row.draw is not None:
            line.update({f"draw_{k}": v for k, v in row.draw.to_json().items()})
        for a in agents if row.busy is not None else ():
            line[f"idle_{a}"] = row.idle(a)
        flat.append(line)
    return records_csv(flat)


def records_csv(records: Iterable[Mapping[str, object]]) -> str:
    """Records as CSV, columns in the order they first appear."""
    records = list(records)
    buffer = io.StringIO()
    columns = list(dict.fromkeys(k for record in records for k in record))
    writer = csv.DictWriter(buffer, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    writer.writerows(records)
    return buffer.getvalue()
