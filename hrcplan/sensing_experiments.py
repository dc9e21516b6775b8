"""The experiments on sensing and interaction, beside the paper's (hrcplan.experiments).

- **Sensor sweep**: case 2's draws (Table I) under noisy sensing, the
  sensor's sigma varied at the default delay and the delay at the default
  sigma; success and replans per point; and the estimator's error over time
  in one case-2 run.
- **Interaction comparison**: case 2's draws, with the model, in the paper's
  domain (reallocation alone) and in ``paper-interact`` (reallocation plus
  encourage and explain).
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

from hrcplan.experiments import case_draw, human_of
from hrcplan.files import write_whole
from hrcplan.scenario import load_scenario
from hrcplan.sensing import Sensing, SensorModel
from hrcplan.sensor import keys, value_of
from hrcplan.sweep import Inputs, Row, RunSpec, grouped, summarize, wilson
from hrcplan.sweep.stats import Interval, Point, Ratio, bootstrap

SIGMAS = (0.0, 0.5, 1.0, 2.0, 3.0)
DELAYS = (0.0, 5.0, 10.0, 20.0, 40.0)
INTERACTION_SEED = "hrcplan/bootstrap/interaction"


def sensor_specs(scenario_path: Path, runs: int, seed: int, planner: str,
                 timeout_s: float) -> list[RunSpec]:
    """Case 2's draws under noisy sensing: each sigma at the default delay, each delay at
    the default sigma (the default sensor is in both series, run once)."""
    inputs = Inputs.load(scenario_path)
    default = SensorModel()
    points = [("sigma", s, (("sigma", s),)) for s in SIGMAS]
    points += [("delay", d, (("delay", d),)) for d in DELAYS if d != default.delay]
    specs = []
    for axis, value, sensor in points:
        group = "default" if value == getattr(default, axis) else f"{axis}={value:g}"
        for i in range(runs):
            event, run_seed = case_draw(2, inputs.scenario, seed, i)
            specs.append(RunSpec(
                key=f"{group}/{i:04d}", group=group, scenario=str(scenario_path.resolve()),
                seed=run_seed, planner=planner, planner_seed=seed, timeout_s=timeout_s,
                events=(event,), sensing=Sensing.NOISY.value,
                sensor=sensor if group != "default" else (),
                params=(("sigma", float(sensor[0][1]) if axis == "sigma" else default.sigma),
                        ("delay", float(sensor[0][1]) if axis == "delay" else default.delay)),
                inputs=inputs))
    return specs


def sensor_points(rows: Sequence[Row], agents: Sequence[str]) -> list[Point]:
    """Per sensor: its sigma and delay, then Table I's columns over its runs."""
    return [Point((("sigma", members[0].number("sigma")), ("delay", members[0].number("delay"))),
                  summarize([r.tally for r in members], agents))
            for members in grouped(rows).values()]


def estimator_error(scenario_path: Path, seed: int, planner: str, timeout_s: float,
                    sensing: Sensing) -> list[tuple[float, float]]:
    """One case-2 run (the first draw whose level is at least half max_cost): after each
    update of the belief (estimated) or estimate (noisy), the mean absolute error of the
    human's state to plan with against the true state, over its components."""
    from hrcplan.controller import Controller, Settings
    from hrcplan.live import drive
    from hrcplan.pipeline import planner_named
    from hrcplan.planners import Options
    from hrcplan.timeline import Timeline
    from hrcplan.worlds.simulated import SimulatedWorld

    scenario = load_scenario(scenario_path)
    human, top = human_of(scenario), scenario.state.max_cost
    i = 0
    while (draw := case_draw(2, scenario, seed, i))[0].changes[0].value < top / 2:
        i += 1
    event, run_seed = draw
    true = event.apply(scenario.state.of(human))
    settings = Settings(seed=run_seed, sensing=sensing)
    controller = Controller(scenario, planner_named(planner, Options(timeout_s=timeout_s,
                                                                     seed=seed)),
                            settings, observed_states=False)
    drive(controller, SimulatedWorld(scenario, Timeline((event,)), run_seed,
                                     settings.sensor if sensing is Sensing.NOISY else None))
    names = keys(scenario.locations)
    points = []
    for time, state in controller.trace:
        believed = state.of(human)
        error = sum(abs(value_of(believed, k) - value_of(true, k)) for k in names) / len(names)
        points.append((time, round(error, 4)))
    return points


def draw_sensing(points: Sequence[Point], errors: dict[str, list[tuple[float, float]]],
                 path: Path) -> None:
    """Success and replans against sigma and delay; the estimators' error over time."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    default = SensorModel()
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    for ax, axis, other in ((axes[0], "sigma", "delay"), (axes[1], "delay", "sigma")):
        series = sorted((p for p in points if p.number(other) == getattr(default, other)),
                        key=lambda p: p.number(axis))
        xs = [p.number(axis) for p in series]
        ax.plot(xs, [p.summary.success_rate for p in series], marker="o", label="success %")
        ax.fill_between(xs, [p.summary.success_ci[0] for p in series],
                        [p.summary.success_ci[1] for p in series], alpha=0.15)
        ax.set_xlabel(f"sensor {axis}" + (" (time units)" if axis == "delay" else ""))
        ax.set_ylabel("success % [95%]")
        ax.set_ylim(0, 102)
        twin = ax.twinx()
        twin.plot(xs, [p.summary.replans for p in series], marker="s", linestyle="--",
                  color="tab:red", label="replans")
        twin.set_ylabel("mean replans", color="tab:red")
        twin.set_ylim(0, 5)
        ax.set_title(f"noisy sensing, {other} {getattr(default, other):g}")
        ax.grid(alpha=0.3)
    for name, trace in errors.items():
        if trace:
            axes[2].step([t for t, _ in trace], [e for _, e in trace], where="post",
                         marker=".", label=name)
    axes[2].set_xlabel("time")
    axes[2].set_ylabel("mean |planned - true| of the human's state")
    axes[2].set_title("the controller's error in a case-2 run")
    axes[2].grid(alpha=0.3)
    axes[2].legend()
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110, metadata={"Software": None})
    plt.close(fig)
    write_whole(path, buffer.getvalue())


def interaction_specs(paper: Path, interact: Path, runs: int, seed: int, planner: str,
                      timeout_s: float) -> list[RunSpec]:
    """Case 2's draws with the model: reallocation alone (the paper's domain) and
    reallocation plus interaction (``paper-interact``), run for run the same draws."""
    arms = {"reallocation": Inputs.load(paper), "interaction": Inputs.load(interact)}
    specs = []
    for i in range(runs):
        event, run_seed = case_draw(2, arms["reallocation"].scenario, seed, i)
        for group, path in (("reallocation", paper), ("interaction", interact)):
            specs.append(RunSpec(
                key=f"{group}/{i:04d}", group=group, scenario=str(path.resolve()),
                seed=run_seed, planner=planner, planner_seed=seed, timeout_s=timeout_s,
                events=(event,), inputs=arms[group]))
    return specs


@dataclass(frozen=True)
class InteractionPoint:
    """An arm of the interaction comparison, over its runs."""

    arm: str
    runs: int
    success_rate: float
    success_ci: Interval
    makespan: float | None
    """The mean makespan of the successful runs (None: none succeeded)."""
    makespan_ci: Interval
    human_succeeded_pct: float
    """The human's share of the successful actions (interactions are the robot's)."""
    human_succeeded_ci: Interval
    interactions: float
    """Interactions a run."""

    def to_json(self) -> dict[str, object]:
        return asdict(self)


def interaction_points(rows: Sequence[Row], human: str) -> list[InteractionPoint]:
    """Per arm: success, makespan of the successful runs, the human's share of the
    successful actions, and interactions per run; intervals from a bootstrap of the
    arm's runs (each from the same seed)."""
    points = []
    for group, members in grouped(rows).items():
        won = [r for r in members if r.tally.success]
        makespans = [float(r.makespan) for r in won]
        human_ok = [float(r.tally.succeeded.get(human, 0)) for r in members]
        all_ok = [float(sum(r.tally.succeeded.values())) for r in members]
        total = sum(all_ok)
        mean = Ratio(makespans, [1.0] * len(makespans))
        share = Ratio(human_ok, all_ok, 100.0)
        points.append(InteractionPoint(
            arm=group, runs=len(members),
            success_rate=round(100.0 * len(won) / len(members), 2),
            success_ci=wilson(len(won), len(members)),
            makespan=round(sum(makespans) / len(makespans), 2) if makespans else None,
            makespan_ci=bootstrap({"x": mean}, len(makespans), INTERACTION_SEED)["x"],
            human_succeeded_pct=round(100.0 * sum(human_ok) / total, 2) if total else 0.0,
            human_succeeded_ci=bootstrap({"x": share}, len(members), INTERACTION_SEED)["x"],
            interactions=round(sum(r.interactions or 0 for r in members) / len(members), 2),
        ))
    return points
