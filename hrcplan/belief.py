"""How the controller comes to know the agents' state: one strategy a sensing mode.

- ``perfect`` (with the model, the paper's assumption): the state the world
  reports is the state.
- ``none`` (the baseline): the planner keeps the nominal state; reports are
  recorded, not sensed.
- ``estimated``: a belief per human from the outcomes of its actions
  (hrcplan.estimator), and from the world's reports if they are observations.
- ``noisy``: the world's reports are a noisy sensor's readings, filtered
  (hrcplan.sensor).

Either of the last two replans on a change of belief beyond its dead band.
"""

from __future__ import annotations

from dataclasses import dataclass

from hrcplan.estimator import Estimator, EstimatorSettings
from hrcplan.messages import State
from hrcplan.scenario import AgentKind, AgentState, Scenario, StateModel
from hrcplan.sensing import Sensing, SensorModel
from hrcplan.sensor import Reading, ReadingFilter
from hrcplan.timeline import Change


@dataclass(frozen=True)
class Sensed:
    """What a state report told the controller.

    ``sensed``: it saw the report; ``trigger``: a change worth a replan, as the
    replan's cause says it (None: none); ``why``: the report as the run records
    it; ``quiet``: recorded only if it made a replan (a periodic reading).
    """

    sensed: bool
    trigger: str | None
    why: str
    quiet: bool = False


class Belief:
    """The agents' state as the controller believes it (the nominal state: ``none``)."""

    estimates = False
    """The state is estimated or filtered, not taken as reported."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.sensed = scenario.state
        self.trace: list[tuple[float, StateModel]] = []
        """Estimated or noisy sensing: the state to plan with, at each plan and update."""

    def state(self) -> StateModel:
        """The state to plan with."""
        return self.sensed

    def report(self, event: State, changes: tuple[Change, ...], new: AgentState,
               time: float, why: str) -> Sensed:
        """The world reported ``changes`` of ``event.agent``'s state (``new`` if true)."""
        return Sensed(False, None, why)

    def outcome(self, agent: str, location: str, success: bool, time: float) -> None:
        """A human's action at ``location`` ended so."""

    def expect(self, agent: str, function: str, location: str | None, value: float) -> None:
        """An interaction succeeded: the plan expects ``agent``'s ``function`` at ``value``."""

    def settled(self) -> str | None:
        """After an action's end and its expected effects: a change of belief worth a
        replan, described (None: none)."""
        return None

    def plan_made(self, state: StateModel, time: float) -> None:
        """A plan was made with ``state``."""
        if self.estimates:
            self.trace.append((time, state))

    def describe(self, human: str) -> str:
        """More of the belief about ``human`` than its values, for a plan's record."""
        return ""

    def record(self, state: StateModel) -> str:
        """What a plan's record shows of the humans' state it was made with: nothing
        unless that state is estimated or filtered."""
        if not self.estimates:
            return ""
        parts = []
        for human in (a.name for a in self.scenario.agents if a.kind is AgentKind.HUMAN):
            s = state.of(human)
            capacity = ", ".join(f"{loc} {v:g}" for loc, v in s.capacities(
                self.scenario.locations))
            parts.append(f"{human}: knowledge {s.knowledge:g}, motivation {s.motivation:g}, "
                         f"capacity {capacity}{self.describe(human)}")
        return "; ".join(parts)


class Perfect(Belief):
    """The state the world reports is the state (the paper's assumption)."""

    def report(self, event: State, changes: tuple[Change, ...], new: AgentState,
               time: float, why: str) -> Sensed:
        old = self.sensed.of(event.agent)
        self.sensed = self.sensed.with_agent(event.agent, new)
        return Sensed(True, why if new != old else None, why)

    def expect(self, agent: str, function: str, location: str | None, value: float) -> None:
        old = self.sensed.of(agent)
        self.sensed = self.sensed.with_agent(agent, old.with_component(function, value,
                                                                       location))


class Estimated(Belief):
    """A belief per human from its actions' outcomes (and reports that are observations)."""

    estimates = True

    def __init__(self, scenario: Scenario, humans: tuple[str, ...], estimator: Estimator,
                 observed_states: bool) -> None:
        super().__init__(scenario)
        self.estimator, self.humans, self.observed_states = estimator, humans, observed_states

    def state(self) -> StateModel:
        return self.estimator.state()

    def report(self, event: State, changes: tuple[Change, ...], new: AgentState,
               time: float, why: str) -> Sensed:
        sensed = self.observed_states and event.agent in self.estimator.beliefs
        if sensed:
            for change in changes:
                self.estimator.observe_value(event.agent, change.component, change.location,
                                             change.value)
        trigger = self.estimator.trigger() if sensed else None
        return Sensed(sensed, why if trigger is not None else None, why)

    def outcome(self, agent: str, location: str, success: bool, time: float) -> None:
        if agent in self.humans:
            self.estimator.observe(agent, location, success)
            self.trace.append((time, self.estimator.state()))

    def expect(self, agent: str, function: str, location: str | None, value: float) -> None:
        self.estimator.expect(agent, function, location)

    def settled(self) -> str | None:
        return self.estimator.trigger()

    def plan_made(self, state: StateModel, time: float) -> None:
        self.estimator.plan_made(state)
        super().plan_made(state, time)

    def describe(self, human: str) -> str:
        return f" ({self.estimator.describe(human)})"


class Noisy(Belief):
    """The world's reports are a noisy sensor's readings, filtered."""

    estimates = True

    def __init__(self, scenario: Scenario, readings: ReadingFilter) -> None:
        super().__init__(scenario)
        self.filter = readings

    def state(self) -> StateModel:
        return self.filter.state()

    def report(self, event: State, changes: tuple[Change, ...], new: AgentState,
               time: float, why: str) -> Sensed:
        self.filter.add(Reading.of(event.agent, time, changes, self.scenario.locations))
        self.trace.append((time, self.filter.state()))
        trigger = self.filter.trigger()
        return Sensed(True, (event.why or trigger) if trigger is not None else None,
                      why if event.why else trigger or why, quiet=not event.why)

    def expect(self, agent: str, function: str, location: str | None, value: float) -> None:
        self.filter.expect(agent, (function, location), value)

    def plan_made(self, state: StateModel, time: float) -> None:
        self.filter.plan_made()
        super().plan_made(state, time)


def belief_for(sensing: Sensing, scenario: Scenario, estimator: EstimatorSettings,
               sensor: SensorModel, observed_states: bool) -> Belief:
    """The strategy of ``sensing``, chosen once for a run. ``observed_states``: with
    estimated sensing, the world's state reports are observations (False: they are the
    true state, which it must not see); ``sensor``: what the noisy filter assumes."""
    if sensing is Sensing.PERFECT:
        return Perfect(scenario)
    if sensing is Sensing.ESTIMATED:
        humans = tuple(a.name for a in scenario.agents if a.kind is AgentKind.HUMAN)
        return Estimated(scenario, humans, Estimator(scenario.state, humans, scenario.locations,
                                                     estimator), observed_states)
    if sensing is Sensing.NOISY:
        return Noisy(scenario, ReadingFilter(scenario.state, tuple(a.name for a in scenario.agents),
                                             scenario.locations, sensor))
    return Belief(scenario)
