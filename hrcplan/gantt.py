"""Gantt charts of simulated runs: one lane per agent, outcomes coloured, replans marked."""

from __future__ import annotations

import io
from pathlib import Path

from hrcplan.files import write_whole
from hrcplan.simulate import Outcome, Run

COLOURS = {Outcome.SUCCEEDED: "#4c9a5b", Outcome.FAILED: "#c8453a"}


def draw_gantt(run: Run, path: Path) -> None:
    """Write the run as a PNG (whole or not at all)."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt
    from matplotlib.patches import Patch

    lanes = list(reversed(run.agents))
    fig, ax = plt.subplots(figsize=(11, 1.2 + 0.9 * len(lanes)))
    for done in run.executed:
        a = done.action
        y = lanes.index(done.agent)
        width = max(a.duration, 0.5)  # an action that failed at its start is a sliver
        ax.barh(y, width, left=a.start, height=0.6, color=COLOURS[done.outcome],
                edgecolor="black", linewidth=0.5)
        short = width < 25  # room for the action's name only, written upwards
        label = a.name if short else " ".join((a.name, *a.args[1:]))
        ax.text(a.start + width / 2, y, label, ha="center", va="center", fontsize=7,
                rotation=90 if short else 0, color="white")
    for plan in run.plans[1:]:
        ax.axvline(plan.time, color="#444444", linestyle="--", linewidth=1)
        ax.text(plan.time, len(lanes) - 0.45, f" replan {plan.index}\n {plan.reason.value}",
                fontsize=7, va="top")
    ax.set_yticks(range(len(lanes)), lanes)
    ax.set_ylim(-0.6, len(lanes) - 0.2)
    ax.set_xlabel("simulated time")
    mode = "with model" if run.settings.model else "without model"
    result = "success" if run.success else "failure"
    ax.set_title(f"{run.scenario} ({mode}, seed {run.settings.seed}): {result}, "
                 f"{run.replans} replans")
    ax.legend(handles=[Patch(color=c, label=o.value) for o, c in COLOURS.items()],
              loc="lower right", fontsize=7)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=120)
    plt.close(fig)
    write_whole(path, buffer.getvalue())
