"""What users see: rich tables for people, JSON objects for machines."""

from __future__ import annotations

import json
from typing import Any

from rich.console import Console
from rich.markup import escape
from rich.table import Table

from hrcplan.errors import HrcplanError
from hrcplan.pipeline import PlanResult
from hrcplan.plan import Plan
from hrcplan.scenario import Scenario


def _num(value: float) -> str:
    return f"{value:g}"


def plan_table(plan: Plan, scenario: Scenario, title: str | None = None) -> Table:
    """One lane per agent: its actions in order, each with its start and duration."""
    table = Table(title=title, title_justify="left", show_lines=True)
    table.add_column("agent", style="bold")
    table.add_column(escape("actions (start: action [duration])"))
    for agent in scenario.agents:
        lane = plan.for_agent(agent.name)
        text = "\n".join(f"{a.start:7.2f}: {a.pddl()} [{_num(a.duration)}]" for a in lane)
        table.add_row(f"{agent.name} ({agent.kind.value})", escape(text) or "(no action)")
    return table


def print_plan(console: Console, result: PlanResult, scenario: Scenario) -> None:
    plan = result.plan
    console.print(plan_table(plan, scenario, title=f"Plan for {scenario.name} from "
                             f"{result.planner}"))
    limit = " (stopped at the time limit)" if result.stopped_at_limit else ""
    console.print(
        f"valid (VAL): yes   cost: {_num(result.cost)}   makespan: {_num(plan.makespan)}   "
        f"actions: {len(plan.actions)}   planner time: {result.planner_time_s:.3f} s{limit}",
        soft_wrap=True,
    )


def action_json(plan: Plan) -> list[dict[str, Any]]:
    return [{"start": a.start, "duration": a.duration, "name": a.name, "args": list(a.args),
             "agent": a.agent} for a in plan.actions]


def plan_json(result: PlanResult, scenario: Scenario) -> dict[str, Any]:
    plan = result.plan
    return {
        "status": "solved",
        "scenario": scenario.name,
        "planner": result.planner,
        "cost": result.cost,
        "planner_cost": plan.planner_cost,
        "makespan": plan.makespan,
        "valid": True,
        "planner_time_s": round(result.planner_time_s, 6),
        "stopped_at_limit": result.stopped_at_limit,
        "assigned": {a.name: len(plan.for_agent(a.name)) for a in scenario.agents},
        "actions": action_json(plan),
    }


def error_json(error: HrcplanError, planner: str | None) -> dict[str, Any]:
    return {"status": error.status.value, "planner": planner, "valid": False,
            "error": str(error), "exit_code": error.exit_code}


def dumps(data: dict[str, Any]) -> str:
    return json.dumps(data, indent=2, sort_keys=False)
