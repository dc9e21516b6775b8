"""The agent state without an oracle: a Bayesian belief per human, from action outcomes.

The world is the outcome model of hrcplan.simulate: a human action fails only
through the run's failure causes, and a cause component at value v fails an
action it bears on with probability v / M (M = max_cost). The estimator sees
no state, only the outcome (succeeded or failed) of each human action and the
location it referred to, and keeps a discrete posterior per human over
single-cause **hypotheses**:

- ``none``: no cause; every action succeeds and the state is the nominal one;
- ``(component, location, level)``: one component is at ``level`` (one of
  M·i/N, i = 1..N, N = ``levels``), knowledge or motivation (bearing on every
  action), capacity everywhere (every action) or capacity at one location
  (the actions there).

**Prior.** P(none) = 1 - ``prior_cause``; the cause mass is split evenly over
the three components, capacity's half everywhere and half over the scenario's
locations, and evenly over the levels. The scenario's nominal values are the
state of ``none`` (they are costs, not failures, as in the outcome model).

**Update rule**, at each outcome of a human action at location x: first a
transition (a hazard per step: a cause recovers to ``none`` with probability
``recovery``, and ``none`` gains a cause drawn from the prior's cause mass with
probability ``onset``), then Bayes' rule with the likelihood 1 - level/M
(success) or level/M (failure) for the hypotheses that bear on x, and 1 or 0
for those that do not. The transition is what lets the belief recover when a
person recovers: a failure rules ``none`` out, but the next step gives it
back mass ``recovery``, which successes then raise.

**Costs.** By default the planner sees each component's **90% posterior
quantile** (``risk`` 0.9), rounded to 0.01: risk-averse, because a failed
action costs a replan out of a small budget and the time it took, which a
cost term does not price. With the prior's 70% on ``none`` the quantile is
the nominal value until an outcome says otherwise. ``risk`` None uses the
posterior mean instead (planning with it minimises the expected cost term,
and mean / M is the predictive probability of a failure); on the paper's
distracted example the mean keeps sending the human to wp5 until the replan
limit, the quantile gives up on wp5 after one failure.

**Replan trigger** (a dead band, which is the hysteresis): a change of belief
calls for a replan when some component's planning value has moved by at least
``threshold`` from the value the current plan was made with; every plan
resets the reference. Drift below the threshold never replans, and a belief
that wobbles around the planned value cannot flip the decision back and forth.

**Scale.** ``threshold`` (2), the planning values' rounding (0.01) and the
levels' (6 decimals) are written for M = 10 (UNITS): with another max_cost the
dead band is ``threshold`` · M/10, and the roundings have as many more decimals
as M is powers of ten below 10 (fewer above), so that a scenario with M = 1 or
M = 100 replans as one with M = 10 does on the same timeline scaled.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from hrcplan.scenario import AgentState, StateModel

GLOBAL = ("knowledge", "motivation", "capacity")
"""The components of a cause; capacity may also be at one location."""
UNITS = 10.0
"""The max_cost the estimator's constants are written in (the paper's, the default)."""


def _decimals(places: int, max_cost: float) -> int:
    """``places`` decimals at max_cost UNITS; one more for each power of ten max_cost is
    below it, one fewer for each above (the same precision, relative to max_cost)."""
    return places - round(math.log10(max_cost / UNITS))


@dataclass(frozen=True)
class EstimatorSettings:
    """The estimator's prior, transition and trigger (the manual's defaults, docs/controller.md)."""

    prior_cause: float = 0.3
    onset: float = 0.05
    recovery: float = 0.2
    levels: int = 10
    threshold: float = 2.0  # at max_cost UNITS; scaled with max_cost (Estimator.trigger)
    risk: float | None = 0.9

    def __post_init__(self) -> None:
        for name in ("prior_cause", "onset", "recovery"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} is a probability, in [0, 1]")
        if self.levels < 1:
            raise ValueError("levels must be 1 or more")
        if self.risk is not None and not 0.0 < self.risk < 1.0:
            raise ValueError("risk is a quantile, in (0, 1), or None for the mean")
        if self.threshold <= 0:
            raise ValueError("threshold must be above 0")


@dataclass(frozen=True)
class Hypothesis:
    """One component at ``level``; ``location`` only for capacity (None: everywhere).
    The hypothesis ``none`` has component ""."""

    component: str
    location: str | None
    level: float

    @property
    def is_none(self) -> bool:
        return not self.component

    def bears_on(self, location: str) -> bool:
        if self.is_none:
            return False
        return self.location is None or self.location == location

    def describe(self) -> str:
        if self.is_none:
            return "none"
        where = f" at {self.location}" if self.location else ""
        return f"{self.component}{where} = {self.level:g}"


NONE = Hypothesis("", None, 0.0)


def hypotheses(locations: Sequence[str], max_cost: float, levels: int) -> tuple[Hypothesis, ...]:
    """``none`` first, then each component's levels in a fixed order."""
    places = _decimals(6, max_cost)
    steps = [round(max_cost * i / levels, places) for i in range(1, levels + 1)]
    kinds: list[tuple[str, str | None]] = [(c, None) for c in GLOBAL]
    kinds += [("capacity", loc) for loc in locations]
    return (NONE, *(Hypothesis(c, loc, level) for c, loc in kinds for level in steps))


def prior_weights(space: Sequence[Hypothesis], locations: Sequence[str]) -> tuple[float, ...]:
    """The cause mass (summing to 1) of each hypothesis: components evenly, capacity's
    half everywhere and half over the locations, levels evenly; ``none`` has 0."""
    per_level = sum(1 for h in space if h.component == "knowledge")
    weights = []
    for h in space:
        if h.is_none:
            weights.append(0.0)
        elif h.component != "capacity":
            weights.append(1 / 3 / per_level)
        elif h.location is None:
            weights.append(1 / 6 / per_level if locations else 1 / 3 / per_level)
        else:
            weights.append(1 / 6 / per_level / len(locations))
    return tuple(weights)


@dataclass(frozen=True)
class Belief:
    """A posterior over ``space`` for one human: ``probs[i]`` is P(space[i])."""

    space: tuple[Hypothesis, ...]
    probs: tuple[float, ...]
    max_cost: float

    def __post_init__(self) -> None:
        if len(self.space) != len(self.probs):
            raise ValueError("one probability per hypothesis")
        if abs(sum(self.probs) - 1.0) > 1e-9:
            raise ValueError(f"probabilities sum to {sum(self.probs)}, not 1")

    @classmethod
    def prior(cls, locations: Sequence[str], max_cost: float,
              settings: EstimatorSettings) -> Belief:
        space = hypotheses(locations, max_cost, settings.levels)
        weights = prior_weights(space, locations)
        probs = [settings.prior_cause * w for w in weights]
        probs[0] = 1.0 - settings.prior_cause
        return cls(space, tuple(probs), max_cost)

    def step(self, settings: EstimatorSettings, weights: Sequence[float]) -> Belief:
        """One step of the transition: causes recover, ``none`` gains causes (``weights``)."""
        none = self.probs[0]
        rest = 1.0 - none
        new_none = none * (1.0 - settings.onset) + rest * settings.recovery
        probs = [new_none] + [p * (1.0 - settings.recovery) + none * settings.onset * w
                              for p, w in zip(self.probs[1:], weights[1:], strict=True)]
        return Belief(self.space, _normalised(probs), self.max_cost)

    def likelihood(self, location: str, success: bool) -> tuple[float, ...]:
        """P(the outcome | each hypothesis) for an action at ``location``."""
        out = []
        for h in self.space:
            fail = min(h.level, self.max_cost) / self.max_cost if h.bears_on(location) else 0.0
            out.append(1.0 - fail if success else fail)
        return tuple(out)

    def update(self, location: str, success: bool) -> Belief:
        """Bayes' rule for one outcome; an outcome no hypothesis explains leaves the
        belief as it was (it cannot come from the outcome model)."""
        joint = [p * lk for p, lk in zip(self.probs, self.likelihood(location, success),
                                         strict=True)]
        if sum(joint) <= 0.0:
            return self
        return Belief(self.space, _normalised(joint), self.max_cost)

    def marginal(self, component: str, location: str | None,
                 nominal: float) -> list[tuple[float, float]]:
        """The posterior of one component's value (capacity at ``location``), as sorted
        (value, probability) pairs."""
        values: dict[float, float] = {}
        for h, p in zip(self.space, self.probs, strict=True):
            applies = h.component == component and (
                component != "capacity" or h.location is None or h.location == location)
            value = h.level if applies else nominal
            values[value] = values.get(value, 0.0) + p
        return sorted(values.items())

    def mean(self, component: str, location: str | None, nominal: float) -> float:
        """The posterior mean of one component (capacity at ``location``)."""
        return sum(v * p for v, p in self.marginal(component, location, nominal))

    def quantile(self, component: str, location: str | None, nominal: float,
                 q: float) -> float:
        """The smallest value whose posterior probability of not being exceeded is q."""
        total = 0.0
        pairs = self.marginal(component, location, nominal)
        for value, p in pairs:
            total += p
            if total >= q - 1e-12:
                return value
        return pairs[-1][0]

    def cost(self, component: str, location: str | None, nominal: float,
             risk: float | None) -> float:
        if risk is None:
            return self.mean(component, location, nominal)
        return self.quantile(component, location, nominal, risk)

    def state(self, nominal: AgentState, locations: Iterable[str],
              risk: float | None = None) -> AgentState:
        """The state the planner sees: each component's posterior mean (``risk`` None) or
        its ``risk``-quantile, rounded to 0.01 (at max_cost 10; scaled with it)."""
        places = _decimals(2, self.max_cost)

        def value(component: str, location: str | None, nominal: float) -> float:
            return round(self.cost(component, location, nominal, risk) + 0.0,
                         places) + 0.0  # + 0.0: never -0.0

        # Capacity at a location outside ``locations``: only capacity everywhere bears on it.
        default = value("capacity", None, nominal.capacity_default)
        capacity = []
        for loc in locations:
            at = value("capacity", loc, nominal.capacity_at(loc))
            if at != default:
                capacity.append((loc, at))
        return AgentState(knowledge=value("knowledge", None, nominal.knowledge),
                          motivation=value("motivation", None, nominal.motivation),
                          capacity_default=default, capacity=tuple(sorted(capacity)))

    def top(self, n: int = 2) -> list[tuple[Hypothesis, float]]:
        """The ``n`` most probable hypotheses (ties in the space's order)."""
        ranked = sorted(zip(self.space, self.probs, strict=True), key=lambda hp: -hp[1])
        return ranked[:n]

    def describe(self) -> str:
        return ", ".join(f"P({h.describe()}) {p:.2f}" for h, p in self.top())


def _normalised(values: Sequence[float]) -> tuple[float, ...]:
    total = sum(values)
    return tuple(v / total for v in values)


class Estimator:
    """The beliefs of one run's controller about each human, and its replan trigger."""

    def __init__(self, nominal: StateModel, humans: Iterable[str], locations: Sequence[str],
                 settings: EstimatorSettings | None = None) -> None:
        self.settings = settings or EstimatorSettings()
        self.nominal, self.locations = nominal, tuple(locations)
        self.beliefs = {h: Belief.prior(self.locations, nominal.max_cost, self.settings)
                        for h in sorted(humans)}
        first = next(iter(self.beliefs.values()), None)
        self.weights = prior_weights(first.space, self.locations) if first else ()
        self.planned: StateModel | None = None

    def observe(self, agent: str, location: str, success: bool) -> None:
        """One outcome of ``agent``'s action at ``location``: a step, then Bayes' rule."""
        if agent in self.beliefs:
            belief = self.beliefs[agent].step(self.settings, self.weights)
            self.beliefs[agent] = belief.update(location, success)

    def expect(self, agent: str, component: str, location: str | None) -> None:
        """An action the controller dispatched reset ``component`` (an interaction that
        succeeded): the causes it names are gone, their mass goes to ``none``."""
        if agent not in self.beliefs:
            return
        belief = self.beliefs[agent]
        gone = [h.component == component and (location is None or h.location in (None, location))
                for h in belief.space]
        moved = sum(p for p, g in zip(belief.probs, gone, strict=True) if g)
        probs = [0.0 if g else p for p, g in zip(belief.probs, gone, strict=True)]
        probs[0] += moved
        self.beliefs[agent] = Belief(belief.space, _normalised(probs), belief.max_cost)

    def observe_value(self, agent: str, component: str, location: str | None,
                      value: float) -> None:
        """A report of one component's value (``run``'s state messages): under single
        causes, the value itself if it is not the nominal one (the nearest level), else
        no cause of that component there."""
        if agent not in self.beliefs:
            return
        belief, nominal = self.beliefs[agent], self.nominal.of(agent)
        at = location or (self.locations[0] if self.locations else None)
        base = nominal.knowledge if component == "knowledge" else \
            nominal.motivation if component == "motivation" else \
            nominal.capacity_at(at) if at else nominal.capacity_default
        bears = [h.component == component and (location is None or h.location in (None, location))
                 for h in belief.space]
        if value == base:
            keep = [not b for b in bears]
        else:
            levels = [h.level for h, b in zip(belief.space, bears, strict=True) if b]
            nearest = min(levels, key=lambda level: (abs(level - value), level))
            exact = location if component == "capacity" else None
            keep = [h.component == component and h.location == exact and h.level == nearest
                    for h in belief.space]
        probs = [p if k else 0.0 for p, k in zip(belief.probs, keep, strict=True)]
        if sum(probs) <= 0.0:  # the report refutes the whole belief: the prior, as it allows
            prior = Belief.prior(self.locations, belief.max_cost, self.settings)
            probs = [p if k else 0.0 for p, k in zip(prior.probs, keep, strict=True)]
        self.beliefs[agent] = Belief(belief.space, _normalised(probs), belief.max_cost)

    def state(self) -> StateModel:
        """The state to plan with: the nominal one, each human's by its posterior mean."""
        model = self.nominal
        for agent, belief in self.beliefs.items():
            model = model.with_agent(agent, belief.state(self.nominal.of(agent),
                                                         self.locations, self.settings.risk))
        return model

    def plan_made(self, state: StateModel) -> None:
        """The reference of the trigger: the state the current plan was made with."""
        self.planned = state

    def trigger(self) -> str | None:
        """Why the belief calls for a replan (None: it does not), per the dead band."""
        if self.planned is None:
            return None
        now = self.state()
        band = self.settings.threshold * (self.nominal.max_cost / UNITS)
        for agent in self.beliefs:
            old, new = self.planned.of(agent), now.of(agent)
            pairs = [("knowledge", old.knowledge, new.knowledge),
                     ("motivation", old.motivation, new.motivation)]
            pairs += [(f"capacity at {loc}", old.capacity_at(loc), new.capacity_at(loc))
                      for loc in self.locations]
            for name, before, after in pairs:
                if abs(after - before) >= band:
                    return (f"belief: {agent} {name} {before:g} -> {after:g} "
                            f"({self.beliefs[agent].describe()})")
        return None

    def describe(self, agent: str) -> str:
        return self.beliefs[agent].describe() if agent in self.beliefs else ""
