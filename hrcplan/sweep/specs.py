"""What a sweep's runs are: specs, each fully determined by its fields."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field, replace
from pathlib import Path

from hrcplan.domain import Domain, scenario_domain
from hrcplan.scenario import Scenario, load_scenario
from hrcplan.simulate import DEFAULT_MAX_REPLANS
from hrcplan.sweep.row import Draw, Scalar
from hrcplan.timeline import Event


@dataclass(frozen=True)
class Inputs:
    """What a run reads from its files (the scenario, its domain), read once where the
    specs are made: a worker given them reads and checks no file (a Dask worker needs
    none on its disk)."""

    scenario: Scenario
    domain: Domain
    digest: str
    """Of the files' paths and contents: a worker keeps one Inputs per digest, whose domain keeps
    what it has grounded and rendered from run to run."""

    @classmethod
    def load(cls, path: Path) -> Inputs:
        scenario = load_scenario(path)
        domain = scenario_domain(scenario)
        files = [path, *sorted(p for p in scenario.domain_dir.iterdir() if p.is_file())]
        where = f"{path.resolve()}\0{scenario.domain_dir.resolve()}\0".encode()
        digest = hashlib.sha256(where + b"".join(p.read_bytes() for p in files)).hexdigest()
        return cls(scenario, domain, digest)

    def __getstate__(self) -> dict[str, object]:
        # The domain without what this process has grounded and rendered with it (its
        # template's compiled form does not pickle).
        return {"scenario": self.scenario, "domain": replace(self.domain),
                "digest": self.digest}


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
    duration_noise: float = field(default=0.0, repr=False)
    """The human actions' durations' coefficient of variation (hrcplan.worlds.simulated);
    a run with noise has it among its ``params`` too, which its digest covers."""
    dispatch: str = field(default="links", repr=False)
    """A DispatchMode value; other than links, it is among the ``params`` as well."""
    draw: Draw | None = field(default=None, repr=False)
    """What the experiment drew for the run, recorded in its row. Left out of the digest:
    the events and seed it was drawn into are in it already."""
    inputs: Inputs | None = field(default=None, repr=False, compare=False)
    """The ``scenario`` file as read (None: the worker reads it). Not part of what the run
    is: a spec's digest is of its fields and its files' contents."""
