"""What users see: rich tables for people, JSON objects for machines."""

from __future__ import annotations

import json
from collections.abc import Iterator, Mapping, Sequence
from typing import TYPE_CHECKING, Any

from hrcplan.errors import HrcplanError
from hrcplan.plan import Plan
from hrcplan.scenario import Scenario

if TYPE_CHECKING:
    from rich.console import Console
    from rich.table import Table

    from hrcplan.experiments import Fig5Point, PaperRow
    from hrcplan.messages import Command
    from hrcplan.pipeline import PlanResult
    from hrcplan.science import Slice
    from hrcplan.sensing_experiments import InteractionPoint
    from hrcplan.simulate import Run
    from hrcplan.sweep.stats import Aggregate, Point
    from hrcplan.teams import TeamShares

# rich (and for the sweeps' tables the experiments and the sweep machinery) is
# imported when a table is made, so that a JSON answer loads none of it.

PAPER_RUNS = 40


def _num(value: float) -> str:
    return f"{value:g}"


def plan_table(plan: Plan, scenario: Scenario, title: str | None = None) -> Table:
    """One lane per agent: its actions in order, each with its start and duration."""
    from rich.markup import escape
    from rich.table import Table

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


def action_json(plan: Plan) -> list[dict[str, object]]:
    return [{"start": a.start, "duration": a.duration, "name": a.name, "args": list(a.args),
             "agent": a.agent} for a in plan.actions]


def plan_json(result: PlanResult, scenario: Scenario) -> dict[str, object]:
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


def error_json(error: HrcplanError, planner: str | None) -> dict[str, object]:
    return {"status": error.status.value, "planner": planner, "valid": False,
            "error": str(error), "exit_code": error.exit_code}


def dumps(data: Mapping[str, object]) -> str:
    return json.dumps(data, indent=2, sort_keys=False)


# -- simulation runs ----------------------------------------------------------


def _at(t: float) -> str:
    return f"t={t:7.2f}"


def print_run(console: Console, run: Run, scenario: Scenario) -> None:
    """The run as a story: each plan, each action's outcome, state changes, replans."""
    from rich.markup import escape

    from hrcplan.simulate import Executed, Outcome, PlanRecord, Reason, Sensing, StateChange

    mode = "with the agent-state model" if run.settings.model else "without the model"
    sensing = run.settings.sensing
    if sensing is Sensing.ESTIMATED:
        mode += ", the state estimated from action outcomes"
    elif sensing is Sensing.NOISY:
        mode += f", the state through a noisy sensor ({run.settings.sensor.describe()})"
    console.print(f"Simulation of {scenario.name} {mode}, planner {run.planner}, "
                  f"seed {run.settings.seed}", soft_wrap=True)
    story: list[tuple[float, int, int, object]] = []
    for plan in run.plans:
        story.append((plan.time, 2, plan.index, plan))
    for i, done in enumerate(run.executed):
        story.append((done.action.end, 0, i, done))
    for i, change in enumerate(run.state_changes):
        story.append((change.time, 1, i, change))
    for _, _, _, item in sorted(story, key=lambda s: s[:3]):
        if isinstance(item, PlanRecord):
            console.print()
            title = ("Plan 0 (initial)" if item.reason is Reason.INITIAL else
                     f"Replan {item.index} at t={item.time:g} ({item.reason.value}: {item.why})")
            console.print(escape(title), soft_wrap=True)
            console.print(plan_table(Plan(tuple(item.actions)), scenario))
            console.print(f"cost {_num(item.cost)}, planner time {item.planner_time_s:.3f} s",
                          soft_wrap=True)
            if item.belief:
                console.print(escape(f"planned with {item.belief}"), soft_wrap=True)
            if item.dispatch:
                console.print(escape(f"warning: {item.dispatch}"), soft_wrap=True)
        elif isinstance(item, Executed):
            mark = "ok    " if item.outcome is Outcome.SUCCEEDED else "FAILED"
            a = item.action
            late = "" if item.forecast is None else f"; late: forecast makespan " \
                f"{_num(item.forecast)}"
            console.print(escape(f"  {_at(a.end)}  {mark}  {a.pddl()} "
                                 f"[{a.start:.2f}-{a.end:.2f}]  ({item.why}{late})"),
                          soft_wrap=True)
        elif isinstance(item, StateChange):
            if item.replan:
                seen = "sensed: replan when the running actions end"
            elif item.sensed:
                seen = "sensed before the first plan" if item.time == 0 \
                    else "sensed; a replan is already due, or nothing changed"
            elif sensing is Sensing.ESTIMATED:
                seen = "not seen: the controller estimates the state from outcomes"
            else:
                seen = "not modelled: the planner keeps the nominal state"
            console.print(escape(f"  {_at(item.time)}  state   {item.event}; {seen}"),
                          soft_wrap=True)
    console.print()
    console.print(escape(f"{'SUCCESS' if run.success else 'FAILURE'}: {run.ended}"),
                  soft_wrap=True)
    console.print(run_summary(run))
    console.print(f"replans {run.replans}   makespan {_num(run.makespan)}   "
                  f"planner time {run.planner_time_s:.3f} s", soft_wrap=True)


def run_summary(run: Run) -> Table:
    """Actions assigned to, succeeded and failed by each agent."""
    from rich.table import Table

    table = Table()
    table.add_column("")
    for agent in run.agents:
        table.add_column(agent, justify="right")
    table.add_column("all", justify="right")
    assigned, succeeded = run.assigned(), run.succeeded()
    table.add_row("assigned", *(str(assigned[a]) for a in run.agents),
                  str(sum(assigned.values())))
    table.add_row("succeeded", *(str(succeeded[a]) for a in run.agents),
                  str(sum(succeeded.values())))
    table.add_row("failed", *(str(assigned[a] - succeeded[a]) for a in run.agents),
                  str(run.failed))
    return table


def run_json(run: Run) -> dict[str, object]:
    return {
        "scenario": run.scenario,
        "planner": run.planner,
        "model": run.settings.model,
        **({"sensing": run.settings.sensing.value} if run.settings.estimates else {}),
        "seed": run.settings.seed,
        "max_replans": run.settings.max_replans,
        "success": run.success,
        "ended": run.ended,
        "replans": run.replans,
        "executed": len(run.executed),
        "failed": run.failed,
        "assigned": run.assigned(),
        "succeeded": run.succeeded(),
        "makespan": run.makespan,
        "planner_time_s": round(run.planner_time_s, 6),
        "plans": [{"index": p.index, "reason": p.reason.value, "time": p.time, "why": p.why,
                   "cost": p.cost, **({"belief": p.belief} if p.belief else {}),
                   "actions": action_json(Plan(p.actions))} for p in run.plans],
        "actions": [{"plan": e.plan, "start": e.action.start, "end": e.action.end,
                     "name": e.action.name, "args": list(e.action.args), "agent": e.agent,
                     "outcome": e.outcome.value, "why": e.why} for e in run.executed],
        "state_changes": [{"time": c.time, "event": c.event, "sensed": c.sensed,
                           "replan": c.replan} for c in run.state_changes],
    }


# -- sweeps -------------------------------------------------------------------------


def _pair(values: Mapping[str, float] | tuple[float, ...], agents: list[str]) -> str:
    numbers = list(values) if isinstance(values, tuple) else [values[a] for a in agents]
    return "/".join(f"{v:.2f}" for v in numbers)


Humans = str | Sequence[str]
"""The human an experiment is about, or the humans (a team) its runs' events hit."""


def _humans(humans: Humans) -> list[str]:
    return [humans] if isinstance(humans, str) else list(humans)


def paper_agents(agents: list[str], humans: Humans) -> tuple[str, str]:
    """Whom the paper's human / robot pairs stand for in this scenario: the human, and its
    only other agent (with several, they are just "robot"); with several humans named,
    "humans" (all of them) and "others"."""
    named = _humans(humans)
    if len(named) > 1:
        return "humans", "others"
    others = [a for a in agents if a != named[0]]
    return named[0], others[0] if len(others) == 1 else "robot"


def _paper_success_ci(paper: PaperRow) -> list[float]:
    from hrcplan.sweep import wilson

    return wilson(round(paper.success_rate * PAPER_RUNS / 100), PAPER_RUNS)


def _paper_json(paper: PaperRow, pair: tuple[str, str]) -> dict[str, object]:
    """The paper's row of Table I, its pairs keyed by whom they stand for here."""
    return {"runs": PAPER_RUNS, "success_rate": paper.success_rate,
            "success_ci": _paper_success_ci(paper), "replans": paper.replans,
            "failed_pct": paper.failed_pct,
            "assigned_pct": dict(zip(pair, paper.assigned_pct, strict=True)),
            "succeeded_pct": dict(zip(pair, paper.succeeded_pct, strict=True))}


def table1_json(table: Mapping[str, Aggregate], agents: list[str], human: Humans,
                team: Mapping[str, TeamShares] | None = None) -> dict[str, object]:
    """Ours per case, with the paper's row beside (its pairs, human / robot, keyed by
    this scenario's ``human`` and its robot, or by "humans" and "others"); ``team``: how
    several humans shared the work, per case."""
    from hrcplan.experiments import PAPER_TABLE1, SENSING_OF_CASE

    pair = paper_agents(agents, human)
    out: dict[str, object] = {}
    for case, ours in table.items():
        paper = PAPER_TABLE1.get(case)
        shares = {"team": team[case].to_json()} if team else {}
        if paper is None:  # the extended cases are ours alone
            out[case] = {**ours.to_json(), **shares, "sensing": SENSING_OF_CASE[case[-1]]}
        else:
            out[case] = {**ours.to_json(), **shares, "paper": _paper_json(paper, pair)}
    return out


def _ci(value: float, interval: Sequence[float]) -> str:
    """A value and its 95% interval, e.g. ``97.50 [87.1-99.6]``."""
    return f"{value:.2f} [{interval[0]:.1f}-{interval[1]:.1f}]"


def table1_table(table: Mapping[str, Aggregate], agents: list[str], human: Humans,
                 team: Mapping[str, TeamShares] | None = None) -> Table:
    """Ours beside the paper's; the shares are the humans' first (the paper's H/R); with
    ``team``, the shares of the human each run's event hit, of the other humans named,
    and of them all (the paper's H)."""
    from rich.table import Table

    from hrcplan.experiments import PAPER_TABLE1, SENSING_OF_CASE

    named = _humans(human)
    order = sorted(agents, key=lambda a: named.index(a) if a in named else len(named))
    who = "/".join(order)
    runs = sorted({ours.runs for ours in table.values()})
    result = Table(title=f"Table I ({'/'.join(map(str, runs))} runs a case) beside the "
                   f"paper's ({PAPER_RUNS}, H/R); in %, [95% interval]", title_justify="left")
    shares = ("assigned struck/others/humans", "successful struck/others/humans") if team \
        else ()
    for column in ("case", "", "success %", "replans", "failed %", f"assigned {who}",
                   f"successful {who}", *shares):
        result.add_column(column, justify="left" if column in ("case", "") else "right",
                          overflow="fold")
    for case, ours in table.items():
        paper = PAPER_TABLE1.get(case)
        label = "ours" if paper else SENSING_OF_CASE[case[-1]]
        result.add_row(case, label, _ci(ours.success_rate, ours.success_ci),
                       _ci(ours.replans, ours.replans_ci),
                       _ci(ours.failed_pct, ours.failed_pct_ci),
                       _pair(ours.assigned_pct, order), _pair(ours.succeeded_pct, order),
                       *(_team_cells(team[case]) if team else ()),
                       end_section=paper is None)
        if paper is None:
            continue
        humans = (f"-/-/{paper.assigned_pct[0]:.2f}", f"-/-/{paper.succeeded_pct[0]:.2f}")
        result.add_row("", "paper", _ci(paper.success_rate, _paper_success_ci(paper)),
                       f"{paper.replans:.2f}", f"{paper.failed_pct:.2f}",
                       _pair(paper.assigned_pct, order), _pair(paper.succeeded_pct, order),
                       *(humans if team else ()), style="dim", end_section=True)
    return result


def _team_cells(shares: TeamShares) -> tuple[str, str]:
    """The struck human's, the other humans' and all the humans' shares, assigned and
    successful."""
    return (_pair((shares.struck_assigned_pct, shares.others_assigned_pct,
                   shares.team_assigned_pct), []),
            _pair((shares.struck_succeeded_pct, shares.others_succeeded_pct,
                   shares.team_succeeded_pct), []))


def table1_csv(table: Mapping[str, Aggregate], agents: list[str], human: Humans,
               team: Mapping[str, TeamShares] | None = None) -> str:
    """Ours and the paper's per case; an interval is two columns, ``_lo`` and ``_hi``;
    ``team``'s shares are columns ``team_...``."""
    from hrcplan.experiments import PAPER_TABLE1, SENSING_OF_CASE

    pair = paper_agents(agents, human)
    records: list[Mapping[str, object]] = []
    for case, ours in table.items():
        paper = PAPER_TABLE1.get(case)
        shares = {"team": _team_record(team[case])} if team else {}
        if paper is None:
            records.append({"case": case, "source": SENSING_OF_CASE[case[-1]],
                            **ours.to_json(), **shares})
            continue
        records.append({"case": case, "source": "ours", **ours.to_json(), **shares})
        records.append({"case": case, "source": "paper", **_paper_json(paper, pair)})
    return points_csv(records)


def _team_record(shares: TeamShares) -> dict[str, object]:
    """A team's shares as CSV columns take them (the humans' names are in the hits')."""
    return {k: v for k, v in shares.to_json().items() if k != "humans"}


def points_csv(points: Sequence[Mapping[str, object]]) -> str:
    """Points (as JSON) as CSV; per-agent maps become one column per agent, intervals two
    (lo, hi)."""
    from hrcplan.sweep import records_csv

    return records_csv([dict(_flat(point)) for point in points])


def levels_csv(slices: Sequence[Slice]) -> str:
    """levels.csv: one line a case, component and level (an interval is two columns)."""
    return points_csv([s.to_json() for s in slices])


def _flat(record: Mapping[str, object], prefix: str = "") -> Iterator[tuple[str, object]]:
    for key, value in record.items():
        if isinstance(value, dict):
            yield from _flat(value, f"{prefix}{key}_")
        elif isinstance(value, list):
            yield f"{prefix}{key}_lo", value[0]
            yield f"{prefix}{key}_hi", value[1]
        else:
            yield f"{prefix}{key}", value


def fig5_table(points: Sequence[Fig5Point], human: Humans) -> Table:
    """Per cost, the human's share (several: that of the human each run's event hit, and
    all the humans')."""
    from rich.table import Table

    named = _humans(human)
    team = len(named) > 1
    who = "the human hit" if team else named[0]
    table = Table(title=f"Figure 5: actions allocated to {who}", title_justify="left")
    for column in ("motivation cost", "runs", f"{who}'s share %", "after 1st replan %",
                   *([f"humans' share % ({', '.join(named)})"] if team else []),
                   "success % [95%]"):
        table.add_column(column, justify="right")
    for p in points:
        after = p.human_share_after_first_replan_pct
        humans = [f"{p.team_share_pct:.2f}"] if p.team_share_pct is not None else []
        table.add_row(f"{p.cost:g}", str(p.runs), _ci(p.human_share_pct, p.human_share_ci),
                      "-" if after is None else f"{after:.2f}", *humans,
                      _ci(p.success_rate, p.success_ci))
    return table


def points_table(points: Sequence[Point]) -> Table:
    """Per point, what it sets (a line each) and its Table I columns (all in points.csv)."""
    from rich.markup import escape
    from rich.table import Table

    runs = sorted({p.summary.runs for p in points})
    table = Table(title=f"Sweep: {'/'.join(map(str, runs))} runs a point; in %, "
                  "[95% interval]",
                  title_justify="left", show_lines=True)
    for column in ("point", "success", "replans", "failed", "assigned", "successful"):
        table.add_column(column, justify="left" if column == "point" else "right",
                         overflow="fold")
    for p in points:
        s = p.summary
        table.add_row(escape("\n".join(f"{k}={_cell(v)}" for k, v in p.setting)),
                      _ci(s.success_rate, s.success_ci), _ci(s.replans, s.replans_ci),
                      _ci(s.failed_pct, s.failed_pct_ci), escape(_cell(s.assigned_pct)),
                      escape(_cell(s.succeeded_pct)))
    return table


def _cell(value: object) -> str:
    if isinstance(value, dict):
        return "\n".join(f"{k} {v:.2f}" for k, v in value.items())
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def interaction_table(points: Sequence[InteractionPoint]) -> Table:
    """Reallocation alone against reallocation plus interaction, on the same draws."""
    from rich.table import Table

    table = Table(title="Interaction against reallocation (Table I's case-2 draws, with the "
                  "model); [95% interval]", title_justify="left")
    for column in ("arm", "runs", "success %", "makespan (successes)",
                   "human's share of successful actions %", "interactions a run"):
        table.add_column(column, justify="left" if column == "arm" else "right")
    for p in points:
        makespan = "-" if p.makespan is None else _ci(p.makespan, p.makespan_ci)
        table.add_row(p.arm, str(p.runs), _ci(p.success_rate, p.success_ci),
                      makespan, _ci(p.human_succeeded_pct, p.human_succeeded_ci),
                      f"{p.interactions:.2f}")
    return table


# -- hrcplan run -----------------------------------------------------------------


def command_note(command: Command) -> str | None:
    """A line for people about one of the controller's commands (None: not worth one)."""
    from hrcplan.messages import End, Error, Reason
    from hrcplan.messages import Plan as PlanCommand

    if isinstance(command, PlanCommand):
        title = "plan 0" if command.reason is Reason.INITIAL else \
            f"replan {command.index} at t={command.time:g} ({command.reason.value}: {command.why})"
        return f"{title}: {len(command.actions)} actions, cost {_num(command.cost)}"
    if isinstance(command, Error):
        return f"line {command.line} not used: {command.error}"
    if isinstance(command, End):
        return (f"t={command.time:g} {'SUCCESS' if command.success else 'FAILURE'}: "
                f"{command.why} (replans {command.replans}, executed {command.executed}, "
                f"failed {command.failed})")
    return None


# -- Table I's science: paired comparisons, time, breakdowns -----------------------------


def _p(value: object) -> str:
    return f"{value:.2g}" if isinstance(value, float) else "-"


def _diff(value: float, interval: Sequence[float]) -> str:
    """A difference and its 95% interval, e.g. ``-1.12 [-1.8, -0.4]``."""
    return f"{value:+.2f} [{interval[0]:.1f}, {interval[1]:.1f}]"


def paired_table(data: Mapping[str, Mapping[str, Any]]) -> Table:
    """Each model case against its a case on the same draws (``data``: table1.json's
    cases with their ``paired``)."""
    from rich.table import Table

    table = Table(title="Paired on the same draws (model - baseline); success counts both / "
                  "model only / baseline only / neither; [95% interval]",
                  title_justify="left")
    for column in ("case", "vs", "counts", "McNemar p", "success % diff", "replans diff",
                   "failed % diff", "humans' assigned % diff", "makespan diff"):
        table.add_column(column, justify="left" if column in ("case", "vs") else "right",
                         overflow="fold")
    for case, values in data.items():
        p = values.get("paired")
        if p is None:
            continue
        table.add_row(case, str(p["against"]),
                      "/".join(str(p[k]) for k in ("both", "model_only", "baseline_only",
                                                   "neither")),
                      _p(p["mcnemar_p"]), _diff(p["success_diff"], p["success_diff_ci"]),
                      _diff(p["replans_diff"], p["replans_diff_ci"]),
                      _diff(p["failed_pct_diff"], p["failed_pct_diff_ci"]),
                      _diff(p["human_assigned_pct_diff"], p["human_assigned_pct_diff_ci"]),
                      _diff(p["makespan_diff"], p["makespan_diff_ci"]))
    return table


def timing_table(data: Mapping[str, Mapping[str, Any]], agents: list[str]) -> Table:
    """Per case: Fisher's p against the paper's rate, the makespan (all runs, successful
    ones) and each agent's idle time, with 95% intervals."""
    from rich.table import Table

    table = Table(title="Time (simulated) and the paper's rate: Fisher's exact p of our "
                  f"success rate against the paper's {PAPER_RUNS} runs", title_justify="left")
    for column in ("case", "vs paper p", "makespan", "makespan of successes",
                   *(f"{a} idle" for a in agents)):
        table.add_column(column, justify="left" if column == "case" else "right",
                         overflow="fold")
    for case, values in data.items():
        t, vs = values["timing"], values.get("vs_paper")
        success = "-" if t["makespan_successes"] is None else \
            _ci(t["makespan_successes"], t["makespan_successes_ci"])
        table.add_row(case, _p(vs["fisher_p"]) if isinstance(vs, dict) else "-",
                      _ci(t["makespan"], t["makespan_ci"]), success,
                      *(_ci(t["idle"][a], t["idle_ci"][a]) for a in agents))
    return table


def breakdown_table(slices: Sequence[Slice], by: str) -> Table:
    """Table I's cases broken down by the draws' ``by`` (level, component or window)."""
    from rich.table import Table

    table = Table(title=f"Table I by the drawn {by}; the humans' shares in %, pooled over "
                  "runs", title_justify="left")
    for column in ("case", by, "runs", "success % [95%]", "replans", "failed %",
                   "humans' assigned %", "humans' successful %", "makespan"):
        table.add_column(column, justify="left" if column in ("case", by) else "right")
    last = None
    for s in slices:
        label = dict(s.label)[by]
        table.add_row(s.case if s.case != last else "",
                      f"{label:g}" if isinstance(label, float) else str(label),
                      str(s.runs), _ci(s.success_rate, s.success_ci), f"{s.replans:.2f}",
                      f"{s.failed_pct:.2f}", f"{s.human_assigned_pct:.2f}",
                      f"{s.human_succeeded_pct:.2f}", f"{s.makespan:.1f}")
        last = s.case
    return table
