"""Better allocations by local search over a valid plan: who does which chain of work.

A planner's plan for a team can leave the cheapest agent idle while another
does almost everything (Kairos charges the metric's time term action by
action, so it does not see what working in parallel saves). ``Improving``
takes the plan a planner found and moves its work between the agents:

- The plan is read as a sequence (its actions in start order). An action
  that only changes where its agent is (it writes nothing but the domain's
  ``agent_at`` facts of its agent: a move, a walk) is *travel*; every other
  action is *work*. An agent's work falls into *chains*: from a work action
  to the next point where the agent's own facts (those naming it, apart
  from where it is) are again as at the plan's start: grasp .. place, pick
  .. mount, a single inspect.
- A candidate gives a chain to another agent (the same actions with the
  agent argument replaced, where the action's parameter type admits the
  agent), or swaps two agents' chains. It is rebuilt in the plan's order:
  each work action of the new agent is preceded by the shortest travel
  (breadth first, over the agent's own travel actions) that makes it
  applicable, and the rebuilt sequence must reach the goal; it is then
  scheduled as a classical plan is (hrcplan.plan.schedule: each action as
  soon as its agent is free and the actions it interferes with have ended).
- Its value is computed in-process: the domain's cost term of each action
  with the agents' state, plus the metric's time weight times the makespan.
  A candidate cheaper than the plan in hand replaces it (first improvement,
  the candidates in a fixed order, cyclically), until no candidate is
  cheaper or the budget of ``iterations`` evaluated candidates is spent.
  The budget counts candidates, not seconds, so the result is the same on
  any machine.

The plan found is validated by VAL against the problem as stated; it replaces
the planner's only if VAL accepts it and values it cheaper by more than
``tolerance`` (VAL's value decides, so a domain whose metric or state effects
the in-process value does not model can only lose the improvement, never get
a worse plan). A plan the search cannot read as a sequence (one that needs
agents to act at the same time) is kept as it is.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from itertools import product
from typing import Protocol

from hrcplan.domain import Domain
from hrcplan.durative import GroundAction, is_a
from hrcplan.plan import SEPARATION, Plan, Step, schedule
from hrcplan.scenario import Atom, Scenario, StateModel

log = logging.getLogger(__name__)

MAX_TRAVEL = 4
"""Most travel actions put before one work action (a chain given to an agent far away)."""
ITERATIONS = 4000
"""The default budget: candidates evaluated (a 20-box, 6-agent plan's search ends well
within it)."""


class Problem(Protocol):
    """What is planned (a hrcplan.pipeline.PlanRequest): the scenario's goal from the
    facts, with the state's costs, in the domain."""

    @property
    def scenario(self) -> Scenario: ...

    @property
    def domain(self) -> Domain: ...

    @property
    def facts(self) -> frozenset[Atom]: ...

    @property
    def state(self) -> StateModel: ...


def improve(request: Problem, plan: Plan, iterations: int = ITERATIONS,
            tolerance: float = 0.01) -> Plan | None:
    """A plan for ``request`` that the in-process value says is cheaper than ``plan`` by
    more than ``tolerance``, found by reallocating chains; None if there is none (or
    ``plan`` cannot be read as a sequence)."""
    model = _Model.of(request)
    chains = model.chains(plan)
    if chains is None:
        return None
    work, owners = chains
    own = model.value_of_plan(plan)
    search = _Search(model, work, owners)
    steps, value = search.run(iterations)
    log.info("improving: %d candidates, value %g -> %g", search.evaluated, own, value)
    if steps is None or value >= own - tolerance:
        return None
    return schedule(steps, request.domain, "improving")


@dataclass(frozen=True)
class _Travel:
    """A ground travel action, split into what it needs and does to its agent's place
    (``*_at``) and what else it needs (facts that travel does not change)."""

    ground: GroundAction
    need_at: frozenset[Atom]
    need_not_at: frozenset[Atom]
    need_other: frozenset[Atom]
    need_not_other: frozenset[Atom]
    delete_at: frozenset[Atom]
    add_at: frozenset[Atom]


@dataclass
class _Model:
    """What the search needs of a request: the domain's semantics and the request's costs."""

    request: Problem
    domain: Domain
    agent_types: Mapping[str, str]
    travel_actions: frozenset[str]
    _travel: dict[str, tuple[_Travel, ...]] = field(default_factory=dict)
    _paths: dict[tuple[str, frozenset[Atom], frozenset[Atom]], tuple[_Travel, ...] | None] = \
        field(default_factory=dict)
    _costs: dict[Step, float] = field(default_factory=dict)
    _touches: dict[Step, tuple[str, float, frozenset[Atom], frozenset[Atom]]] = \
        field(default_factory=dict)

    @classmethod
    def of(cls, request: Problem) -> _Model:
        domain = request.domain
        agent_at = domain.roles.agent_at
        travel = set()
        for schema in domain.actions.values():
            agent_var = schema.parameters[0][0] if schema.parameters else None
            writes = [a for part in (schema.add, schema.delete) for atoms in part.values()
                      for a in atoms]
            if writes and all(a[0] == agent_at and a[1] == agent_var for a in writes):
                travel.add(schema.name)
        return cls(request, domain, {a.name: a.kind.value for a in request.scenario.agents},
                   frozenset(travel))

    # -- the domain's semantics, applied to a sequence -------------------------------

    def admits(self, name: str, agent: str) -> bool:
        """Whether action ``name``'s agent parameter may be ``agent`` (by type)."""
        return is_a(self.domain.types, self.agent_types[agent],
                    self.domain.actions[name].parameters[0][1])

    @staticmethod
    def apply(ground: GroundAction, facts: set[Atom]) -> bool:
        """Apply ``ground`` as one step of a sequence (its start, over all and end in
        turn); False, with ``facts`` left as they were, if a condition fails."""
        if not _met(ground, facts, "start"):
            return False
        after = (facts - ground.delete["start"]) | ground.add["start"]
        if not (_met(ground, after, "over") and _met(ground, after, "end")):
            return False
        facts -= ground.delete["start"]
        facts |= ground.add["start"]
        facts -= ground.delete["end"]
        facts |= ground.add["end"]
        return True

    def private(self, agent: str, facts: set[Atom]) -> frozenset[Atom]:
        """The agent's own facts, apart from where it is: what a chain changes and restores."""
        agent_at = self.domain.roles.agent_at
        return frozenset(a for a in facts if agent in a[1:] and a[0] != agent_at)

    def chains(self, plan: Plan) -> tuple[list[tuple[int, Step]], list[str]] | None:
        """The plan's work actions in order, each with its chain's number, and each
        chain's agent; None if the plan is not a valid sequence in start order."""
        facts = set(self.request.facts)
        rest = {a: self.private(a, facts) for a in self.agent_types}
        open_chain: dict[str, int] = {}
        work: list[tuple[int, Step]] = []
        owners: list[str] = []
        for action in plan.actions:
            if action.agent not in self.agent_types or \
                    not self.apply(self.domain.ground(action.name, action.args), facts):
                return None
            if action.name in self.travel_actions:
                continue
            if (chain := open_chain.get(action.agent)) is None:
                chain = open_chain[action.agent] = len(owners)
                owners.append(action.agent)
            work.append((chain, (action.name, action.args[1:])))
            if self.private(action.agent, facts) == rest[action.agent]:
                del open_chain[action.agent]
        return work, owners

    def travel_to(self, agent: str, facts: set[Atom],
                  target: GroundAction) -> tuple[_Travel, ...] | None:
        """The shortest travel of ``agent`` after which ``target``'s conditions on where
        it is hold (breadth first, at most MAX_TRAVEL actions); None if there is none."""
        agent_at = self.domain.roles.agent_at
        here = frozenset(a for a in facts if a[0] == agent_at and a[1] == agent)
        need = frozenset(a for part in target.cond_pos.values() for a in part
                         if a[0] == agent_at and a[1] == agent)
        key = (agent, here, need)
        if key not in self._paths:
            self._paths[key] = self._search_travel(agent, facts, here, need)
        return self._paths[key]

    def _search_travel(self, agent: str, facts: set[Atom], here: frozenset[Atom],
                       need: frozenset[Atom]) -> tuple[_Travel, ...] | None:
        frontier: list[tuple[frozenset[Atom], tuple[_Travel, ...]]] = [(here, ())]
        seen = {here}
        for _ in range(MAX_TRAVEL + 1):
            following = []
            for node, path in frontier:
                if need <= node:
                    return path
                for step in self._travel_of(agent):
                    if step.need_at <= node and not step.need_not_at & node and \
                            step.need_other <= facts and not step.need_not_other & facts:
                        after = (node - step.delete_at) | step.add_at
                        if after not in seen:
                            seen.add(after)
                            following.append((after, (*path, step)))
            frontier = following
        return None

    def _travel_of(self, agent: str) -> tuple[_Travel, ...]:
        if agent not in self._travel:
            self._travel[agent] = tuple(self._ground_travel(agent))
        return self._travel[agent]

    def _ground_travel(self, agent: str) -> Iterator[_Travel]:
        """Every ground travel action of ``agent`` whose other parameters are locations."""
        agent_at, locations = self.domain.roles.agent_at, self.request.scenario.locations
        for name in sorted(self.travel_actions):
            schema = self.domain.actions[name]
            if not self.admits(name, agent) or any(
                    t != self.domain.roles.location for _, t in schema.parameters[1:]):
                continue
            for rest in product(locations, repeat=len(schema.parameters) - 1):
                ground = self.domain.ground(name, (agent, *rest))
                pos = frozenset().union(*ground.cond_pos.values())
                neg = frozenset().union(*ground.cond_neg.values())
                need_at, need_other = _split(pos, agent_at, agent)
                need_not_at, need_not_other = _split(neg, agent_at, agent)
                yield _Travel(ground, need_at, need_not_at, need_other, need_not_other,
                              frozenset().union(*ground.delete.values()),
                              frozenset().union(*ground.add.values()))

    # -- values --------------------------------------------------------------------

    def cost(self, step: Step) -> float:
        """What the action adds to total-cost with the request's agent state."""
        if (known := self._costs.get(step)) is None:
            name, args = step
            term = self.domain.cost_terms.get(name)
            known = 0.0
            if term is not None:
                state = self.request.scenario.cost_model.agent(self.request.state, args[0])
                known = term.evaluate(state.knowledge, state.motivation,
                                      state.capacity_at(args[term.location]),
                                      self.request.scenario.base_cost)
            self._costs[step] = known
        return known

    def value_of_plan(self, plan: Plan) -> float:
        total = sum(self.cost((a.name, a.args)) for a in plan.actions)
        return total + self.request.scenario.time_weight * plan.makespan

    def value_of_steps(self, steps: Sequence[Step]) -> float:
        """The metric's value of ``steps`` scheduled as hrcplan.plan.schedule does."""
        free: dict[str, float] = {}
        touched: dict[Atom, float] = {}
        written: dict[Atom, float] = {}
        makespan, total = 0.0, 0.0
        for step in steps:
            agent, duration, reads, writes = self._touch(step)
            start = free.get(agent, 0.0)
            for atom in writes:
                if atom in touched:
                    start = max(start, touched[atom] + SEPARATION)
            for atom in reads:
                if atom in written:
                    start = max(start, written[atom] + SEPARATION)
            end = start + duration
            free[agent] = end
            for atom in reads | writes:
                touched[atom] = max(touched.get(atom, end), end)
            for atom in writes:
                written[atom] = max(written.get(atom, end), end)
            makespan = max(makespan, end)
            total += self.cost(step)
        return total + self.request.scenario.time_weight * makespan

    def _touch(self, step: Step) -> tuple[str, float, frozenset[Atom], frozenset[Atom]]:
        if (known := self._touches.get(step)) is None:
            ground = self.domain.ground(*step)
            known = self._touches[step] = (ground.agent, ground.duration, ground.reads(),
                                           ground.writes())
        return known


def _met(ground: GroundAction, facts: set[Atom], point: str) -> bool:
    return ground.cond_pos[point] <= facts and not ground.cond_neg[point] & facts


def _split(atoms: frozenset[Atom], agent_at: str,
           agent: str) -> tuple[frozenset[Atom], frozenset[Atom]]:
    """``atoms`` about where ``agent`` is, and the others."""
    mine = frozenset(a for a in atoms if a[0] == agent_at and a[1] == agent)
    return mine, atoms - mine


class _Search:
    """First-improvement local search over who does each chain, and in which order.

    A solution is the chains in an order, each with its agent; the sequence is
    each chain's work in turn (the scheduler puts the agents' chains side by
    side again). The candidates, in this fixed order: a chain given to another
    agent; a chain put right after another, done by that one's agent; two
    chains' agents swapped.
    """

    def __init__(self, model: _Model, work: list[tuple[int, Step]], owners: list[str]) -> None:
        self.model = model
        count = len(owners)
        self.steps: list[list[Step]] = [[s for c, s in work if c == i] for i in range(count)]
        self.able = [tuple(a for a in model.agent_types
                           if all(model.admits(n, a) for n, _ in self.steps[i]))
                     for i in range(count)]
        self.phases = (
            [("give", c, a) for c in range(count) for a in self.able[c]]
            + [("swap", c, d) for c in range(count) for d in range(c + 1, count)],
            [("after", c, d) for c in range(count) for d in range(count) if c != d])
        self.candidates = self.phases[0]
        self.solution: list[tuple[int, str]] = list(enumerate(owners))
        self.evaluated = 0

    def rebuild(self, solution: Sequence[tuple[int, str]],
                complete: bool = True) -> list[Step] | None:
        """The sequence of ``solution``, the travel each work action needs put before it;
        None if an action cannot be done or (``complete``) the goal is not reached."""
        model = self.model
        facts = set(model.request.facts)
        steps: list[Step] = []
        for chain, agent in solution:
            for name, rest in self.steps[chain]:
                ground = model.domain.ground(name, (agent, *rest))
                if not model.apply(ground, facts):
                    path = model.travel_to(agent, facts, ground)
                    if path is None or not all(model.apply(t.ground, facts) for t in path) \
                            or not model.apply(ground, facts):
                        return None
                    steps += [(t.ground.name, t.ground.args) for t in path]
                steps.append((name, ground.args))
        return steps if not complete or set(model.request.scenario.goal) <= facts else None

    def _neighbour(self, index: int) -> list[tuple[int, str]] | None:
        """Candidate ``index`` applied to the current solution (None: no change)."""
        kind, c, other = self.candidates[index]
        changed = list(self.solution)
        where = {chain: i for i, (chain, _) in enumerate(changed)}
        agent = changed[where[c]][1]
        if kind == "give":
            assert isinstance(other, str)
            if agent == other:
                return None
            changed[where[c]] = (c, other)
            return changed
        assert isinstance(other, int)
        theirs = changed[where[other]][1]
        if kind == "swap":
            if agent == theirs or agent not in self.able[other] or theirs not in self.able[c]:
                return None
            changed[where[c]], changed[where[other]] = (c, theirs), (other, agent)
            return changed
        if theirs not in self.able[c] or (where[c] == where[other] + 1 and agent == theirs):
            return None
        del changed[where[c]]
        changed.insert(changed.index(self.solution[where[other]]) + 1, (c, theirs))
        return changed

    def greedy(self) -> list[tuple[int, str]] | None:
        """The chains in the plan's order, each given to the agent with which the
        sequence so far is cheapest (the first such, in the scenario's order)."""
        solution: list[tuple[int, str]] = []
        for chain in range(len(self.steps)):
            options = []
            for agent in self.able[chain]:
                steps = self.rebuild([*solution, (chain, agent)], complete=False)
                if steps is not None:
                    options.append((self.model.value_of_steps(steps), agent))
            if not options:
                return None
            solution.append((chain, min(options, key=lambda o: o[0])[1]))
        return solution

    def run(self, iterations: int) -> tuple[list[Step] | None, float]:
        """The best sequence found and its value (None, inf: the plan cannot be rebuilt):
        the search from the plan's own allocation, then from the greedy one; on a tie
        the first."""
        found: tuple[list[Step] | None, float] = (None, float("inf"))
        for start in (list(self.solution), self.greedy()):
            if start is None or (steps := self.rebuild(start)) is None:
                continue
            self.solution = start
            value = self.model.value_of_steps(steps)
            for phase in (self.phases[0], self.phases[0] + self.phases[1]):
                self.candidates = phase
                steps, value = self._descend(steps, value, iterations)
            if value < found[1] - 1e-9:
                found = (steps, value)
        return found

    def _descend(self, best: list[Step], value: float,
                 iterations: int) -> tuple[list[Step], float]:
        """From ``best``: the candidates in turn, cyclically, each one that is cheaper
        taken, until a whole round is not or the budget is spent."""
        index, unchanged = 0, 0
        while unchanged < len(self.candidates) and self.evaluated < iterations:
            neighbour = self._neighbour(index)
            index, unchanged = (index + 1) % len(self.candidates), unchanged + 1
            if neighbour is None:
                continue
            self.evaluated += 1
            steps = self.rebuild(neighbour)
            if steps is None:
                continue
            if (candidate := self.model.value_of_steps(steps)) < value - 1e-9:
                best, value, self.solution, unchanged = steps, candidate, neighbour, 0
        return best, value
