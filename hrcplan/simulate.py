"""Execution in simulated time, and the plan controller that replans.

A discrete-event simulation: no sleeping, time jumps from one action start or
end (or timeline event) to the next. Each agent runs its actions of the
current plan in order, concurrently with the others; what an action needs and
does comes from the domain file (at start, over all, at end). Planning takes
no simulated time.

Outcome model (the paper's): robot actions always succeed; a human action
fails only through the run's failure causes. A cause is a state component
that a timeline event set (knowledge, motivation, or capacity everywhere or
at one location); a human action succeeds with probability the product, over
the causes that bear on it, of (1 - v/M) for the cause's true value v, M =
max_cost. The scenario's nominal values are costs the planner weighs, not
failures the world draws: with no event, every human action succeeds (the
paper's Fig. 4A), and a component set to level L fails an action with
probability exactly L/M. An action whose conditions do not hold when due
fails too. A failed action changes nothing in the world. All randomness
comes from one generator seeded with the run's seed.

The controller: with the model, sensing is perfect, so a change of the true
state is a sensed change; the controller then dispatches nothing more, waits
for the running actions (the robot's current one, and the human's if under
way) to end, and replans from the world as it is with the new costs. Without
the model the planner always sees the nominal state and a replan happens only
after a failure. Changes of the world (an agent putting down what it holds)
are seen by both controllers, as a knowledge base would see them; only the
agents' state is the model's. A failure, or a world change, triggers a
replan in both modes.
"""

from __future__ import annotations

import heapq
import random
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field
from enum import Enum
from functools import cache
from pathlib import Path

from hrcplan.cache import PlanCache
from hrcplan.domain import GroundAction
from hrcplan.errors import (
    InvalidPlan,
    PlannerCrashed,
    PlannerTimeout,
    PlanParseError,
    Unsolvable,
)
from hrcplan.estimator import Estimator, EstimatorSettings
from hrcplan.pipeline import scenario_domain, solve
from hrcplan.plan import PlanAction
from hrcplan.planners import Adapter, Options
from hrcplan.scenario import AgentKind, AgentState, Atom, Scenario, StateModel
from hrcplan.sensor import Reading, ReadingFilter, Sensor, SensorModel
from hrcplan.timeline import Event, Timeline
from hrcplan.twin import StateEffect, read_durative, state_effects

DEFAULT_MAX_REPLANS = 5
INTERACTION_SUCCESS = 0.8
"""The probability that an action with a numeric effect on an agent's state (an
interaction: encourage, explain) succeeds; only then does its effect apply."""
NO_PLAN = (Unsolvable, PlannerTimeout, PlannerCrashed, PlanParseError, InvalidPlan)
"""Planner outcomes that end a run as a failure rather than stop the program."""


class Reason(str, Enum):
    """Why a plan was made."""

    INITIAL = "initial"
    STATE_CHANGE = "state-change"
    WORLD_CHANGE = "world-change"
    FAILURE = "failure"


class Sensing(str, Enum):
    """How the controller learns the agents' state (see the README's Sensing)."""

    PERFECT = "perfect"
    """The true state, the paper's assumption (the model on)."""
    NONE = "none"
    """The nominal state always (the baseline, ``--no-model``)."""
    ESTIMATED = "estimated"
    """A belief from the outcomes of the dispatched actions (hrcplan.estimator)."""
    NOISY = "noisy"
    """The true state through a sensor (hrcplan.sensor)."""


class Outcome(str, Enum):
    SUCCEEDED = "succeeded"
    FAILED = "failed"


@dataclass(frozen=True)
class Executed:
    """An action that was dispatched, and how it ended."""

    plan: int
    action: PlanAction  # in simulated time
    outcome: Outcome
    why: str

    @property
    def agent(self) -> str:
        return self.action.agent


@dataclass(frozen=True)
class StateChange:
    """A change of the true state (or of the world, when an agent puts things down).

    ``sensed``: the controller saw it (a state change with the model on, or
    any world change); ``replan``: it made the controller replan (a sensed
    change while no replan was already due).
    """

    time: float
    event: str
    sensed: bool
    replan: bool


@dataclass(frozen=True)
class PlanRecord:
    """A plan the controller made, with its actions in simulated time."""

    index: int
    reason: Reason
    time: float
    why: str
    actions: tuple[PlanAction, ...]
    cost: float
    planner_time_s: float
    belief: str = ""
    """With estimated or noisy sensing: the humans' state the plan was made with."""


@dataclass(frozen=True)
class Settings:
    """``sensing`` None: perfect with ``model``, none without; a sensing given sets
    ``model`` (on for all but none)."""

    model: bool = True
    max_replans: int = DEFAULT_MAX_REPLANS
    seed: int = 1
    options: Options = field(default_factory=Options)
    sensing: Sensing | None = None
    sensor: SensorModel = field(default_factory=SensorModel)
    estimator: EstimatorSettings = field(default_factory=EstimatorSettings)

    def __post_init__(self) -> None:
        if self.max_replans < 0:
            raise ValueError("max_replans must be 0 or more")
        if self.sensing is not None:
            object.__setattr__(self, "model", self.sensing is not Sensing.NONE)

    @property
    def mode(self) -> Sensing:
        if self.sensing is not None:
            return self.sensing
        return Sensing.PERFECT if self.model else Sensing.NONE


@dataclass(frozen=True)
class Run:
    """What happened in one simulated run."""

    scenario: str
    planner: str
    settings: Settings
    success: bool
    ended: str
    plans: tuple[PlanRecord, ...]
    executed: tuple[Executed, ...]
    state_changes: tuple[StateChange, ...]
    makespan: float
    agents: tuple[str, ...]

    @property
    def replans(self) -> int:
        return max(len(self.plans) - 1, 0)

    @property
    def failed(self) -> int:
        return sum(e.outcome is Outcome.FAILED for e in self.executed)

    @property
    def planner_time_s(self) -> float:
        return sum(p.planner_time_s for p in self.plans)

    def assigned(self) -> dict[str, int]:
        """Actions dispatched to each agent."""
        counts = Counter(e.agent for e in self.executed)
        return {a: counts[a] for a in self.agents}

    def succeeded(self) -> dict[str, int]:
        counts = Counter(e.agent for e in self.executed if e.outcome is Outcome.SUCCEEDED)
        return {a: counts[a] for a in self.agents}


Cause = tuple[str, str | None]
"""A failure cause: a state component, and for capacity its location (None: everywhere)."""


def success_probability(state: AgentState, location: str, max_cost: float,
                        causes: Iterable[Cause]) -> float:
    """The paper's outcome model for a human action at ``location``.

    The product, over the ``causes`` that bear on the action, of 1 - value /
    max_cost: independent causes; components that are not causes never fail.
    """
    causes = set(causes)
    p = 1.0
    for component, value in (("knowledge", state.knowledge), ("motivation", state.motivation),
                             ("capacity", state.capacity_at(location))):
        if (component, None) in causes or (component, location) in causes:
            p *= 1.0 - min(value, max_cost) / max_cost
    return p


@cache
def _state_effects(text: str, path: Path) -> dict[str, tuple[StateEffect, ...]]:
    return state_effects(read_durative(text, path), path)


@dataclass
class _Running:
    action: PlanAction
    ground: GroundAction
    added: frozenset[Atom]
    removed: frozenset[Atom]


class _Simulation:
    """One run's mutable state; ``run()`` drives it and returns the frozen Run."""

    def __init__(self, scenario: Scenario, timeline: Timeline, adapter: Adapter,
                 settings: Settings, keep: Path | None, cache: PlanCache | None) -> None:
        self.scenario, self.adapter, self.settings = scenario, adapter, settings
        self.keep, self.cache = keep, cache
        self.domain = scenario_domain(scenario)
        self.effects = _state_effects(self.domain.durative_text,
                                      self.domain.directory / "domain.pddl")
        self.order = [a.name for a in scenario.agents]
        self.humans = {a.name for a in scenario.agents if a.kind is AgentKind.HUMAN}
        self.facts: set[Atom] = set(scenario.initial_facts(self.domain.roles))
        self.nominal = scenario.state
        self.true = scenario.state
        self.rng = random.Random(settings.seed)
        self.time = 0.0
        self.successes: Counter[tuple[str, str]] = Counter()
        self.causes: dict[str, set[Cause]] = {a: set() for a in self.order}
        self.timed = sorted((e for e in timeline.events if e.at is not None),
                            key=lambda e: e.at or 0.0)
        self.after = [e for e in timeline.events if e.after is not None]
        self.plans: list[PlanRecord] = []
        self.executed: list[Executed] = []
        self.changes: list[StateChange] = []
        self.trigger: tuple[Reason, str] | None = None
        self.running: dict[str, _Running] = {}
        self.dropping: set[str] = set()
        self.started = False  # before the first plan, changes are the starting state
        mode = settings.mode
        humans = sorted(self.humans)
        self.estimator = Estimator(self.nominal, humans, scenario.locations,
                                   settings.estimator) if mode is Sensing.ESTIMATED else None
        self.sensor = Sensor(settings.sensor, scenario.locations, settings.seed) \
            if mode is Sensing.NOISY else None
        self.filter = ReadingFilter(self.nominal, self.order, scenario.locations,
                                    settings.sensor) if self.sensor else None
        self.arrivals: list[tuple[float, int, Reading]] = []  # a heap of readings on the way
        self.sent = 0
        period = settings.sensor.period
        self.sample_at = period if self.sensor and period > 0 else None

    # -- the controller -------------------------------------------------------

    def run(self) -> Run:
        while self.timed and (self.timed[0].at or 0.0) <= 0.0:
            self._change(self.timed.pop(0))  # events at t=0 are the starting state
        self.started = True
        reason, why = Reason.INITIAL, "start"
        while True:
            if self._goal_holds():
                return self._finish(True, "goal reached")
            if len(self.plans) > self.settings.max_replans:
                return self._finish(False, f"replan limit reached ({self.settings.max_replans} "
                                           f"replans) and another was needed: {why}")
            planning_state = self._planning_state()
            try:
                keep = self.keep / f"plan-{len(self.plans)}" if self.keep else None
                result = solve(self.scenario, self.adapter, self.settings.options,
                               facts=self.facts, state=planning_state, keep=keep,
                               cache=self.cache)
            except NO_PLAN as e:
                return self._finish(False, f"no plan at t={self.time:g}: {e}")
            actions = tuple(PlanAction(a.start + self.time, a.duration, a.name, a.args)
                            for a in result.plan.actions)
            self.plans.append(PlanRecord(len(self.plans), reason, self.time, why, actions,
                                         result.cost, result.planner_time_s,
                                         self._belief(planning_state)))
            if self.estimator:
                self.estimator.plan_made(planning_state)
            if self.filter:
                self.filter.plan_made()
            trigger = self._execute(actions)
            if trigger is None:
                return self._finish(True, "goal reached")
            reason, why = trigger

    def _planning_state(self) -> StateModel:
        if self.estimator:
            return self.estimator.state()
        if self.filter:
            return self.filter.state()
        return self.true if self.settings.model else self.nominal

    def _belief(self, state: StateModel) -> str:
        """What the plan's record shows of the humans' state it was made with."""
        if not self.estimator and not self.filter:
            return ""
        parts = []
        for human in sorted(self.humans):
            s = state.of(human)
            capacity = ", ".join(f"{loc} {v:g}" for loc, v in s.capacities(
                self.scenario.locations))
            text = f"{human}: knowledge {s.knowledge:g}, motivation {s.motivation:g}, " \
                   f"capacity {capacity}"
            if self.estimator:
                text += f" ({self.estimator.describe(human)})"
            parts.append(text)
        return "; ".join(parts)

    def _finish(self, success: bool, ended: str) -> Run:
        return Run(self.scenario.name, self.adapter.name, self.settings, success, ended,
                   tuple(self.plans), tuple(self.executed), tuple(self.changes), self.time,
                   tuple(self.order))

    # -- dispatching one plan -------------------------------------------------

    def _execute(self, actions: tuple[PlanAction, ...]) -> tuple[Reason, str] | None:
        """Run a plan until the goal holds (None) or the controller must replan (why)."""
        queues = {a: [x for x in actions if x.agent == a] for a in self.order}
        running = self.running
        self.trigger = None
        while True:
            ends = [r.action.end for r in running.values()]
            starts = [] if self.trigger else [
                max(queue[0].start, self.time) for agent, queue in queues.items()
                if queue and agent not in running]
            if not ends and not starts:
                return self.trigger or (Reason.FAILURE, "the plan ended without the goal")
            now = min(ends + starts)
            due = self._next_timed()
            if due is not None and due < now:
                self.time = due
                self._fire_timed()
                continue
            self.time = now
            for agent in self.order:
                if agent in running and running[agent].action.end <= now:
                    self._end(running.pop(agent))
            if self._goal_holds():
                return None
            while (due := self._next_timed()) is not None and due <= now:
                self._fire_timed()
            for agent in self.order:
                queue = queues[agent]
                if self.trigger or agent in running or not queue or queue[0].start > now:
                    continue
                planned = queue.pop(0)
                started = self._start(PlanAction(now, planned.duration, planned.name,
                                                 planned.args))
                if started is not None:
                    running[agent] = started

    def _next_timed(self) -> float | None:
        """When the next timeline event, sensor reading or sample is due."""
        times = [self.timed[0].at or 0.0] if self.timed else []
        if self.arrivals:
            times.append(self.arrivals[0][0])
        if self.sample_at is not None:
            times.append(self.sample_at)
        return min(times) if times else None

    def _fire_timed(self) -> None:
        """The next of them, in this order at equal times: an event, a reading, a sample."""
        if self.timed and (self.timed[0].at or 0.0) == self.time:
            self._change(self.timed.pop(0))
        elif self.arrivals and self.arrivals[0][0] == self.time:
            self._sensed(heapq.heappop(self.arrivals)[2], None)
        elif self.sensor and self.sample_at is not None:
            for agent in self.order:
                self._read(agent)
            self.sample_at += self.settings.sensor.period

    def _read(self, agent: str) -> Reading | None:
        """The sensor reads ``agent``'s true state: the reading if it arrives now, else
        None (it is on the way, or dropped)."""
        assert self.sensor is not None
        reading = self.sensor.read(self.time, agent, self.true.of(agent))
        if reading is None:
            return None
        if reading.time <= self.time:
            return reading
        self.sent += 1  # ties in arrival time keep the order of reading
        heapq.heappush(self.arrivals, (reading.time, self.sent, reading))
        return None

    def _sensed(self, reading: Reading, event: str | None) -> bool:
        """A reading reaches the filter; whether it made the controller replan. ``event``:
        the true change it reads at once (recorded as that change), else None (recorded
        only if it replans)."""
        assert self.filter is not None
        self.filter.add(reading)
        why = self.filter.trigger()
        replan = why is not None and self.trigger is None and self.started
        if replan:
            self.trigger = (Reason.STATE_CHANGE, event or why or "")
        if event is None and replan:
            self.changes.append(StateChange(self.time, f"{why} ({reading.describe()})", True,
                                            True))
        return replan

    def _start(self, action: PlanAction) -> _Running | None:
        ground = self.domain.ground(action.name, action.args)
        missing = self._unmet(ground, ("start", "over"))
        if missing:  # it fails at once, taking no time
            self._fail(PlanAction(action.start, 0.0, action.name, action.args),
                       f"conditions did not hold at its start: {missing}")
            return None
        removed = frozenset(ground.delete["start"] & self.facts)
        added = frozenset(ground.add["start"] - self.facts)
        self.facts -= removed
        self.facts |= added
        return _Running(action, ground, added, removed)

    def _end(self, running: _Running) -> None:
        """An action ends: its outcome, then its effects (or the undoing of its start).

        Undoing restores the facts its start removed and removes those it added:
        this assumes no other agent changed them meanwhile, which a valid plan
        of a domain whose start effects guard shared facts (the shipped ones) ensures.
        """
        action, ground = running.action, running.ground
        missing = self._unmet(ground, ("over", "end"))
        if missing:
            why = f"conditions did not hold at its end: {missing}"
            success = False
        elif action.agent in self.humans:
            location = action.args[self.domain.cost_location[action.name]]
            p = success_probability(self.true.of(action.agent), location, self.true.max_cost,
                                    self.causes[action.agent])
            draw = self.rng.random()
            success = draw < p
            why = f"p(success) {p:.2f}, drew {draw:.2f}"
            if self.estimator:
                self.estimator.observe(action.agent, location, success)
        else:
            success, why = True, "robot actions succeed"
        if success and action.name in self.effects:
            draw = self.rng.random()
            success = draw < INTERACTION_SUCCESS
            why = f"an interaction: p(success) {INTERACTION_SUCCESS:.2f}, drew {draw:.2f}"
        if not success:
            self.facts -= running.added
            self.facts |= running.removed
            self._fail(action, why)
            self._drop_if_idle(action.agent)
            return
        self.facts -= ground.delete["end"]
        self.facts |= ground.add["end"]
        self.executed.append(Executed(len(self.plans) - 1, action, Outcome.SUCCEEDED, why))
        for effect in self.effects.get(action.name, ()):
            self._apply(effect, action)
        if self.estimator and self.trigger is None:
            belief = self.estimator.trigger()
            if belief is not None:
                self.trigger = (Reason.STATE_CHANGE, belief)
                self.changes.append(StateChange(self.time, belief, True, True))
        self._drop_if_idle(action.agent)
        self.successes[(action.agent, action.name)] += 1
        for event in list(self.after):
            after = event.after
            if after and self.successes[(after.agent, after.action)] == after.count and \
                    (after.agent, after.action) == (action.agent, action.name):
                self.after.remove(event)
                self._change(event)

    def _fail(self, action: PlanAction, why: str) -> None:
        self.executed.append(Executed(len(self.plans) - 1, action, Outcome.FAILED, why))
        if self.trigger is None:
            self.trigger = (Reason.FAILURE, f"{action.pddl()} failed at t={self.time:g}")

    def _change(self, event: Event) -> None:
        old = self.true.of(event.agent)
        new = event.apply(old)
        self.true = self.true.with_agent(event.agent, new)
        self.causes[event.agent].update((c.component, c.location) for c in event.changes)
        mode = self.settings.mode
        if mode is Sensing.NOISY:
            reading = self._read(event.agent) if event.changes else None
            sensed = reading is not None
            replan = sensed and reading is not None and self._sensed(reading, event.describe())
        else:
            sensed = mode is Sensing.PERFECT
            replan = sensed and new != old and self.trigger is None and self.started
            if replan:
                self.trigger = (Reason.STATE_CHANGE, event.describe())
        self.changes.append(StateChange(self.time, event.describe(), sensed, replan))
        if event.drop:
            self.dropping.add(event.agent)
            self._drop_if_idle(event.agent)

    def _apply(self, effect: StateEffect, action: PlanAction) -> None:
        """A numeric effect of a dispatched action on an agent's true state. The
        controller expects it (its plan has it), so it is no surprise to replan on."""
        agent = action.args[effect.arguments[0]]
        location = action.args[effect.arguments[1]] if len(effect.arguments) > 1 else None
        old = self.true.of(agent)
        current = {"knowledge": old.knowledge, "motivation": old.motivation}.get(
            effect.function, old.capacity_at(location or ""))
        value = min(max(effect.apply(current), 0.0), self.true.max_cost)
        self.true = self.true.with_agent(agent, old.with_component(effect.function, value,
                                                                   location))
        if self.estimator:
            self.estimator.expect(agent, effect.function, location)
        if self.filter:
            self.filter.expect(agent, (effect.function, location), value)
        where = f" at {location}" if location else ""
        self.changes.append(StateChange(self.time, f"{action.pddl()}: {agent} "
                                        f"{effect.function}{where} = {value:g}", True, False))

    def _drop_if_idle(self, agent: str) -> None:
        """An agent that stops contributing puts down what it holds, once its action ends.

        In the domain's roles: what the agent ``holds`` is then where the agent
        is (``object_at``, at its ``agent_at`` location), and its
        ``hands_free`` fact holds again if the domain has one.
        """
        if agent not in self.dropping or agent in self.running:
            return
        self.dropping.discard(agent)
        roles = self.domain.roles
        where = sorted(f[2] for f in self.facts if f[0] == roles.agent_at and f[1] == agent)
        held = sorted(f for f in self.facts if f[0] == roles.holds and f[1] == agent)
        if not where or not held:
            return
        for fact in held:
            self.facts.discard(fact)
            self.facts.add((roles.object_at, fact[2], where[0]))
        if roles.hands_free is not None:
            self.facts.add((roles.hands_free, agent))
        what = f"{agent} puts down {', '.join(f[2] for f in held)} at {where[0]}"
        replan = self.trigger is None  # a change of the world: both controllers see it
        if replan:
            self.trigger = (Reason.WORLD_CHANGE, what)
        self.changes.append(StateChange(self.time, what, True, replan))

    def _unmet(self, ground: GroundAction, when: tuple[str, ...]) -> str:
        missing = [f"({' '.join(a)})" for w in when for a in sorted(ground.cond_pos[w])
                   if a not in self.facts]
        missing += [f"(not ({' '.join(a)}))" for w in when for a in sorted(ground.cond_neg[w])
                    if a in self.facts]
        return " ".join(missing)

    def _goal_holds(self) -> bool:
        return all(g in self.facts for g in self.scenario.goal)


def simulate(scenario: Scenario, timeline: Timeline, adapter: Adapter,
             settings: Settings, keep: Path | None = None,
             cache: PlanCache | None = None) -> Run:
    """Simulate executing the scenario's task under the plan controller.

    ``keep``, if given, receives each plan's planner files in ``plan-N/``;
    ``cache`` reuses plans of identical problems.
    """
    return _Simulation(scenario, timeline, adapter, settings, keep, cache).run()

