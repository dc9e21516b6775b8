"""Sweeps: many seeded simulated runs, in parallel, resumable, aggregated.

A sweep is a list of RunSpecs, each fully determined by its fields (the
random draws are made when the specs are built, in hrcplan.experiments, from the
sweep's seed), so a run gives the same row whichever worker runs it and whenever.
Rows are appended to ``runs.jsonl`` as runs finish; aggregates are computed
from the rows in spec order, so they do not depend on the order runs finish.
"""

from __future__ import annotations

import contextlib
import csv
import errno
import fcntl
import hashlib
import io
import itertools
import json
import os
import queue
import random
import signal
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from hrcplan.cache import PlanCache
from hrcplan.domain import scenario_domain
from hrcplan.errors import ExecutorError, InputError, OutputError
from hrcplan.files import make_dir, write_whole
from hrcplan.pipeline import planner_named
from hrcplan.planners import Options
from hrcplan.prctl import PR_SET_PDEATHSIG, become_subreaper, prctl
from hrcplan.process import end_running_planners, remove_ended
from hrcplan.scenario import Scenario, load_scenario
from hrcplan.sensing import SensorModel, sensing_of
from hrcplan.simulate import DEFAULT_MAX_REPLANS, Outcome, Run, Settings, simulate
from hrcplan.timeline import Event, Timeline, load_timeline
from hrcplan.twin import domain_state_effects

DASK_CONNECT_S = 10
RUNS_FILE = "runs.jsonl"
SWEEP_FILE = "sweep.json"
LOCK_FILE = ".lock"
SYNC_S = 1.0
"""How often finished rows are forced to disk: a power cut loses at most this much of
a sweep (its runs are rerun by --resume); syncing every row took longer than
running it when its plans came from the cache."""
EXTENSIBLE = ("runs", "costs")
"""Settings a resumed sweep may change: more runs or more points add runs."""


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
    params: tuple[tuple[str, Any], ...] = ()
    sensing: str | None = None
    """A Sensing value; None: perfect with ``model``, none without."""
    sensor: tuple[tuple[str, float], ...] = ()
    """Noisy sensing: the SensorModel fields that differ from its defaults."""


def execute(spec: RunSpec, cache_dir: str | None = None) -> dict[str, Any]:
    """Run one spec (in any process) and return its row.

    A planner that finds no plan, times out or crashes makes a failed run (the
    simulator records why); anything else wrong stops the sweep.
    """
    scenario, fields = _scenario(spec.scenario), dict(spec.scenario_fields)
    scenario = replace(scenario, base_cost=fields.get("base_cost", scenario.base_cost),
                       time_weight=fields.get("time_weight", scenario.time_weight))
    events = spec.events
    if spec.timeline is not None:
        events = _timeline(spec.timeline, spec.scenario).events + events
    settings = Settings(sensing=sensing_of(spec.model, spec.sensing),
                        max_replans=spec.max_replans, seed=spec.seed,
                        sensor=SensorModel(**dict(spec.sensor)))
    cache = PlanCache(Path(cache_dir)) if cache_dir else None
    planner = planner_named(spec.planner, Options(timeout_s=spec.timeout_s,
                                                  seed=spec.planner_seed), cache=cache)
    domain = scenario_domain(scenario)
    run = simulate(scenario, Timeline(events), planner, settings, domain=domain)
    # Interactions are the actions with effects on an agent's state, in a domain with any.
    effects = domain_state_effects(domain)
    interactions = {"interactions": sum(e.action.name in effects for e in run.executed
                                        if e.outcome is Outcome.SUCCEEDED)} if effects else {}
    return {"key": spec.key, "group": spec.group, **dict(spec.params), "model": spec.model,
            **({"sensing": spec.sensing} if spec.sensing else {}),
            "seed": spec.seed, **run_row(run), **interactions}


_SCENARIOS: dict[tuple[str, bytes | None], Scenario] = {}
_TIMELINES: dict[tuple[str, bytes | None, str, bytes | None], Timeline] = {}


def _contents(path: str) -> bytes | None:
    try:
        return Path(path).read_bytes()
    except OSError:
        return None  # loading it then says what is wrong


def _scenario(path: str) -> Scenario:
    """The scenario in ``path``, loaded once per process for the same file contents:
    a sweep's runs share a few scenarios, and reading YAML takes longer than a run."""
    key = (path, _contents(path))
    if key not in _SCENARIOS:
        _SCENARIOS[key] = load_scenario(Path(path))
    return _SCENARIOS[key]


def _timeline(path: str, scenario_path: str) -> Timeline:
    """The timeline in ``path`` for that scenario, loaded once per process the same way."""
    key = (scenario_path, _contents(scenario_path), path, _contents(path))
    if key not in _TIMELINES:
        scenario = _scenario(scenario_path)
        _TIMELINES[key] = load_timeline(Path(path), scenario, scenario_domain(scenario).actions)
    return _TIMELINES[key]


def spec_hashes(specs: Sequence[RunSpec]) -> dict[str, str]:
    """Per key, what its run is made of, input files' contents included: a resumed
    sweep reruns a key whose spec or inputs changed. Each set of input files
    (scenario, timeline, the scenario's domain) is read once."""
    inputs: dict[tuple[str, str | None], bytes] = {}
    hashes = {}
    for spec in specs:
        files = (spec.scenario, spec.timeline)
        if files not in inputs:
            inputs[files] = _input_digest(*files)
        digest = hashlib.sha256(repr(spec).encode("utf-8") + inputs[files])
        hashes[spec.key] = digest.hexdigest()[:16]
    return hashes


def _input_digest(scenario: str, timeline: str | None) -> bytes:
    domain = load_scenario(Path(scenario)).domain_dir
    paths = [Path(scenario), *([Path(timeline)] if timeline else []),
             *sorted(p for p in domain.iterdir() if p.is_file())]
    return hashlib.sha256(b"".join(p.read_bytes() for p in paths)).digest()


def run_row(run: Run) -> dict[str, Any]:
    after = None
    if len(run.plans) > 1:
        after = {a: sum(x.agent == a for x in run.plans[1].actions) for a in run.agents}
    return {"success": run.success, "replans": run.replans, "executed": len(run.executed),
            "failed": run.failed, "assigned": run.assigned(), "succeeded": run.succeeded(),
            "first_replan_assigned": after, "makespan": run.makespan,
            "planner_time_s": round(run.planner_time_s, 6), "ended": run.ended}


# -- running many ----------------------------------------------------------------


@dataclass(frozen=True)
class Execution:
    """Where runs go: local processes, or a Dask distributed cluster."""

    workers: int = field(default_factory=lambda: os.cpu_count() or 1)
    executor: str = "local"
    scheduler: str | None = None
    cache_dir: Path | None = None

    def __post_init__(self) -> None:
        if self.workers < 1:
            raise InputError(f"--workers: {self.workers}; give 1 or more")
        if self.executor not in ("local", "dask"):
            raise InputError(f"--executor: {self.executor!r}; use local or dask")
        if self.executor == "dask" and not self.scheduler:
            raise InputError("--executor dask needs --scheduler ADDRESS (e.g. tcp://host:8786)")


def _completed(specs: Sequence[RunSpec], how: Execution) -> Iterator[dict[str, Any]]:
    """Each spec's row, in the order the runs finish."""
    cache = str(how.cache_dir) if how.cache_dir else None
    if how.executor == "dask":
        yield from _dask_completed(specs, how, cache)
    elif how.workers == 1:
        for spec in specs:
            yield execute(spec, cache)
    else:
        pool = ProcessPoolExecutor(max_workers=how.workers, initializer=_start_worker,
                                   initargs=(os.getpid(),))
        # Finished runs come through a queue their futures put themselves in: waiting on
        # the futures themselves (as_completed) takes each one's lock in turn, and a
        # signal that ends the command mid-way left locks held that the shutdown below
        # then waited for, for good.
        ended: queue.SimpleQueue[Future[dict[str, Any]]] = queue.SimpleQueue()
        finished = False
        try:
            for spec in _in_turn(specs):
                pool.submit(execute, spec, cache).add_done_callback(ended.put)
            for _ in specs:
                yield ended.get().result()
            finished = True
        except BrokenProcessPool:
            raise ExecutorError("a sweep worker process died (killed, or out of memory); the "
                                "runs that finished are kept: run the same command with "
                                "--resume to complete the sweep") from None
        finally:
            if not finished:  # stopped early: end the workers and their planners now
                _terminate_workers(pool)
            pool.shutdown(wait=True, cancel_futures=True)  # the workers are ended


def _in_turn(specs: Sequence[RunSpec]) -> list[RunSpec]:
    """The specs a group at a time in turn (1a, 1b, 2a, 2b, 1a, ...): workers running at
    once then mostly plan for different cases, rather than one waiting for the other's
    plan of the problem that both a case's runs start with."""
    groups: dict[str, list[RunSpec]] = {}
    for spec in specs:
        groups.setdefault(spec.group, []).append(spec)
    return [spec for turn in itertools.zip_longest(*groups.values()) for spec in turn
            if spec is not None]


def _start_worker(parent: int) -> None:
    """Set up a sweep worker: it ends, with its planner, when the sweep's main process
    ends, even by kill -9 (Linux: the parent-death signal)."""
    for name in ("SIGTERM", "SIGHUP"):
        signal.signal(getattr(signal, name), _worker_terminated)
    prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    become_subreaper()
    if os.getppid() != parent:  # the parent died before the signal was set up
        _worker_terminated(signal.SIGTERM, None)


def _worker_terminated(signum: int, frame: object) -> None:
    end_running_planners()
    remove_ended()
    os._exit(128 + signum)


def _terminate_workers(pool: ProcessPoolExecutor) -> None:
    # The executor has no public way to stop busy workers before Python 3.14.
    processes = getattr(pool, "_processes", None) or {}
    for process in list(processes.values()):
        with contextlib.suppress(OSError, AttributeError):
            process.terminate()


def _dask_completed(specs: Sequence[RunSpec], how: Execution,
                    cache: str | None) -> Iterator[dict[str, Any]]:
    from distributed import Client
    from distributed import as_completed as dask_completed

    try:
        client = Client(how.scheduler, timeout=DASK_CONNECT_S)  # type: ignore[no-untyped-call]
    except (OSError, ValueError) as e:
        raise ExecutorError(f"--scheduler {how.scheduler}: cannot reach the Dask scheduler "
                            f"({e}); check the address and that the scheduler runs") from None
    with client:
        futures = client.map(execute, list(specs), cache_dir=cache, pure=False)
        for future in dask_completed(futures):  # type: ignore[no-untyped-call]
            yield future.result()


@contextlib.contextmanager
def results_lock(out: Path) -> Iterator[None]:
    """Hold ``out`` for one sweep: a second sweep on the same directory is refused, so
    that two never append to one runs.jsonl (an advisory lock, released on exit)."""
    make_dir(out)
    try:
        lock = (out / LOCK_FILE).open("a")
    except OSError as e:
        raise OutputError(f"{out / LOCK_FILE}: cannot write: {e.strerror}; choose another "
                          "--out") from None
    with lock:
        try:
            fcntl.flock(lock.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise OutputError(f"{out}: another sweep is writing its results here; wait for it "
                              "to end, or choose another --out") from None
        except OSError:
            pass  # a file system without locks: go on unprotected, as before
        yield


def open_results(out: Path, config: dict[str, Any], resume: bool) -> dict[str, dict[str, Any]]:
    """Make ``out`` ready for a sweep; return the rows an earlier run of it finished.

    ``config`` describes the sweep: a resumed sweep must have the same, and a
    directory that holds results is only reused with ``resume``.
    """
    make_dir(out)
    runs_path, config_path = out / RUNS_FILE, out / SWEEP_FILE
    if not runs_path.exists() or not _read(runs_path).strip():
        # Nothing finished here (a sweep that never ran a run): start afresh.
        write_whole(config_path, json.dumps(config, indent=2, sort_keys=True) + "\n")
        return {}
    if not resume:
        raise InputError(f"{out}: holds results of an earlier sweep; add --resume to "
                         "complete it, or choose another --out (or delete this directory)")
    _check_config(config_path, config)
    write_whole(config_path, json.dumps(config, indent=2, sort_keys=True) + "\n")
    return _read_rows(runs_path)


def run_sweep(specs: Sequence[RunSpec], out: Path, how: Execution,
              done: dict[str, dict[str, Any]],
              progress: Callable[[int, int], None] | None = None) -> list[dict[str, Any]]:
    """Run the specs not ``done``, appending each row to ``out`` as it finishes.

    Returns every row, in spec order.
    """
    current = spec_hashes(specs)
    done = {k: v for k, v in done.items() if current.get(k) == v.get("spec")}
    missing = [s for s in specs if s.key not in done]
    if progress:
        progress(len(done), len(specs))
    try:
        sink = (out / RUNS_FILE).open("ab", buffering=0)
    except OSError as e:
        raise OutputError(f"{out / RUNS_FILE}: cannot write: {e.strerror}") from None
    synced = time.monotonic()
    with sink:
        for row in _completed(missing, how):
            row = {"key": row["key"], "spec": current[row["key"]], **row}
            sync = time.monotonic() - synced >= SYNC_S
            _append(sink, out / RUNS_FILE, (json.dumps(row) + "\n").encode("utf-8"), sync)
            if sync:
                synced = time.monotonic()
            done[row["key"]] = row
            if progress:
                progress(len(done), len(specs))
        os.fsync(sink.fileno())
    return [done[s.key] for s in specs]


def _append(sink: io.FileIO, path: Path, line: bytes, sync: bool) -> None:
    """Append a whole line (and with ``sync`` force the file to disk); if that fails,
    leave no part of it. An unbuffered write survives a crash of this process; syncing
    every row took longer than running it when its plans came from the cache."""
    size = os.fstat(sink.fileno()).st_size
    try:
        view = memoryview(line)
        while view:
            view = view[sink.write(view) or 0:]
        if sync:
            os.fsync(sink.fileno())
    except OSError as e:
        with contextlib.suppress(OSError):
            os.ftruncate(sink.fileno(), size)
        full = " (the disk is full)" if e.errno == errno.ENOSPC else ""
        raise OutputError(f"{path}: cannot write{full}: {e.strerror}; the runs written so far "
                          "are kept: make room and run the same command with --resume"
                          ) from None


def _read(path: Path) -> str:
    """A results file as text; bytes that are not UTF-8 make an error naming the file."""
    if not path.is_file():  # a device such as /dev/zero would never end
        raise InputError(f"{path}: not a regular file; choose another --out")
    try:
        return path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as e:
        raise InputError(f"{path}: byte {e.start + 1} is not UTF-8; the file was damaged or "
                         "edited; choose another --out (or delete this directory)") from None
    except OSError as e:
        raise InputError(f"{path}: cannot read: {e.strerror}") from None


def _check_config(path: Path, config: dict[str, Any]) -> None:
    try:
        earlier = json.loads(path.read_bytes().decode("utf-8"))
        if not isinstance(earlier, dict):
            raise ValueError
    except (OSError, ValueError):
        raise InputError(f"{path}: missing or unreadable; cannot tell which sweep these "
                         "results belong to; choose another --out") from None
    now = json.loads(json.dumps(config))
    changed = sorted(k for k in set(earlier) | set(now)
                     if k not in EXTENSIBLE and earlier.get(k) != now.get(k))
    if changed:
        raise InputError(f"{path}: these results come from a sweep with other settings "
                         f"({', '.join(changed)}); use the same settings, or another --out "
                         "(or delete that directory)")


def _read_rows(path: Path) -> dict[str, dict[str, Any]]:
    """The rows already written; a last line cut off by a crash is dropped."""
    rows: dict[str, dict[str, Any]] = {}
    if not path.exists():
        return rows
    lines = _read(path).splitlines(keepends=True)
    kept = []
    for number, line in enumerate(lines, 1):
        try:
            row = json.loads(line)
            if not _is_row(row):
                raise ValueError
        except ValueError:  # json.JSONDecodeError is one
            if number == len(lines):
                break
            raise InputError(f"{path}: line {number} is not a result row; the file was "
                             "edited or damaged; remove that line or choose another --out"
                             ) from None
        rows[row["key"]] = row
        kept.append(line if line.endswith("\n") else line + "\n")
    write_whole(path, "".join(kept))
    return rows


ROW_FIELDS: dict[str, type | tuple[type, ...]] = {
    "key": str, "spec": str, "group": str, "success": bool, "replans": int, "executed": int,
    "failed": int, "assigned": dict, "succeeded": dict, "makespan": (int, float)}


def _is_row(row: Any) -> bool:
    """A row as run_sweep writes it: the fields the aggregates read, of their types."""
    return isinstance(row, dict) and all(
        isinstance(row.get(k), t) and (t is bool or not isinstance(row.get(k), bool))
        for k, t in ROW_FIELDS.items()) and all(
        isinstance(v, int) and not isinstance(v, bool)
        for k in ("assigned", "succeeded") for v in row[k].values())


# -- aggregates ----------------------------------------------------------------


Z95 = 1.959963984540054
"""The standard normal quantile of a two-sided 95% interval."""
BOOTSTRAP_RESAMPLES = 1000
BOOTSTRAP_SEED = "hrcplan/bootstrap"
"""Resamples are drawn from a generator seeded with this, so intervals are reproducible."""


def aggregate(rows: Sequence[dict[str, Any]], agents: Sequence[str]) -> dict[str, Any]:
    """Table I's columns over a group of runs (percentages of actions summed over runs).

    Each ``*_ci`` is a 95% interval ``[lo, hi]`` in the unit of its column:
    ``success_ci`` Wilson's score interval for the success rate; ``replans_ci``,
    ``failed_pct_ci`` and ``assigned_pct_ci`` percentile bootstrap intervals
    (runs resampled, BOOTSTRAP_RESAMPLES times, from a fixed seed).
    """
    n = len(rows)
    executed = sum(r["executed"] for r in rows)
    assigned = {a: sum(r["assigned"].get(a, 0) for r in rows) for a in agents}
    succeeded = {a: sum(r["succeeded"].get(a, 0) for r in rows) for a in agents}
    successes = sum(bool(r["success"]) for r in rows)
    intervals = _bootstrap(rows, agents)
    return {
        "runs": n,
        "success_rate": pct(successes, n),
        "success_ci": wilson(successes, n),
        "replans": round(sum(r["replans"] for r in rows) / n, 2) if n else 0.0,
        "replans_ci": intervals["replans"],
        "failed_pct": pct(sum(r["failed"] for r in rows), executed),
        "failed_pct_ci": intervals["failed_pct"],
        "assigned_pct": {a: pct(assigned[a], sum(assigned.values())) for a in agents},
        "assigned_pct_ci": {a: intervals[f"assigned/{a}"] for a in agents},
        "succeeded_pct": {a: pct(succeeded[a], sum(succeeded.values())) for a in agents},
    }


def wilson(successes: int, n: int) -> list[float]:
    """Wilson's 95% score interval for ``successes`` of ``n``, in percent.

    Unlike the normal approximation it stays inside [0, 100] and is not empty at 0 or
    n successes (the paper's 100% of 40 runs is [91.24, 100]); no runs: [0, 100].
    """
    if n == 0:
        return [0.0, 100.0]
    p, z2 = successes / n, Z95 * Z95
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = Z95 / (1 + z2 / n) * (p * (1 - p) / n + z2 / (4 * n * n)) ** 0.5
    return [round(100 * max(0.0, centre - half), 2), round(100 * min(1.0, centre + half), 2)]


def _bootstrap(rows: Sequence[dict[str, Any]], agents: Sequence[str]) -> dict[str, list[float]]:
    """Percentile bootstrap 95% intervals of the mean replans and the pooled percentages."""
    n = len(rows)
    columns = {"replans": [r["replans"] for r in rows], "failed": [r["failed"] for r in rows],
               "executed": [r["executed"] for r in rows],
               **{f"assigned/{a}": [r["assigned"].get(a, 0) for r in rows] for a in agents}}
    everyone = [sum(r["assigned"].get(a, 0) for a in agents) for r in rows]
    names = ["replans", "failed_pct", *(f"assigned/{a}" for a in agents)]
    if n == 0:
        return {name: [0.0, 0.0] for name in names}
    draws = random.Random(BOOTSTRAP_SEED)
    stats: dict[str, list[float]] = {name: [] for name in names}
    for _ in range(BOOTSTRAP_RESAMPLES):
        sample = [draws.randrange(n) for _ in range(n)]
        stats["replans"].append(sum(columns["replans"][i] for i in sample) / n)
        stats["failed_pct"].append(pct(sum(columns["failed"][i] for i in sample),
                                       sum(columns["executed"][i] for i in sample)))
        total = sum(everyone[i] for i in sample)
        for a in agents:
            stats[f"assigned/{a}"].append(
                pct(sum(columns[f"assigned/{a}"][i] for i in sample), total))
    low, high = int(0.025 * BOOTSTRAP_RESAMPLES), int(0.975 * BOOTSTRAP_RESAMPLES) - 1
    result = {}
    for name, values in stats.items():
        values.sort()
        result[name] = [round(values[low], 2), round(values[high], 2)]
    return result


def pct(part: float, whole: float) -> float:
    """``part`` as a percentage of ``whole``, to 2 decimals (0 when whole is 0)."""
    return round(100.0 * part / whole, 2) if whole else 0.0


def grouped(rows: Iterable[dict[str, Any]]) -> dict[str, list[dict[str, Any]]]:
    groups: dict[str, list[dict[str, Any]]] = {}
    for row in rows:
        groups.setdefault(row["group"], []).append(row)
    return groups


def rows_csv(rows: Sequence[dict[str, Any]], agents: Sequence[str]) -> str:
    """One line per run; per-agent counts in their own columns."""
    flat = []
    for row in rows:
        line = {k: v for k, v in row.items()
                if k not in ("spec", "assigned", "succeeded", "first_replan_assigned")}
        for a in agents:
            line[f"assigned_{a}"] = row["assigned"].get(a, 0)
            line[f"succeeded_{a}"] = row["succeeded"].get(a, 0)
        flat.append(line)
    return records_csv(flat)


def records_csv(records: Sequence[dict[str, Any]]) -> str:
    """Records as CSV, columns in the order they first appear."""
    buffer = io.StringIO()
    columns = list(dict.fromkeys(k for record in records for k in record))
    writer = csv.DictWriter(buffer, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    writer.writerows(records)
    return buffer.getvalue()
