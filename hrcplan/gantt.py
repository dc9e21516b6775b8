"""Gantt charts: one lane per agent; a run's actions coloured by outcome, replans and
state changes marked. PNG for screens, SVG and PDF (vector) for papers."""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hrcplan.files import CHART_FORMATS, write_whole
from hrcplan.plan import Plan, PlanAction
from hrcplan.simulate import Outcome, Run

COLOURS = {Outcome.SUCCEEDED: "#4c9a5b", Outcome.FAILED: "#c8453a"}
PLANNED = "#4a78b0"
CHANGE = "#d08a1e"
TIME_LABEL = "time (s)"  # domain durations are seconds, as ROSPlan dispatches them
FONT = 7


def draw_run(run: Run, path: Path) -> None:
    """Write a simulated run as a chart (whole or not at all)."""
    mode = "with model" if run.settings.model else "without model"
    result = "success" if run.success else "failure"
    replans = f"{run.replans} replan{'' if run.replans == 1 else 's'}"
    changes = [(c.time, c.event.split(" (")[0]) for c in run.state_changes if c.time > 0]
    _draw(run.agents, [(e.action, COLOURS[e.outcome]) for e in run.executed],
          [(p.time, f"replan {p.index}: {p.reason.value}") for p in run.plans[1:]], changes,
          {o.value: c for o, c in COLOURS.items()},
          f"{run.scenario} ({mode}, seed {run.settings.seed}): {result}, {replans}", path)


def draw_plan(plan: Plan, agents: Sequence[str], title: str, path: Path) -> None:
    """Write a plan as a chart (whole or not at all)."""
    _draw(agents, [(a, PLANNED) for a in plan.actions], [], [], {}, title, path)


def _draw(agents: Sequence[str], bars: Sequence[tuple[PlanAction, str]],
          marks: Sequence[tuple[float, str]], changes: Sequence[tuple[float, str]],
          legend: dict[str, str], title: str, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    matplotlib.rcParams["svg.hashsalt"] = "hrcplan"  # the same SVG ids on every run
    matplotlib.rcParams["svg.fonttype"] = "none"  # text stays text: editable in a paper
    from matplotlib import pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    lanes = list(reversed(agents))
    end = max([a.end for a, _ in bars] + [t for t, _ in (*marks, *changes)] + [1.0])
    fig, ax = plt.subplots(figsize=(11, 1.6 + 0.9 * len(lanes)))
    ax.set_xlim(0, end * 1.02)
    ax.set_ylim(-0.6, len(lanes) - 0.2)
    ax.set_yticks(range(len(lanes)), lanes)
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    for action, colour in bars:
        y = lanes.index(action.agent)
        width = max(action.duration, end / 400)  # an action that failed at its start: a sliver
        ax.barh(y, width, left=action.start, height=0.6, color=colour, edgecolor="black",
                linewidth=0.5)
        _label(ax, renderer, action, width, y)
    for time, text in marks:
        ax.axvline(time, color="#444444", linestyle="--", linewidth=1)
        ax.text(time, len(lanes) - 0.25, f" {text}", fontsize=FONT, va="top")
    for i, (time, text) in enumerate(changes):
        ax.axvline(time, color=CHANGE, linestyle=":", linewidth=1.2)
        ax.text(time, -0.55 + 0.18 * (i % 2), f" {text}", fontsize=FONT, va="bottom",
                color=CHANGE)
    ax.set_xlabel(TIME_LABEL)
    ax.set_title(title)
    handles: list[Any] = [Patch(color=c, label=n) for n, c in legend.items()]
    if marks:
        handles.append(Line2D([], [], color="#444444", linestyle="--", label="replan"))
    if changes:
        handles.append(Line2D([], [], color=CHANGE, linestyle=":", label="state change"))
    if handles:  # beside the lanes, where it hides no bar
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.005, 1),
                  fontsize=FONT, frameon=False)
    fig.tight_layout()
    buffer = io.BytesIO()
    kind = CHART_FORMATS.get(path.suffix.lower(), "png")
    metadata = {"png": {"Software": None}, "svg": {"Date": None},
                "pdf": {"CreationDate": None}}[kind]
    fig.savefig(buffer, format=kind, dpi=150, metadata=metadata)
    plt.close(fig)
    write_whole(path, buffer.getvalue())


def _label(ax: Any, renderer: Any, action: PlanAction, width: float, y: float) -> None:
    """Name the action inside its bar: the longest label that fits, across, then upwards.

    A grasp or a put keeps the object it handles (its second argument) as long
    as any text fits; the action's name alone is the last resort.
    """
    objects = action.args[1:]
    across = [" ".join((action.name, *objects))]
    upwards = [" ".join((action.name, *objects[:1])), action.name]
    left, right = ax.transData.transform([(action.start, y - 0.3), (action.start + width,
                                                                      y + 0.3)])
    room_x, room_y = right[0] - left[0] - 3, right[1] - left[1] - 3
    centre = action.start + width / 2
    for text, rotation in [*((t, 0) for t in across), *((t, 90) for t in upwards)]:
        label = ax.text(centre, y, text, ha="center", va="center", fontsize=FONT,
                        rotation=rotation, color="white")
        box = label.get_window_extent(renderer)
        if box.width <= room_x and box.height <= room_y:
            return
        label.remove()
    ax.text(centre, y, action.name, ha="center", va="center", fontsize=FONT - 2, rotation=90,
            color="white", clip_on=True)
