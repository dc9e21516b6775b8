"""How an agent's state values become the costs a planner weighs (a scenario's
``cost_model``).

A component at value ``v`` of ``max_cost`` M makes a human action fail with probability
``p = v / M`` (the outcome model, DESIGN.md section 5). The cost the planner sees is:

- ``linear`` (the paper's, the default): the value itself, ``v``;
- ``expected``: the expected number of failed attempts before the action succeeds,
  retried until it does. Attempts are independent, so their number is geometric and the
  failures before the first success number ``p / (1 - p) = v / (M - v)`` on average.
  Scaled by M, ``M * v / (M - v)``, it prices a small value as ``linear`` does (the
  slope at 0 is 1) and grows without bound as failure becomes certain. At ``v = M`` the
  expectation is infinite; the cost is bounded at ``M * M`` (reached at
  ``v = M * M / (M + 1)``, 9.09 of 10: a failure probability of 91%), ten times
  ``linear``'s price of a certain failure at M = 10.

The mapping is applied to each component, where the state is rendered into a problem
(hrcplan.render) and where a plan's cost is computed in-process (hrcplan.improve), so
every domain that follows the agent-state convention gets it without change.
"""

from __future__ import annotations

from dataclasses import replace
from enum import Enum

from hrcplan.state import AgentState, StateModel

DIGITS = 6
"""Mapped costs are rounded to this many decimals, so the rendered problem stays short."""


class CostModel(Enum):
    """How a state value becomes a cost (see the module's docstring)."""

    LINEAR = "linear"
    EXPECTED = "expected"

    def cost(self, value: float, max_cost: float) -> float:
        """The cost of a component at ``value`` of ``max_cost``."""
        if self is CostModel.LINEAR:
            return value
        bound = max_cost * max_cost
        if value >= max_cost:
            return bound
        return round(min(bound, max_cost * value / (max_cost - value)), DIGITS)

    def of(self, state: AgentState, max_cost: float) -> AgentState:
        """An agent's state as the costs it stands for."""
        if self is CostModel.LINEAR:
            return state
        return replace(state, knowledge=self.cost(state.knowledge, max_cost),
                       motivation=self.cost(state.motivation, max_cost),
                       capacity_default=self.cost(state.capacity_default, max_cost),
                       capacity=tuple((loc, self.cost(v, max_cost))
                                      for loc, v in state.capacity))

    def agent(self, state: StateModel, agent: str) -> AgentState:
        """``agent``'s state in ``state``, as costs."""
        return self.of(state.of(agent), state.max_cost)


COST_MODELS = tuple(m.value for m in CostModel)
