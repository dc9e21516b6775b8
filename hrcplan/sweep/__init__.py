"""Sweeps: many seeded simulated runs, in parallel, resumable, aggregated.

A sweep is a list of RunSpecs, each fully determined by its fields (the
random draws are made when the specs are built, in hrcplan.experiments, from the
sweep's seed), so a run gives the same row whichever worker runs it and whenever.
Rows are appended to ``runs.jsonl`` as runs finish; aggregates are computed
from the rows in spec order, so they do not depend on the order runs finish.

- ``specs``: what a run is (RunSpec) and the inputs it may carry;
- ``runner``: running specs, locally or on Dask;
- ``store``: the results directory, its lock, and resuming;
- ``row``: a run's row (runs.jsonl, runs.csv);
- ``stats``: Table I's aggregates, Wilson's interval, the bootstrap.
"""

from hrcplan.controller import Ending
from hrcplan.sweep.row import Row, Tally, records_csv, rows_csv
from hrcplan.sweep.runner import Execution, execute, run_sweep
from hrcplan.sweep.specs import Inputs, RunSpec
from hrcplan.sweep.stats import Aggregate, aggregate, grouped, pct, summarize, wilson
from hrcplan.sweep.store import RUNS_FILE, open_results, results_lock

__all__ = ["RUNS_FILE", "Aggregate", "Ending", "Execution", "Inputs", "Row", "RunSpec", "Tally",
           "aggregate", "execute", "grouped", "open_results", "pct", "records_csv",
           "results_lock", "rows_csv", "run_sweep", "summarize", "wilson"]
