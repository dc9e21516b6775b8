"""A console session's log for people: ``log.csv``, and the journal read back for a replay.

``log.csv`` has one row per journal line after the header (hrcplan.session): the
wall-clock time it was written, the run's time it is about (blank where the message
has none), who sent it (``connection N``: a tab or a bridge, in the order they
connected; ``controller``, ``planner``, ``simulated robot``, ``clock``, ``server``),
its type and what it says, in words. The operator's notes are rows of type ``note``.
"""

from __future__ import annotations

import csv
import datetime
import io
import json
import time
from collections.abc import Iterable
from typing import Any

LOG = "log.csv"
COLUMNS = ("wall_clock", "run_time", "source", "type", "summary")
SHOWN = frozenset({"start", "pause", "resume", "note", "bridges", "plan", "dispatch",
                   "cancel", "forecast", "end", "done", "state", "facts", "stop", "replan"})
"""The journal's messages a tab shows (and a replay plays): all but the planner's answers
and the clock's own ``advance``."""


def wall_clock(at: float | None = None) -> str:
    """A wall-clock time as ISO 8601 with the local offset, to the millisecond."""
    moment = datetime.datetime.fromtimestamp(time.time() if at is None else at)
    return moment.astimezone().isoformat(timespec="milliseconds")


def _call(message: dict[str, Any]) -> str:
    return f"({' '.join([str(message.get('name')), *map(str, message.get('args', []))])})"


def _facts(message: dict[str, Any]) -> str:
    return " ".join([*(f"+({' '.join(f)})" for f in message.get("add", [])),
                     *(f"-({' '.join(f)})" for f in message.get("delete", []))])


def summary(message: dict[str, Any]) -> str:
    """What one journaled message says, in words (its JSON for a type not named here)."""
    kind = message.get("type")
    why = f": {message['why']}" if message.get("why") else ""
    if kind == "note":
        return str(message.get("text", ""))
    if kind == "plan":
        return (f"plan {message.get('index')} ({message.get('reason')}{why}): "
                f"{len(message.get('actions', []))} actions, cost {message.get('cost')}")
    if kind == "dispatch":
        return f"{message.get('id')} {_call(message)} for {message.get('duration')}"
    if kind == "done":
        return f"{message.get('id')} {message.get('outcome')}{why}"
    if kind == "cancel":
        return f"{' '.join(message.get('ids', []))}{why}"
    if kind == "facts":
        return _facts(message) + why
    if kind == "end":
        return f"{'success' if message.get('success') else 'failure'}{why}"
    if kind == "planned":
        return f"{message.get('status')}, planner time {message.get('planner_time_s')} s"
    rest = {k: v for k, v in message.items() if k not in ("type", "time")}
    return json.dumps(rest, ensure_ascii=False) if rest else ""


def log_csv(entries: Iterable[dict[str, Any]]) -> str:
    """The journal's entries (after its header) as log.csv."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(COLUMNS)
    for entry in entries:
        message = entry.get("message")
        if not isinstance(message, dict):
            continue
        at = message.get("time")
        run_time = f"{at:.3f}" if isinstance(at, (int, float)) and \
            not isinstance(at, bool) else "0.000" if message.get("type") == "start" else ""
        wall = entry.get("wall")
        writer.writerow((wall_clock(float(wall)) if isinstance(wall, (int, float)) else "",
                         run_time, entry.get("source", ""), message.get("type", ""),
                         summary(message)))
    return out.getvalue()


def shown(entries: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """The entries a tab showed as the run happened, in order: what a replay plays."""
    return [{"wall": e.get("wall"), "source": e.get("source"), "message": e["message"]}
            for e in entries if isinstance(e.get("message"), dict)
            and e["message"].get("type") in SHOWN]
