"""The simulated world: the paper's outcome model, the domain's effects, the timeline.

A discrete-event simulation in the world's time (no sleeping): a heap holds
what happens next (an action's end, a timeline event at its time); the world
pops everything that happens at the next time, ends actions in the scenario's
agent order, then applies timeline events, and tells the controller to act
(``advance``). The controller's ``waiting`` says when it next needs the world
(a planned start). Planning takes no time.

Outcome model (the paper's): robot actions always succeed; a human action
fails only through the run's failure causes. A cause is a state component
that a timeline event set (knowledge, motivation, or capacity everywhere or
at one location); a human action succeeds with probability the product, over
the causes that bear on it, of (1 - v/M) for the cause's true value v, M =
max_cost. The scenario's nominal values are costs the planner weighs, not
failures the world draws: with no event, every human action succeeds (the
paper's Fig. 4A), and a component set to level L fails an action with
probability exactly L/M. An action whose conditions do not hold fails too. A
failed action changes nothing in the world. All randomness comes from one
generator seeded with the run's seed.

**Durations** (DurationNoise): a human action takes its planned duration, or,
with a coefficient of variation CV > 0, a draw from the lognormal whose mean is
the planned duration and whose CV is CV (robot actions exactly theirs unless
their own CV is given). The draws come from a generator of their own, seeded
from the run's seed, so with CV 0 nothing changes and with any CV the outcome
draws are the same.

An action whose domain effects set an agent's state (an **interaction**:
encourage, explain) succeeds with probability INTERACTION_SUCCESS, drawn from
the same generator; only then do its numeric effects (read from the domain)
change the true state.

The world reports each change of an agent's true state (``state``; what the
controller makes of it is its sensing) and each change of the world that is
not an action's effect (``facts``: an agent putting down what it holds).
With a sensor (noisy sensing), its state reports are the sensor's readings
instead (hrcplan.sensor): of each change, ``delay`` later, and of every
agent every ``period``, some dropped; a reading of a change carries the
change's description.
"""

from __future__ import annotations

import heapq
import math
import random
from collections import Counter, deque
from collections.abc import Iterable
from dataclasses import dataclass

from hrcplan.domain import Domain, scenario_domain
from hrcplan.effects import Started, finish, start, unmet
from hrcplan.messages import (
    Advance,
    Command,
    Dispatch,
    Done,
    End,
    Event,
    Facts,
    Outcome,
    State,
    Stop,
    Waiting,
)
from hrcplan.scenario import AgentKind, AgentState, Atom, Scenario
from hrcplan.sensing import SensorModel
from hrcplan.sensor import Reading, Sensor, component_value
from hrcplan.timeline import Change, Timeline
from hrcplan.timeline import Event as TimelineEvent
from hrcplan.twin import domain_state_effects

Cause = tuple[str, str | None]
"""A failure cause: a state component, and for capacity its location (None: everywhere)."""
_END, _TIMED, _READING, _SAMPLE = 0, 1, 2, 3  # at one time: ends, events, then the sensor's
INTERACTION_SUCCESS = 0.8
"""The probability that an interaction (an action with a numeric effect on an agent's
state) succeeds; a failed one changes nothing."""


MAX_DURATION_CV = 2.0
"""The largest coefficient of variation of a duration the simulated world draws with."""


@dataclass(frozen=True)
class DurationNoise:
    """How much the actions' durations vary: each agent kind's coefficient of variation
    (0: exactly the planned duration); ``scale``: every human duration times this
    (1: as planned), a person who is always that much slower."""

    human: float = 0.0
    robot: float = 0.0
    scale: float = 1.0

    def __post_init__(self) -> None:
        for name, cv in (("human", self.human), ("robot", self.robot)):
            if not 0.0 <= cv <= MAX_DURATION_CV:
                raise ValueError(f"the {name} duration noise {cv:g} is outside "
                                 f"[0, {MAX_DURATION_CV:g}]")
        if not 0.0 < self.scale <= 100.0:
            raise ValueError(f"the human duration scale {self.scale:g} is outside (0, 100]")


def lognormal(rng: random.Random, mean: float, cv: float) -> float:
    """A draw from the lognormal with this ``mean`` and coefficient of variation ``cv``."""
    sigma2 = math.log1p(cv * cv)
    return rng.lognormvariate(math.log(mean) - sigma2 / 2, math.sqrt(sigma2))


def success_probability(state: AgentState, location: str, max_cost: float,
                        causes: Iterable[Cause]) -> float:
    """The paper's outcome model for a human action at ``location``.

    The product, over the ``causes`` that bear on it, of 1 - value /
    max_cost: independent causes; components that are not causes never fail.
    """
    causes = set(causes)
    p = 1.0
    for component, value in (("knowledge", state.knowledge), ("motivation", state.motivation),
                             ("capacity", state.capacity_at(location))):
        if (component, None) in causes or (component, location) in causes:
            p *= 1.0 - min(value, max_cost) / max_cost
    return p


class SimulatedWorld:
    """One run's simulated world; a World (hrcplan.worlds)."""

    def __init__(self, scenario: Scenario, timeline: Timeline, seed: int,
                 sensor: SensorModel | None = None, domain: Domain | None = None,
                 durations: DurationNoise | None = None) -> None:
        self.domain = scenario_domain(scenario) if domain is None else domain
        self.order = [a.name for a in scenario.agents]
        self.humans = {a.name for a in scenario.agents if a.kind is AgentKind.HUMAN}
        self.facts: set[Atom] = set(scenario.initial_facts(self.domain.roles))
        self.true = scenario.state
        self.rng = random.Random(seed)
        self.durations = durations or DurationNoise()
        self.duration_rng = random.Random(f"durations:{seed}")
        self.time = 0.0
        self.successes: Counter[tuple[str, str]] = Counter()
        self.causes: dict[str, set[Cause]] = {a: set() for a in self.order}
        self.timed = [e for e in timeline.events if e.at is not None]
        self.after = [e for e in timeline.events if e.after is not None]
        self.heap: list[tuple[float, int, int]] = [(e.at or 0.0, _TIMED, i)
                                                    for i, e in enumerate(self.timed)]
        heapq.heapify(self.heap)
        self.running: dict[str, tuple[Dispatch, Started]] = {}
        self.refused: list[Done] = []  # dispatches that fail at once
        self.dropping: set[str] = set()
        self.outbox: deque[Event] = deque()
        self.wake: float | None = 0.0  # the controller makes its first plan at 0
        self.effects = domain_state_effects(self.domain)
        self.sensor = Sensor(sensor, scenario.locations, seed, scenario.state.max_cost) \
            if sensor else None
        self.readings: list[tuple[Reading, str | None]] = []  # on their way
        if sensor and sensor.period > 0:
            heapq.heappush(self.heap, (sensor.period, _SAMPLE, 0))

    # -- the World interface --------------------------------------------------------

    def receive(self, timeout: float | None = None) -> Event:
        if not self.outbox:
            self._step()
        return self.outbox.popleft()

    def send(self, command: Command) -> None:
        if isinstance(command, Dispatch):
            self._start(command)
        elif isinstance(command, Waiting):
            self.wake = command.until
        elif isinstance(command, End):
            self.wake = None

    def reject(self, why: str) -> None:
        raise AssertionError(f"the controller rejected the simulated world's event: {why}")

    # -- the discrete-event loop --------------------------------------------------------

    def _step(self) -> None:
        """Everything that happens at the next time, then ``advance`` to it."""
        times = [t for t in (self.heap[0][0] if self.heap else None, self.wake,
                             self.time if self.refused else None) if t is not None]
        if not times:
            self.outbox.append(Stop(why="nothing more happens in the simulated world"))
            return
        self.time = now = min(times)
        if self.wake is not None and self.wake <= now:
            self.wake = None
        self.outbox.extend(self.refused)
        self.refused.clear()
        while self.heap and self.heap[0][0] <= now:
            _, kind, key = heapq.heappop(self.heap)
            if kind == _END:
                self._end(self.order[key])
            elif kind == _TIMED:
                self._change(self.timed[key])
            elif kind == _READING:
                self.outbox.append(self._reading(*self.readings[key]))
            else:
                self._sample()
        self.outbox.append(Advance(time=now))

    def _start(self, dispatch: Dispatch) -> None:
        """Start an action; one that cannot start fails at once, taking no time."""
        agent, schema = dispatch.agent, self.domain.actions.get(dispatch.name)
        if agent not in self.order or schema is None or dispatch.args[:1] != (agent,) or \
                len(dispatch.args) != len(schema.parameters):
            why = f"({' '.join((dispatch.name, *dispatch.args))}) is not an action of {agent!r}"
        elif agent in self.running:
            why = f"{agent} is busy with action {self.running[agent][0].id}"
        else:
            ground = self.domain.ground(dispatch.name, dispatch.args)
            missing = unmet(ground, self.facts, ("start", "over"))
            why = f"conditions did not hold at its start: {missing}" if missing else ""
        if why:
            self.refused.append(Done(id=dispatch.id, outcome=Outcome.FAILED, time=self.time,
                                     why=why))
            return
        self.running[agent] = (dispatch, start(ground, self.facts))
        heapq.heappush(self.heap, (dispatch.time + self._duration(agent, dispatch.duration),
                                   _END, self.order.index(agent)))

    def _duration(self, agent: str, planned: float) -> float:
        """How long an action planned to take ``planned`` takes ``agent`` this time."""
        human = agent in self.humans
        cv = self.durations.human if human else self.durations.robot
        took = planned * self.durations.scale if human else planned
        return lognormal(self.duration_rng, took, cv) if cv > 0 and took > 0 else took

    def _end(self, agent: str) -> None:
        """An action ends: its outcome, then its effects (or the undoing of its start)."""
        dispatch, started = self.running.pop(agent)
        missing = unmet(started.ground, self.facts, ("over", "end"))
        if missing:
            why = f"conditions did not hold at its end: {missing}"
            success = False
        elif agent in self.humans:
            location = dispatch.args[self.domain.cost_location[dispatch.name]]
            p = success_probability(self.true.of(agent), location, self.true.max_cost,
                                    self.causes[agent])
            draw = self.rng.random()
            success = draw < p
            why = f"p(success) {p:.2f}, drew {draw:.2f}"
        else:
            success, why = True, "robot actions succeed"
        if success and dispatch.name in self.effects:
            draw = self.rng.random()
            success = draw < INTERACTION_SUCCESS
            why = f"an interaction: p(success) {INTERACTION_SUCCESS:.2f}, drew {draw:.2f}"
        finish(started, self.facts, success)
        self.outbox.append(Done(id=dispatch.id, outcome=Outcome.SUCCEEDED if success
                                else Outcome.FAILED, time=self.time, why=why))
        self._drop_if_idle(agent)
        if not success:
            return
        self._interaction(dispatch)
        self.successes[(agent, dispatch.name)] += 1
        for event in list(self.after):
            after = event.after
            if after and self.successes[(after.agent, after.action)] == after.count and \
                    (after.agent, after.action) == (agent, dispatch.name):
                self.after.remove(event)
                self._change(event)

    def _change(self, event: TimelineEvent) -> None:
        self.true = self.true.with_agent(event.agent, event.apply(self.true.of(event.agent)))
        self.causes[event.agent].update((c.component, c.location) for c in event.changes)
        if event.changes:
            self._report(event.agent, event.changes, event.describe())
        if event.drop:
            self.dropping.add(event.agent)
            self._drop_if_idle(event.agent)

    def _interaction(self, dispatch: Dispatch) -> None:
        """A succeeded action's numeric effects on agents' true state."""
        for effect in self.effects.get(dispatch.name, ()):
            agent = dispatch.args[effect.arguments[0]]
            location = dispatch.args[effect.arguments[1]] if len(effect.arguments) > 1 \
                else None
            old = self.true.of(agent)
            value = min(max(effect.apply(component_value(old, effect.function, location)),
                            0.0), self.true.max_cost)
            change = Change(effect.function, value, location)
            self.true = self.true.with_agent(agent, change.apply(old))
            self._report(agent, (change,), f"({' '.join((dispatch.name, *dispatch.args))}): "
                         f"{agent} {change.describe()}")

    def _report(self, agent: str, changes: tuple[Change, ...], why: str) -> None:
        """Tell the controller of a change of an agent's true state: as it is, or as the
        sensor reads it (now, later, or never)."""
        if self.sensor is None:
            self.outbox.append(State.of(agent, self.time, changes, why))
        else:
            self._read(self.sensor, agent, why)

    def _sample(self) -> None:
        """The sensor's periodic reading of every agent."""
        assert self.sensor is not None
        for agent in self.order:
            self._read(self.sensor, agent, None)
        heapq.heappush(self.heap, (self.time + self.sensor.model.period, _SAMPLE, 0))

    def _read(self, sensor: Sensor, agent: str, why: str | None) -> None:
        """The sensor reads ``agent``'s true state: the reading is reported now, later (on
        the heap), or, dropped, never."""
        reading = sensor.read(self.time, agent, self.true.of(agent))
        if reading is None:
            return
        if reading.time <= self.time:
            self.outbox.append(self._reading(reading, why))
        else:
            self.readings.append((reading, why))
            heapq.heappush(self.heap, (reading.time, _READING, len(self.readings) - 1))

    def _reading(self, reading: Reading, why: str | None) -> State:
        values = dict(reading.values)
        return State(agent=reading.agent, time=self.time, why=why,
                     knowledge=values[("knowledge", None)],
                     motivation=values[("motivation", None)],
                     capacity={loc: v for (c, loc), v in values.items()
                               if c == "capacity" and loc})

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
        if not where or not held or roles.object_at is None:  # none: nothing is held
            return
        added: list[Atom] = [(roles.object_at, fact[2], where[0]) for fact in held]
        if roles.hands_free is not None:
            added.append((roles.hands_free, agent))
        self.facts -= set(held)
        self.facts |= set(added)
        self.outbox.append(Facts(time=self.time, add=tuple(added), delete=tuple(held),
                                 why=f"{agent} puts down {', '.join(f[2] for f in held)} "
                                     f"at {where[0]}"))
