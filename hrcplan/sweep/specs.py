"""What a sweep's runs are: specs, each fully determined by its fields."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from hrcplan.domain import Domain
from hrcplan.pipeline import scenario_domain
from hrcplan.scenario import Scenario, load_scenario
from hrcplan.simulate import DEFAULT_MAX_REPLANS
from hrcplan.sweep.row import Scalar
from hrcplan.timeline import Event


@dataclass(frozen=True)
class Inputs:
    """What a run reads from its files (the scenario, its domain), read once where the
    specs are made: a worker given them reads and checks no file (a Dask worker needs
    none on its disk)."""

    scenario: Scenario
    domain: Domain

    @classmethod
    def load(cls, path: Path) -> Inputs:
        scenario = load_scenario(path)
        return cls(scenario, scenario_domain(scenario))


@dataclass(frozen=True)
class RunSpec:
    """One simulated run of a sweep."""

    key: str
    group: str
    scenario: str
    seed: int
    model: bool = True
    planner: str = "kairos"
    max_replans: int = DEFAULT_MAX_REPLANS
    planner_seed: int = 1
    timeout_s: float = 30.0
    events: tuple[Event, ...] = ()
    timeline: str | None = None
    scenario_fields: tuple[tuple[str, float], ...] = ()
    """Scenario fields (base_cost, time_weight) that replace the file's values."""
    params: tuple[tuple[str, Scalar], ...] = ()
    sensing: str | None = None
    """A Sensing value; None: perfect with ``model``, none without."""
    sensor: tuple[tuple[str, float], ...] = ()
    """Noisy sensing: the SensorModel fields that differ from its defaults."""
    inputs: Inputs | None = field(default=None, repr=False, compare=False)
    """The ``scenario`` file as read (None: the worker reads it). Not part of what the run
    is: a spec's digest is of its fields and its files' contents."""
