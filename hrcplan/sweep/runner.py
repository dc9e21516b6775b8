"""Running a sweep's specs: one at a time, in local worker processes, or on a Dask
cluster; a worker ends with its planners when the sweep does."""

from __future__ import annotations

import contextlib
import functools
import itertools
import os
import queue
import signal
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field, replace
from pathlib import Path

from hrcplan.cache import PlanCache
from hrcplan.clock import DispatchMode
from hrcplan.controller import Ending
from hrcplan.errors import ExecutorError, InputError, OutputError
from hrcplan.pipeline import Around, Planner, PlanRequest, PlanResult, planner_named
from hrcplan.planners import Options
from hrcplan.prctl import PR_SET_PDEATHSIG, become_subreaper, prctl
from hrcplan.process import end_running_planners, remove_ended
from hrcplan.sensing import SensorModel, sensing_of
from hrcplan.simulate import Outcome, Run, Settings, simulate
from hrcplan.sweep.row import Row, Scalar, Tally, params
from hrcplan.sweep.specs import Inputs, RunSpec
from hrcplan.sweep.store import RUNS_FILE, append, spec_hashes
from hrcplan.timeline import Timeline, load_timeline
from hrcplan.twin import domain_state_effects
from hrcplan.worlds.simulated import DurationNoise

DASK_CONNECT_S = 10
SYNC_S = 1.0
"""How often finished rows are forced to disk: a power cut loses at most this much of
a sweep (its runs are rerun by --resume); syncing every row took longer than
running it when its plans came from the cache."""


def execute(spec: RunSpec, cache_dir: str | None = None) -> Row:
    """Run one spec (in any process) and return its row (its ``spec`` digest is left
    empty: the sweep fills it in).

    A planner that finds no plan, times out or crashes makes a failed run (the
    simulator records why); anything else wrong stops the sweep.
    """
    inputs = _INPUTS.setdefault(spec.inputs.digest, spec.inputs) if spec.inputs \
        else _load(spec.scenario)
    # The scenario itself where the spec changes none of its fields: a sweep's runs then
    # share one, which the problems rendered and the plans kept are keyed by (an equal
    # copy a run is compared field by field, each time).
    scenario, fields = inputs.scenario, dict(spec.scenario_fields)
    if fields:
        scenario = replace(scenario, base_cost=fields.get("base_cost", scenario.base_cost),
                           time_weight=fields.get("time_weight", scenario.time_weight))
    events = spec.events
    if spec.timeline is not None:
        events = _timeline(spec.timeline, inputs).events + events
    settings = Settings(sensing=sensing_of(spec.model, spec.sensing),
                        max_replans=spec.max_replans, seed=spec.seed,
                        sensor=SensorModel(**dict(spec.sensor)),
                        dispatch=DispatchMode(spec.dispatch))
    planner = _Spending(_planner(spec.planner, spec.timeout_s, spec.planner_seed, cache_dir))
    run = simulate(scenario, Timeline(events), planner, settings, domain=inputs.domain,
                   durations=DurationNoise(spec.duration_noise))
    # Interactions are the actions with effects on an agent's state, in a domain with any.
    effects = domain_state_effects(inputs.domain)
    interactions = sum(e.action.name in effects for e in run.executed
                       if e.outcome is Outcome.SUCCEEDED) if effects else None
    # The run's own model and sensing replace a parameter of that name, in its place.
    own: dict[str, Scalar] = {"model": spec.model,
                              **({"sensing": spec.sensing} if spec.sensing else {})}
    row = run_row(run, spec, params([(k, own.get(k, v)) for k, v in spec.params]),
                  interactions)
    return replace(row, planner_time_s=round(planner.seconds, 6), cached_plans=planner.cached)


@functools.cache
def _planner(name: str, timeout_s: float, seed: int, cache_dir: str | None) -> Planner:
    """The planner of a spec, one per process: its stages keep nothing of a run's, and
    the plan cache reads the user's key when it is made."""
    cache = PlanCache(Path(cache_dir)) if cache_dir else None
    return planner_named(name, Options(timeout_s=timeout_s, seed=seed), cache=cache,
                         at_once=False)  # the other workers have the other cores


@dataclass
class _Spending(Around):
    """A planner whose planner time spent, and plans from the plan cache, are counted."""

    planner: Planner
    seconds: float = 0.0
    """The planner time of the results planned now (a plan from the cache costs none)."""
    cached: int = 0

    def solve(self, request: PlanRequest) -> PlanResult:
        result = self.planner.solve(request)
        if result.runs:
            self.seconds += result.planner_time_s
        elif result.found is not None and not request.goal_holds:  # no planner run for it
            self.cached += 1
        return result


def run_row(run: Run, spec: RunSpec, parameters: tuple[tuple[str, Scalar], ...] = (),
            interactions: int | None = None) -> Row:
    """The row of ``spec``'s ``run``."""
    after = None
    if len(run.plans) > 1:
        after = {a: sum(x.agent == a for x in run.plans[1].actions) for a in run.agents}
    tally = Tally(run.success, run.replans, len(run.executed), run.failed, run.assigned(),
                  run.succeeded())
    busy = {a: round(sum(e.action.end - e.action.start for e in run.executed
                         if e.agent == a), 6) for a in run.agents}
    return Row(spec.key, "", spec.group, parameters, spec.model, spec.sensing, spec.seed, tally,
               after, run.makespan, round(run.planner_time_s, 6),
               run.ending or Ending.STOPPED, run.ended, interactions, draw=spec.draw, busy=busy)


_INPUTS: dict[str, Inputs] = {}
"""The inputs specs carried, one per digest in this process."""
_LOADED: dict[tuple[str, bytes | None], Inputs] = {}
_TIMELINES: dict[tuple[str, str, bytes | None], Timeline] = {}


def _contents(path: str) -> bytes | None:
    try:
        return Path(path).read_bytes()
    except OSError:
        return None  # loading it then says what is wrong


def _load(path: str) -> Inputs:
    """The scenario in ``path`` and its domain, loaded once per process for the same file
    contents: a sweep's runs share a few scenarios, and reading YAML takes longer than a
    run."""
    key = (path, _contents(path))
    if key not in _LOADED:
        _LOADED[key] = Inputs.load(Path(path))
    return _LOADED[key]


def _timeline(path: str, inputs: Inputs) -> Timeline:
    """The timeline in ``path`` for the run's scenario, loaded once per process for the
    same files' contents."""
    key = (inputs.digest, path, _contents(path))
    if key not in _TIMELINES:
        _TIMELINES[key] = load_timeline(Path(path), inputs.scenario, inputs.domain.actions)
    return _TIMELINES[key]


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


def _completed(specs: Sequence[RunSpec], how: Execution) -> Iterator[Row]:
    """Each spec's row, in the order the runs finish."""
    cache = str(how.cache_dir) if how.cache_dir else None
    if how.executor == "dask":
        yield from _dask_completed(specs, how, cache)
    elif how.workers == 1:
        for spec in specs:
            yield execute(spec, cache)
    else:
        # The specs' inputs go to each worker once, at its start, rather than with every
        # spec: pickling them with each one cost more than a run from the plan cache.
        inputs = {s.inputs.digest: s.inputs for s in specs if s.inputs is not None}
        pool = ProcessPoolExecutor(max_workers=how.workers, initializer=_start_worker,
                                   initargs=(os.getpid(), tuple(inputs.values())))
        # Finished runs come through a queue their futures put themselves in: waiting on
        # the futures themselves (as_completed) takes each one's lock in turn, and a
        # signal that ends the command mid-way left locks held that the shutdown below
        # then waited for, for good.
        ended: queue.SimpleQueue[Future[list[Row]]] = queue.SimpleQueue()
        finished = False
        try:
            handed = chunks(specs, local_chunk(len(specs), how.workers))
            for chunk in handed:
                given = [(replace(s, inputs=None), s.inputs.digest if s.inputs else None)
                         for s in chunk]
                pool.submit(_execute_given, given, cache).add_done_callback(ended.put)
            for _ in handed:
                yield from ended.get().result()
            finished = True
        except BrokenProcessPool:
            raise ExecutorError("a sweep worker process died (killed, or out of memory); the "
                                "runs that finished are kept: run the same command with "
                                "--resume to complete the sweep") from None
        finally:
            if not finished:  # stopped early: end the workers and their planners now
                _terminate_workers(pool)
            pool.shutdown(wait=True, cancel_futures=True)  # the workers are ended


LOCAL_CHUNK = 16
"""The most runs a local worker is handed at once: a task a run cost the sweep more than a
run from the plan cache (Table I's 800 warm runs on two workers, 10 interleaved repeats:
0.72 s in chunks of 4, 0.65 s in chunks of 8, 0.59 s in chunks of 16; cold, the three
within each other's noise); an interrupted sweep loses at most the chunks that were
running."""
LOCAL_CHUNKS_A_WORKER = 8
"""The fewest chunks a local worker is handed, runs permitting: the last ones then share
the work out evenly, however long a run takes."""


def local_chunk(runs: int, workers: int) -> int:
    """How many runs a local worker is handed at once, of ``runs`` among ``workers``."""
    return min(LOCAL_CHUNK, runs // (workers * LOCAL_CHUNKS_A_WORKER)) or 1


def chunks(specs: Sequence[RunSpec], size: int) -> list[list[RunSpec]]:
    """The specs cut into chunks of at most ``size`` runs of one group, the groups' chunks
    in turn (1a, 1b, 2a, 2b, 1a, ...): workers running at once then mostly plan for
    different cases, rather than one waiting for the other's plan of a problem both
    meet (a case's runs share their problems)."""
    groups: dict[str, list[RunSpec]] = {}
    for spec in specs:
        groups.setdefault(spec.group, []).append(spec)
    cut = [[runs[i:i + size] for i in range(0, len(runs), size)] for runs in groups.values()]
    return [chunk for turn in itertools.zip_longest(*cut) for chunk in turn
            if chunk is not None]


def _execute_given(given: Sequence[tuple[RunSpec, str | None]],
                   cache_dir: str | None) -> list[Row]:
    """execute() of each spec sent without its inputs, those of its digest that the worker
    was given at its start (None: the spec had none)."""
    return [execute(spec if digest is None else replace(spec, inputs=_INPUTS[digest]),
                    cache_dir) for spec, digest in given]


def _start_worker(parent: int, inputs: Sequence[Inputs] = ()) -> None:
    """Set up a sweep worker: it ends, with its planner, when the sweep's main process
    ends, even by kill -9 (Linux: the parent-death signal); it keeps the specs' ``inputs``."""
    for name in ("SIGTERM", "SIGHUP"):
        signal.signal(getattr(signal, name), _worker_terminated)
    prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    become_subreaper()
    if os.getppid() != parent:  # the parent died before the signal was set up
        _worker_terminated(signal.SIGTERM, None)
    for given in inputs:
        _INPUTS.setdefault(given.digest, given)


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
                    cache: str | None) -> Iterator[Row]:
    from distributed import Client
    from distributed import as_completed as dask_completed

    try:
        client = Client(how.scheduler, timeout=DASK_CONNECT_S)  # type: ignore[no-untyped-call]
    except (OSError, ValueError) as e:
        raise ExecutorError(f"--scheduler {how.scheduler}: cannot reach the Dask scheduler "
                            f"({e}); check the address and that the scheduler runs") from None
    with client:
        threads = sum(client.nthreads().values()) or 1  # type: ignore[no-untyped-call]
        futures = client.map(execute_chunk, dask_chunks(specs, threads), cache_dir=cache,
                             pure=False)
        for future in dask_completed(futures):  # type: ignore[no-untyped-call]
            yield from future.result()


DASK_CHUNKS_A_THREAD = 2
"""How many chunks of runs a Dask sweep gives each worker thread: a task a run cost the
scheduler more than the run when its plans came from the cache, and fewer, longer tasks
cost it less (Table I's 800 runs on two threads: 3.7 s in 4 chunks against 4.0 s in 8
and 4.1 s in 16, two local workers 3.4 s)."""


def dask_chunks(specs: Sequence[RunSpec], threads: int) -> list[list[RunSpec]]:
    """The specs one run of each group in turn (1a, 1b, 2a, 2b, 1a, ...), cut into about
    DASK_CHUNKS_A_THREAD chunks a thread: long chunks, so each holds every group (a
    chunk of one group takes as long as that group's runs do, and the last ones left
    a worker idle: 4.8 s against 3.4 s)."""
    order = [chunk[0] for chunk in chunks(specs, 1)]
    size = max(1, -(-len(order) // (threads * DASK_CHUNKS_A_THREAD)))
    return [order[i:i + size] for i in range(0, len(order), size)]


def execute_chunk(specs: Sequence[RunSpec], cache_dir: str | None = None) -> list[Row]:
    """Each spec's row (see execute), in the chunk's order."""
    return [execute(spec, cache_dir) for spec in specs]


def run_sweep(specs: Sequence[RunSpec], out: Path, how: Execution, done: Mapping[str, Row],
              progress: Callable[[int, int], None] | None = None) -> list[Row]:
    """Run the specs not ``done``, appending each row to ``out`` as it finishes.

    Returns every row, in spec order.
    """
    current = spec_hashes(specs)
    finished = {k: row for k, row in done.items() if current.get(k) == row.spec}
    missing = [s for s in specs if s.key not in finished]
    if progress:
        progress(len(finished), len(specs))
    try:
        sink = (out / RUNS_FILE).open("ab", buffering=0)
    except OSError as e:
        raise OutputError(f"{out / RUNS_FILE}: cannot write: {e.strerror}") from None
    synced = time.monotonic()
    with sink:
        for row in _completed(missing, how):
            row = row.with_spec(current[row.key])
            sync = time.monotonic() - synced >= SYNC_S
            append(sink, out / RUNS_FILE, row, sync)
            if sync:
                synced = time.monotonic()
            finished[row.key] = row
            if progress:
                progress(len(finished), len(specs))
        os.fsync(sink.fileno())
    return [finished[s.key] for s in specs]
