"""Simulating execution: the plan controller and the simulated world, in one process.

The controller (hrcplan.controller) makes every decision: dispatching,
waiting for running actions, cancelling, replanning; the simulated world
(hrcplan.worlds.simulated) decides outcomes, applies effects, fires the
timeline and has agents put things down. They talk through the same messages
as ``hrcplan run`` and its JSON-lines protocol, on the virtual clock.
"""

from __future__ import annotations

import math

from hrcplan.controller import DEFAULT_MAX_REPLANS, Controller, Run, Settings
from hrcplan.domain import Domain
from hrcplan.live import drive
from hrcplan.messages import Outcome, Reason
from hrcplan.pipeline import Planner
from hrcplan.record import Executed, PlanRecord, StateChange
from hrcplan.scenario import Scenario
from hrcplan.sensing import Sensing
from hrcplan.timeline import Timeline
from hrcplan.worlds.simulated import Cause, DurationNoise, SimulatedWorld, success_probability

__all__ = ["DEFAULT_MAX_REPLANS", "Cause", "DurationNoise", "Executed", "Outcome", "PlanRecord",
           "Reason", "Run", "Sensing", "Settings", "StateChange", "simulate",
           "success_probability"]


def simulate(scenario: Scenario, timeline: Timeline, planner: Planner, settings: Settings,
             domain: Domain | None = None, durations: DurationNoise | None = None) -> Run:
    """Simulate executing the scenario's task under the plan controller, which asks
    ``planner`` for its plans; ``domain`` is the scenario's, read and checked (default:
    read now); ``durations``: how the actions' durations vary (default: as planned).
    """
    # The simulated world's events are checked where they are made (timeline files, the
    # experiments), and Figure 5 raises a cost beyond max_cost on purpose.
    # The simulated world's state reports are the true state: an estimating controller
    # must not read them, and a noisy one gets them through the world's sensor.
    controller = Controller(scenario, planner, settings, max_value=math.inf,
                            observed_states=False, domain=domain, announce=False)
    sensor = settings.sensor if settings.sensing is Sensing.NOISY else None
    drive(controller, SimulatedWorld(scenario, timeline, settings.seed, sensor,
                                     domain=controller.domain, durations=durations))
    return controller.result()
