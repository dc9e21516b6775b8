"""Gantt charts: one lane per agent; a run's actions coloured by outcome, replans marked."""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path

from hrcplan.files import write_whole
from hrcplan.plan import Plan, PlanAction
from hrcplan.simulate import Outcome, Run

COLOURS = {Outcome.SUCCEEDED: "#4c9a5b", Outcome.FAILED: "#c8453a"}
PLANNED = "#4a78b0"


def draw_run(run: Run, path: Path) -> None:
    """Write a simulated run as a PNG (whole or not at all)."""
    mode = "with model" if run.settings.model else "without model"
    result = "success" if run.success else "failure"
    _draw(run.agents, [(e.action, COLOURS[e.outcome]) for e in run.executed],
          [(p.time, f" replan {p.index}\n {p.reason.value}") for p in run.plans[1:]],
          {o.value: c for o, c in COLOURS.items()},
          f"{run.scenario} ({mode}, seed {run.settings.seed}): {result}, "
          f"{run.replans} replans", path)


def draw_plan(plan: Plan, agents: Sequence[str], title: str, path: Path) -> None:
    """Write a plan as a PNG (whole or not at all)."""
    _draw(agents, [(a, PLANNED) for a in plan.actions], [], {}, title, path)


def _draw(agents: Sequence[str], bars: Sequence[tuple[PlanAction, str]],
          marks: Sequence[tuple[float, str]], legend: dict[str, str], title: str,
          path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt
    from matplotlib.patches import Patch

    lanes = list(reversed(agents))
    fig, ax = plt.subplots(figsize=(11, 1.2 + 0.9 * len(lanes)))
    for action, colour in bars:
        y = lanes.index(action.agent)
        width = max(action.duration, 0.5)  # an action that failed at its start is a sliver
        ax.barh(y, width, left=action.start, height=0.6, color=colour, edgecolor="black",
                linewidth=0.5)
        short = width < 25  # room for the action's name only, written upwards
        label = action.name if short else " ".join((action.name, *action.args[1:]))
        ax.text(action.start + width / 2, y, label, ha="center", va="center", fontsize=7,
                rotation=90 if short else 0, color="white")
    for time, text in marks:
        ax.axvline(time, color="#444444", linestyle="--", linewidth=1)
        ax.text(time, len(lanes) - 0.45, text, fontsize=7, va="top")
    ax.set_yticks(range(len(lanes)), lanes)
    ax.set_ylim(-0.6, len(lanes) - 0.2)
    ax.set_xlabel("simulated time" if marks or legend else "time")
    ax.set_title(title)
    if legend:
        ax.legend(handles=[Patch(color=c, label=n) for n, c in legend.items()],
                  loc="lower right", fontsize=7)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=120)
    plt.close(fig)
    write_whole(path, buffer.getvalue())
