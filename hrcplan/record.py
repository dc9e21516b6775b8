"""What a run's record keeps: the actions it executed, the changes it was told of, and
the plans it made (hrcplan.controller.Run holds them)."""

from __future__ import annotations

from dataclasses import dataclass

from hrcplan.messages import Outcome, Reason
from hrcplan.plan import PlanAction


@dataclass(frozen=True)
class Executed:
    """An action that was dispatched, and how it ended."""

    plan: int
    action: PlanAction  # in the world's time, as it ran
    outcome: Outcome
    why: str
    forecast: float | None = None
    """An action that ended later than planned (on the wall clock, by more than its
    ``on_time``): when its plan is then forecast to end."""

    @property
    def agent(self) -> str:
        return self.action.agent


@dataclass(frozen=True)
class StateChange:
    """A reported change of an agent's state, or of the world (facts observed).

    ``sensed``: the controller took it in (its sensing, hrcplan.belief, took a
    state report in; any world change); ``replan``: it made the controller replan
    (a sensed change while no replan was already due).
    """

    time: float
    event: str
    sensed: bool
    replan: bool


@dataclass(frozen=True)
class PlanRecord:
    """A plan the controller made, with its actions in the world's time."""

    index: int
    reason: Reason
    time: float
    why: str
    actions: tuple[PlanAction, ...]
    cost: float
    planner_time_s: float
    belief: str = ""
    """With estimated or noisy sensing: the humans' state the plan was made with."""
    dispatch: str = ""
    """Why the plan was dispatched by its timetable although links were asked for."""
