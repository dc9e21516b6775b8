"""A plan cache on disk: identical planning problems are solved once.

The key is a hash of the planner's whole command line (binary, options, time
limit, seed, with placeholder file names), the domain text it reads and the
problem texts, so any change to any of them is a miss. Entries are written
whole (a temporary file renamed into place), so processes that share the
directory never read half an entry; two that solve the same problem at once
both write the same entry. Planners run with fixed seeds and one thread, so
a hit gives exactly what a new run would, but for the planner time, which is
the first run's.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from hrcplan.files import write_whole
from hrcplan.plan import Plan, PlanAction

FORMAT = 1


class PlanCache:
    def __init__(self, directory: Path) -> None:
        self.directory = directory

    @staticmethod
    def key(*parts: object) -> str:
        text = json.dumps([FORMAT, *[str(p) for p in parts]])
        return hashlib.sha256(text.encode("utf-8")).hexdigest()

    def _path(self, key: str) -> Path:
        return self.directory / key[:2] / f"{key}.json"

    def get(self, key: str) -> dict[str, Any] | None:
        try:
            data: dict[str, Any] = json.loads(self._path(key).read_text(encoding="utf-8"))
        except (FileNotFoundError, json.JSONDecodeError):
            return None
        return data

    def put(self, key: str, data: dict[str, Any]) -> None:
        write_whole(self._path(key), json.dumps(data, sort_keys=True))


def plan_to_data(plan: Plan) -> dict[str, Any]:
    return {"actions": [[a.start, a.duration, a.name, list(a.args)] for a in plan.actions],
            "planner_cost": plan.planner_cost,
            "sequence": [[name, list(args)] for name, args in plan.sequence]}


def plan_from_data(data: dict[str, Any]) -> Plan:
    return Plan(tuple(PlanAction(s, d, n, tuple(a)) for s, d, n, a in data["actions"]),
                data["planner_cost"],
                tuple((name, tuple(args)) for name, args in data["sequence"]))
