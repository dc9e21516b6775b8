"""The plan controller: it plans, dispatches and replans, reacting to a world's events.

The controller knows only the plan, the world as observed and the agents'
state as sensed. The world it believes is the scenario's initial world, the
domain's effects of the actions it dispatched (at start; at end if the action
succeeded, undone if it failed), and the changes a world reports (``facts``).
It reacts to events with commands (hrcplan.messages):

- Each agent runs its actions of the current plan in order, concurrently with
  the others. By default (``dispatch`` links, hrcplan.dispatch) an action
  starts once the actions it depends on have started or ended and its
  earliest consistent time has come: a late action delays its dependants, it
  does not fail them. With ``dispatch`` time, each starts at its planned time
  (or, if its agent is still busy, as soon as it is free), the paper's
  timetable. An action whose conditions (at start, over all) do not hold in
  the believed world when it is due fails at once, taking no time.
- A replan is due after a failed action, a sensed change of an agent's state,
  an observed change of the world, or a plan that ended without the goal. Then
  nothing more is dispatched, and the controller replans, from the world as
  believed with the state as sensed, as soon as no action is running.
- **Sensing** (hrcplan.belief: perfect, none, estimated, noisy) says what the
  controller makes of the world's state reports and of its actions' outcomes.
  An action whose domain effects set an agent's state (an interaction)
  changes the sensed state as the plan expects, when it succeeds.
- The run succeeds when the goal holds; it fails when it needs more than
  ``max_replans`` replans, or no plan exists.
- On the wall clock, planning takes the time it takes (a plan starts when it
  is ready), and a running action whose ``done`` has not come by its planned
  end plus the overdue margin counts as failed; by links the margin is larger
  (hrcplan.dispatch.LATE_LIMIT_FRACTION): a late person is waited for.
"""

from __future__ import annotations

import logging
from collections import Counter, deque
from dataclasses import dataclass, field, replace
from enum import Enum
from typing import Literal

from hrcplan.belief import Belief, belief_for
from hrcplan.clock import DispatchMode, WallClock
from hrcplan.dispatch import END, START, TOLERANCE, Timetable, schedule
from hrcplan.domain import Domain, scenario_domain
from hrcplan.effects import Started, finish, start, unmet
from hrcplan.estimator import EstimatorSettings
from hrcplan.messages import (
    Action,
    Advance,
    Cancel,
    Command,
    Dispatch,
    Done,
    End,
    Event,
    Facts,
    Forecast,
    Outcome,
    Plan,
    Reason,
    Replan,
    State,
    Stop,
    Waiting,
    keep,
)
from hrcplan.pipeline import Planner, PlanRequest, PlanStatus
from hrcplan.plan import PlanAction
from hrcplan.record import Executed, PlanRecord, StateChange
from hrcplan.scenario import Atom, Scenario, StateModel
from hrcplan.sensing import Sensing, SensorModel
from hrcplan.sensor import component_value
from hrcplan.twin import StateEffect, domain_state_effects

log = logging.getLogger(__name__)
DEFAULT_MAX_REPLANS = 5
MAX_CHANGES = 10_000
"""The state and world changes a run's record keeps (those that replanned always): a
world may report for ever; the rest are counted (see Controller._record)."""
OVERDUE_MIN = 5.0
"""Wall clock: an action is overdue once a share of its duration (half by timetable,
hrcplan.dispatch), and at least the controller's ``overdue`` margin, have passed after
its planned end without its ``done``. The margin is 5 time units and 2 s of wall time,
whichever is longer: a loaded computer or a slow bridge must not turn a late message
into a failure."""
OVERDUE_WALL_S = 2.0


@dataclass(frozen=True)
class Settings:
    """How a run is controlled. ``sensing`` is how the controller learns the agents'
    state (hrcplan.belief); ``sensor`` is the noisy world's sensor, and what the
    controller's filter assumes of it."""

    sensing: Sensing = Sensing.PERFECT
    max_replans: int = DEFAULT_MAX_REPLANS
    seed: int = 1
    sensor: SensorModel = field(default_factory=SensorModel)
    estimator: EstimatorSettings = field(default_factory=EstimatorSettings)
    dispatch: DispatchMode = DispatchMode.LINKS

    def __post_init__(self) -> None:
        if self.max_replans < 0:
            raise ValueError("max_replans must be 0 or more")
        object.__setattr__(self, "sensing", Sensing(self.sensing))
        object.__setattr__(self, "dispatch", DispatchMode(self.dispatch))

    @property
    def model(self) -> bool:
        """The agent-state model is on: the planner sees a state other than the nominal."""
        return self.sensing is not Sensing.NONE

    @property
    def estimates(self) -> bool:
        """The state is estimated or filtered, not taken as reported."""
        return self.sensing in (Sensing.ESTIMATED, Sensing.NOISY)


class Ending(Enum):
    """Why a run ended (its ``ended`` says it in words, beginning with the value)."""

    GOAL_REACHED = "goal reached"
    REPLAN_LIMIT = "replan limit reached"
    NO_PLAN = "no plan"
    STOPPED = "stopped"
    """The world stopped the run, closed, or it was interrupted."""

    @classmethod
    def of(cls, why: str) -> Ending:
        """The ending a run's words ``why`` say (a run read back from its JSON)."""
        for ending in (cls.GOAL_REACHED, cls.REPLAN_LIMIT, cls.NO_PLAN):
            if why.startswith(ending.value):
                return ending
        return cls.STOPPED


@dataclass(frozen=True)
class Run:
    """What happened in one run; ``ending`` None: it has not ended (a live view)."""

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
    ending: Ending | None = None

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


class Rejected(ValueError):
    """An event the controller cannot use; handling it changed nothing."""


@dataclass(frozen=True)
class _Running:
    id: str
    plan: int
    action: PlanAction
    started: Started
    deadline: float | None


class Controller:
    """One run's controller: feed it events with ``handle``, carry out its commands."""

    def __init__(self, scenario: Scenario, planner: Planner, settings: Settings, *,
                 clock: WallClock | None = None, max_value: float | None = None,
                 observed_states: bool = True, domain: Domain | None = None,
                 announce: bool = True) -> None:
        """``planner`` answers the run's plan requests; ``clock``: the wall clock, if time is real:
        planning then takes the time it takes, and actions whose done is late fail;
        ``max_value``: the highest state value a world may report (default the
        scenario's max_cost; Figure 5's simulated world goes beyond);
        ``observed_states``: with estimated sensing, the world's state reports are
        observations (False: they are the true state, which it must not see);
        ``domain``: the scenario's, read and checked (default: read now), which the
        run then plans in throughout; ``announce``: each new plan is sent to the world
        (a ``plan`` message, its actions with what each waits for); the simulated
        world does not read them."""
        self.scenario, self.planner, self.settings, self.clock = scenario, planner, settings, clock
        self.announce = announce
        self.domain = scenario_domain(scenario) if domain is None else domain
        self.order = tuple(a.name for a in scenario.agents)
        self.names = {a.name for a in scenario.agents} | set(scenario.locations) | \
            {o.name for o in scenario.objects}
        self.belief: set[Atom] = set(scenario.initial_facts(self.domain.roles))
        self.max_value = scenario.state.max_cost if max_value is None else max_value
        self.time = 0.0
        self.plans: list[PlanRecord] = []
        self.executed: list[Executed] = []
        self.changes: list[StateChange] = []
        self.changes_cut = 0  # changes not kept in the record (see _record)
        self.pending: tuple[Reason, str] | None = None
        self.queues: dict[str, deque[tuple[str, PlanAction]]] = {a: deque() for a in self.order}
        self.running: dict[str, _Running] = {}
        self.closed: dict[str, str] = {}  # action id -> why it is not running
        self.schedule = Timetable((), ())  # how the current plan's actions are dispatched
        self.end: End | None = None
        self.ending: Ending | None = None
        self.effects = domain_state_effects(self.domain)
        self.state_belief: Belief = belief_for(settings.sensing, scenario, settings.estimator,
                                               settings.sensor, observed_states)

    @property
    def trace(self) -> list[tuple[float, StateModel]]:
        """Estimated or noisy sensing: the state to plan with, at each plan and update."""
        return self.state_belief.trace

    # -- events ---------------------------------------------------------------------

    def handle(self, event: Event) -> list[Command]:
        """React to one event; Rejected (nothing changed) if it cannot be used."""
        if self.end is not None:
            raise Rejected(f"the run has ended ({self.end.why}); nothing more is read")
        out: list[Command] = []
        if isinstance(event, Stop):
            self.stop(f"stopped by the world{f': {event.why}' if event.why else ''}", out)
            return out
        if event.time is None:
            raise Rejected(f"{event.type}: no 'time'; with the virtual clock every message "
                           "but stop says when it happened")
        if event.time < self.time:
            raise Rejected(f"{event.type}: time {event.time:g} is before {self.time:g}, the "
                           "time of an earlier message; times must not go backwards")
        if isinstance(event, Done):
            self._done(event, event.time, out)
        elif isinstance(event, State):
            self._state(event, event.time, out)
        elif isinstance(event, Facts):
            self._facts(event, event.time, out)
        elif isinstance(event, Advance):
            self.time = event.time
            self._act(out)
        elif isinstance(event, Replan):
            self._asked(event, event.time, out)
        return out

    def _asked(self, event: Replan, time: float, out: list[Command]) -> None:
        """The world asks for a replan: due now, made at the next safe point (once no
        action is running), as a state change's is."""
        if not self.plans:
            raise Rejected("replan: there is no plan yet; the first one is made at the start")
        if self.pending is not None:
            raise Rejected(f"replan: a replan is already due ({self.pending[1]}); it is made "
                           "once no action is running")
        self.time = time
        self._due(Reason.REQUESTED, event.why or "the world asked for a replan", out)

    def stop(self, why: str, out: list[Command], time: float | None = None) -> None:
        """End the run now, as a failure: the world stopped, closed or was interrupted;
        at ``time`` (an interrupt's, on the wall clock), else at the last event's time."""
        if self.end is None:
            self.time = self.time if time is None else max(self.time, time)
            self._finish(Ending.STOPPED, why, out)

    def _done(self, event: Done, time: float, out: list[Command]) -> None:
        running = next((r for r in self.running.values() if r.id == event.id), None)
        if running is None:
            why = self.closed.get(event.id, "no action has this id")
            raise Rejected(f"done: action {event.id!r} is not running: {why}")
        self.time = time
        del self.running[running.action.agent]
        planned = running.action
        # The planned duration, unless the world's clock says otherwise.
        duration = planned.duration if time == planned.end else time - planned.start
        self._ended(running, PlanAction(planned.start, duration, planned.name, planned.args),
                    event.outcome, event.why or f"the world reports {event.outcome.value}", out)

    def _ended(self, running: _Running, action: PlanAction, outcome: Outcome, why: str,
               out: list[Command]) -> None:
        success = outcome is Outcome.SUCCEEDED
        finish(running.started, self.belief, success)
        forecast = None
        if success and running.plan == len(self.plans) - 1:
            self.schedule.happened(running.id, END, self.time)
            on_time = TOLERANCE if self.clock is None else max(TOLERANCE, self.clock.on_time())
            if action.duration > running.action.duration + on_time:
                forecast = self.schedule.forecast(self.time)
        self.closed[running.id] = f"it ended at t={self.time:g}"
        self.executed.append(Executed(running.plan, action, outcome, why, forecast))
        if forecast is not None:
            out.append(Forecast(id=running.id, time=self.time, makespan=forecast))
        location = action.args[self.domain.cost_location[action.name]]
        self.state_belief.outcome(action.agent, location, success, self.time)
        if not success:
            self._due(Reason.FAILURE, f"{action.pddl()} failed at t={self.time:g}", out)
            return
        for effect in self.effects.get(action.name, ()):
            self._expect(effect, action)
        if (belief := self.state_belief.settled()) is not None:
            self._record(StateChange(self.time, belief, True,
                                            self._due(Reason.STATE_CHANGE, belief, out)))

    def _expect(self, effect: StateEffect, action: PlanAction) -> None:
        """An interaction succeeded: its effect on an agent's state, as the plan has it."""
        agent = action.args[effect.arguments[0]]
        location = action.args[effect.arguments[1]] if len(effect.arguments) > 1 else None
        old = self.state_belief.sensed.of(agent)
        value = min(max(effect.apply(component_value(old, effect.function, location)), 0.0),
                    self.scenario.state.max_cost)
        self.state_belief.expect(agent, effect.function, location, value)

    def _state(self, event: State, time: float, out: list[Command]) -> None:
        if event.agent not in self.order:
            raise Rejected(f"state: unknown agent {event.agent!r}; known: "
                           f"{', '.join(self.order)}")
        changes = event.changes()
        if not changes:
            raise Rejected("state: give at least one of knowledge, motivation, capacity")
        top = self.max_value
        for change in changes:
            where = f".{change.location}" if change.location else ""
            if change.location is not None and change.location not in self.scenario.locations:
                raise Rejected(f"state.capacity{where}: unknown location; known: "
                               f"{', '.join(self.scenario.locations)}")
            if change.value > top:
                raise Rejected(f"state.{change.component}{where}: {change.value:g} is outside "
                               f"[0, {top:g}]")
        self.time = time
        new = self.state_belief.sensed.of(event.agent)
        for change in changes:
            new = change.apply(new)
        why = event.why or f"{event.agent}: {', '.join(c.describe() for c in changes)}"
        seen = self.state_belief.report(event, changes, new, time, why)
        replan = seen.trigger is not None and self._due(Reason.STATE_CHANGE, seen.trigger, out)
        if replan or not seen.quiet:  # a periodic reading that changes no plan goes unsaid
            self._record(StateChange(time, seen.why, seen.sensed, replan))

    def _facts(self, event: Facts, time: float, out: list[Command]) -> None:
        for side, facts in (("add", event.add), ("delete", event.delete)):
            for i, fact in enumerate(facts):
                arity = self.domain.predicates.get(fact[0])
                if arity is None or arity != len(fact) - 1:
                    raise Rejected(f"facts.{side}[{i}]: ({' '.join(fact)}) is not a fact of "
                                   f"domain {self.domain.name}: its predicates are "
                                   + ", ".join(f"{p}/{n}" for p, n in
                                               sorted(self.domain.predicates.items())))
                unknown = [a for a in fact[1:] if a not in self.names]
                if unknown:
                    raise Rejected(f"facts.{side}[{i}]: {unknown[0]!r} is not an agent, "
                                   "location or object of the scenario")
        self.time = time
        before = frozenset(self.belief)
        self.belief -= set(event.delete)
        self.belief |= set(event.add)
        why = event.why or keep(" ".join([*(f"+({' '.join(f)})" for f in event.add),
                                          *(f"-({' '.join(f)})" for f in event.delete)]))
        changed = self.belief != before
        replan = changed and self._due(Reason.WORLD_CHANGE, why, out)
        self._record(StateChange(time, why, True, replan))

    def _record(self, change: StateChange) -> None:
        """Keep ``change`` in the record while it holds fewer than MAX_CHANGES (a change
        that replanned always: replans are bounded); count the others."""
        if change.replan or len(self.changes) < MAX_CHANGES:
            self.changes.append(change)
        else:
            self.changes_cut += 1

    # -- decisions --------------------------------------------------------------------

    def _due(self, reason: Reason, why: str, out: list[Command]) -> bool:
        """The one place that decides a replan: the first cause since the last plan wins.

        From then on nothing more is dispatched (the queued actions are cancelled);
        the replan happens once no action is running.
        """
        if self.pending is not None or not self.plans:
            return False
        self.pending = (reason, why)
        self._cancel([i for q in self.queues.values() for i, _ in q], why, out)
        for queue in self.queues.values():
            queue.clear()
        return True

    def _act(self, out: list[Command]) -> None:
        """Do everything due at ``self.time``, then say until when the controller waits."""
        if self.clock is not None:
            self._fail_overdue(out)
        while True:
            if all(g in self.belief for g in self.scenario.goal):
                self._finish(Ending.GOAL_REACHED, Ending.GOAL_REACHED.value, out)
                return
            if not self.running:
                if self.pending is None and not self._queued() and self.plans:
                    self._due(Reason.FAILURE, "the plan ended without the goal", out)
                if (self.pending is not None or not self.plans) and not self._replan(out):
                    return
            self._dispatch(out)
            if self.running or (self.pending is None and self._queued()):
                break
        out.append(Waiting(time=self.time, until=self._next()))

    def _replan(self, out: list[Command]) -> bool:
        """Make the next plan (False: the run ended instead)."""
        reason, why = self.pending or (Reason.INITIAL, "start")
        if len(self.plans) > self.settings.max_replans:
            self._finish(Ending.REPLAN_LIMIT, f"{Ending.REPLAN_LIMIT.value} "
                         f"({self.settings.max_replans} replans) and another was needed: {why}",
                         out)
            return False
        state = self.state_belief.state()
        result = self.planner.solve(PlanRequest(self.scenario, self.domain,
                                                frozenset(self.belief), state))
        if result.status is PlanStatus.REFUSED:
            assert result.error is not None  # a result without a plan says why
            raise result.error  # a configuration error: it stops the command, not the run
        if result.found is None:
            self._finish(Ending.NO_PLAN, f"{Ending.NO_PLAN.value} at t={self.time:g}: "
                                         f"{result.error}", out)
            return False
        if self.clock is not None:  # the plan starts when it is ready
            self.time = max(self.time, self.clock())
        index = len(self.plans)
        log.info("plan %d (%s) at t=%g: %d actions, cost %g", index, reason.value, self.time,
                 len(result.plan.actions), result.cost)
        actions = tuple(PlanAction(a.start + self.time, a.duration, a.name, a.args)
                        for a in result.plan.actions)
        belief = self.state_belief.record(state)
        self.plans.append(PlanRecord(index, reason, self.time, why, actions, result.cost,
                                     result.planner_time_s, belief))
        self.state_belief.plan_made(state, self.time)
        self.pending = None
        ids = [f"p{index}-{i}" for i in range(len(actions))]
        self.schedule = schedule(self.settings.dispatch, ids, actions, self.domain,
                                 self.belief)
        if self.schedule.note:
            log.warning("plan %d: %s", index, self.schedule.note)
            self.plans[-1] = replace(self.plans[-1], dispatch=self.schedule.note)
        for action_id, action in zip(ids, actions, strict=True):
            self.queues[action.agent].append((action_id, action))
        if self.announce:
            out.append(Plan(index=index, reason=reason, why=why, time=self.time,
                            cost=result.cost, actions=self._announced(ids, actions)))
        return True

    def _announced(self, ids: list[str], actions: tuple[PlanAction, ...]
                   ) -> tuple[Action, ...]:
        """The new plan's actions as its message has them, with what each waits for."""
        points: tuple[Literal["start"], Literal["end"]] = ("start", "end")
        return tuple(Action(id=i, agent=a.agent, name=a.name, args=a.args, start=a.start,
                            duration=a.duration, after={ids[j]: points[p] for j, p in
                                                        self.schedule.waits_for(n).items()})
                     for n, (i, a) in enumerate(zip(ids, actions, strict=True)))

    def _dispatch(self, out: list[Command]) -> None:
        """Start each idle agent's next action if it is due, in the scenario's agent order."""
        for agent in self.order:
            queue = self.queues[agent]
            if self.pending is not None:
                return
            if agent in self.running or not queue:
                continue
            due = self.schedule.due(*queue[0])
            if due is None or due > self.time:
                continue
            action_id, planned = queue.popleft()
            action = PlanAction(self.time, planned.duration, planned.name, planned.args)
            ground = self.domain.ground(action.name, action.args)
            missing = unmet(ground, self.belief, ("start", "over"))
            if missing:
                why = f"conditions did not hold at its start: {missing}"
                self.closed[action_id] = why
                self.executed.append(Executed(len(self.plans) - 1, PlanAction(
                    self.time, 0.0, action.name, action.args), Outcome.FAILED, why))
                self._cancel([action_id], why, out)
                self._due(Reason.FAILURE, f"{action.pddl()} failed at t={self.time:g}", out)
                continue
            deadline = None
            if self.clock is not None:
                deadline = action.end + max(self.clock.least_margin(OVERDUE_MIN, OVERDUE_WALL_S),
                                            self.schedule.overdue_fraction * action.duration)
            self.schedule.happened(action_id, START, self.time)
            self.running[agent] = _Running(action_id, len(self.plans) - 1, action,
                                           start(ground, self.belief), deadline)
            out.append(Dispatch(id=action_id, agent=agent, name=action.name, args=action.args,
                                time=self.time, duration=action.duration))

    def _fail_overdue(self, out: list[Command]) -> None:
        for agent in self.order:
            running = self.running.get(agent)
            if running is None or running.deadline is None or running.deadline > self.time:
                continue
            del self.running[agent]
            planned = running.action
            why = (f"no done by t={self.time:g}, {self.time - planned.end:g} after its planned "
                   "end: overdue, counted as failed")
            self._cancel([running.id], why, out)
            self._ended(running, PlanAction(planned.start, self.time - planned.start,
                                            planned.name, planned.args), Outcome.FAILED, why, out)
            self.closed[running.id] = why

    def _next(self) -> float | None:
        """When the controller next needs the world, if not at its next event."""
        dues = [] if self.pending else [self.schedule.due(*q[0]) for a, q in
                                        self.queues.items() if q and a not in self.running]
        times = [t for t in dues if t is not None]
        times += [r.deadline for r in self.running.values() if r.deadline is not None]
        return min(times, default=None)

    def _queued(self) -> bool:
        return any(self.queues.values())

    def _cancel(self, ids: list[str], why: str, out: list[Command]) -> None:
        if ids:
            for action_id in ids:
                self.closed.setdefault(action_id, f"it was cancelled: {why}")
            out.append(Cancel(ids=tuple(ids), time=self.time, why=why))

    def _finish(self, ending: Ending, why: str, out: list[Command]) -> None:
        left = [r.id for r in self.running.values()]
        left += [i for q in self.queues.values() for i, _ in q]
        self._cancel(left, why, out)
        self.ending = ending
        run = self._run(why)
        self.end = End(time=self.time, success=run.success, why=why, replans=run.replans,
                       executed=len(run.executed), failed=run.failed, assigned=run.assigned(),
                       succeeded=run.succeeded())
        out.append(self.end)

    def result(self) -> Run:
        """The run, once it has ended."""
        if self.end is None:
            raise ValueError("the run has not ended")
        return self._run(self.end.why)

    def so_far(self) -> Run:
        """The run as it ended, or, before its end, what happened so far (a live view)."""
        return self.result() if self.end is not None else self._run("not ended")

    def _cut(self) -> tuple[StateChange, ...]:
        """The record's last line when changes were not kept: how many."""
        return (StateChange(self.time, f"{self.changes_cut} more changes that replanned "
                            f"nothing, not kept (the record keeps {MAX_CHANGES})", False,
                            False),) if self.changes_cut else ()

    def _run(self, ended: str) -> Run:
        return Run(self.scenario.name, self.planner.name, self.settings,
                   self.ending is Ending.GOAL_REACHED, ended, tuple(self.plans),
                   tuple(self.executed), tuple(self.changes) + self._cut(), self.time, self.order,
                   self.ending)
