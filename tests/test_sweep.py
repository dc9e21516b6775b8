"""Sweeps: Table I, Figure 5 and grids; parallel, cached, resumable, reproducible."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from hrcplan.cache import PlanCache
from hrcplan.errors import ExecutorError, InputError
from hrcplan.experiments import fig5_specs, grid_specs, parse_costs, table1_specs
from hrcplan.pipeline import DEFAULT_PLANNER
from hrcplan.sweep import Execution, RunSpec, aggregate, execute, wilson
from hrcplan.sweep.runner import (
    DASK_CHUNKS_A_THREAD,
    LOCAL_CHUNK,
    chunks,
    dask_chunks,
    local_chunk,
)
from tests.conftest import CONSOLE_ENV, PAPER, ROOT

Cli = Callable[..., Any]
UNSOLVABLE = Path(__file__).parent / "fixtures" / "unsolvable.yaml"


def _rows(out: Path) -> list[dict[str, Any]]:
    rows = [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()]
    for row in rows:
        row.pop("planner_time_s")  # wall clock: the one field that may differ
        row.pop("cached_plans", None)  # what the cache held when it ran
    return sorted(rows, key=lambda r: r["key"])


def _table1(cli: Cli, out: Path, *extra: str | Path) -> dict[str, Any]:
    result = cli("sweep", "table1", "--runs", "4", "--seed", "3", "--scenario", PAPER,
                 "--out", out, "--json", *extra)
    assert result.exit_code == 0, result.output
    data: dict[str, Any] = json.loads(result.stdout)
    return data


def test_table1_is_the_same_with_one_or_two_workers_and_with_or_without_cache(
        cli: Cli, tmp_path: Path) -> None:
    one = _table1(cli, tmp_path / "one", "--workers", "1", "--no-cache")
    two = _table1(cli, tmp_path / "two", "--workers", "2")
    again = _table1(cli, tmp_path / "again", "--workers", "2",
                    "--cache-dir", tmp_path / "two" / "cache")  # every plan from the cache
    assert one == two == again
    assert sorted(one) == ["1a", "1b", "2a", "2b"]
    for case in one.values():
        assert {"runs", "success_rate", "success_ci", "replans", "replans_ci", "failed_pct",
                "failed_pct_ci", "assigned_pct", "succeeded_pct", "paper"} <= set(case)
        lo, hi = case["success_ci"]
        assert lo <= case["success_rate"] <= hi and case["paper"]["success_ci"][0] > 0
        assert set(case["assigned_pct"]) == {"robot", "human"}
    texts = {(tmp_path / d / "table1.json").read_bytes() for d in ("one", "two", "again")}
    assert len(texts) == 1  # byte for byte
    assert _rows(tmp_path / "one") == _rows(tmp_path / "two") == _rows(tmp_path / "again")
    assert any((tmp_path / "two" / "cache").rglob("*.json"))
    # A plan from the cache is marked, and costs the run no planner time.
    fresh, warm = ([json.loads(line) for line in (tmp_path / d / "runs.jsonl").open()]
                   for d in ("one", "again"))
    assert all("cached_plans" not in r and r["planner_time_s"] > 0 for r in fresh)
    assert all(r["cached_plans"] >= 1 and r["planner_time_s"] == 0 for r in warm)


def test_table1_draws_are_paired_and_fixed_by_the_seed() -> None:
    specs = table1_specs(PAPER, 3, 1, "kairos", 30)
    by_key = {s.key: s for s in specs}
    for i in range(3):
        a, b = by_key[f"1a/{i:04d}"], by_key[f"1b/{i:04d}"]
        assert (a.events, a.seed) == (b.events, b.seed) and not a.model and b.model
        (event,) = a.events
        assert event.drop and event.changes[0].value == 10 and 0 <= (event.at or 0) <= 120
    assert table1_specs(PAPER, 3, 1, "kairos", 30) == specs
    assert table1_specs(PAPER, 3, 2, "kairos", 30) != specs
    kept = table1_specs(PAPER, 3, 1, "kairos", 30, drop=False)
    assert [s.key for s in kept] == [s.key for s in specs]
    assert all(not e.drop for s in kept for e in s.events)
    early = table1_specs(PAPER, 20, 1, "kairos", 30, change_window=(5.0, 10.0))
    assert all(5 <= (s.events[0].at or 0) <= 10 for s in early if s.group == "1a")


def test_the_nominal_plan_goes_through_the_sweeps_cache(tmp_path: Path) -> None:
    specs = table1_specs(PAPER, 3, 1, "kairos", 30, cache=PlanCache(tmp_path))
    assert specs == table1_specs(PAPER, 3, 1, "kairos", 30)
    assert len(list(tmp_path.rglob("*.json"))) == 1


def test_runs_are_handed_out_in_chunks_of_one_case_in_turn() -> None:
    specs = table1_specs(PAPER, 5, 1, "kairos", 30)
    for size in (1, 2, 3, 40):
        parts = chunks(specs, size)
        assert sorted((s for part in parts for s in part), key=lambda s: s.key) == specs
        assert all(len(part) <= size and len({s.group for s in part}) == 1 for part in parts)
        # A case's runs keep their order, each chunk's case in turn.
        for case in ("1a", "1b", "2a", "2b"):
            assert [s for part in parts for s in part if s.group == case] == \
                [s for s in specs if s.group == case]
    assert [part[0].group for part in chunks(specs, 2)[:8]] == ["1a", "1b", "2a", "2b"] * 2
    assert [len(part) for part in chunks(specs, 2)[-4:]] == [1, 1, 1, 1]


def test_a_local_worker_gets_chunks_of_at_most_16_runs_and_at_least_8_chunks() -> None:
    assert local_chunk(800, 2) == LOCAL_CHUNK == 16
    assert local_chunk(160, 2) == 10  # Table I at 40 runs a case: 8 chunks a worker
    assert local_chunk(12, 2) == local_chunk(1, 8) == 1


def test_dask_chunks_hold_the_runs_in_turn() -> None:
    specs = table1_specs(PAPER, 5, 1, "kairos", 30)
    in_turn = [part[0] for part in chunks(specs, 1)]
    assert [s.group for s in in_turn[:8]] == ["1a", "1b", "2a", "2b"] * 2
    for threads in (1, 2, 3, 40):
        parts = dask_chunks(specs, threads)
        assert [s for part in parts for s in part] == in_turn
        assert len(parts) <= threads * DASK_CHUNKS_A_THREAD
@pytest.mark.parametrize("window", ["10:5", "-1:5", "a:b", "5", "0:inf"])
def test_a_bad_change_window_is_refused(cli: Cli, tmp_path: Path, window: str) -> None:
    result = cli("sweep", "table1", "--runs", "1", "--change-window", window, "--out", tmp_path)
    assert result.exit_code == InputError.exit_code
    assert "--change-window" in result.stderr and "START:END" in result.stderr


def test_table1_shows_the_papers_pattern(cli: Cli, tmp_path: Path) -> None:
    result = cli("sweep", "table1", "--runs", "12", "--out", tmp_path, "--json")
    table = json.loads(result.stdout)
    for a, b in (("1a", "1b"), ("2a", "2b")):
        assert table[b]["success_rate"] > table[a]["success_rate"]
        assert table[b]["replans"] < table[a]["replans"]
        assert table[b]["failed_pct"] < table[a]["failed_pct"]
    assert table["1b"]["success_rate"] == 100.0
    assert (tmp_path / "table1.csv").read_text().startswith("case,source,runs,success_rate")
    assert "1b,paper,40,100.0" in (tmp_path / "table1.csv").read_text()


def test_an_earlier_sweep_is_not_overwritten_and_resume_checks_the_settings(
        cli: Cli, tmp_path: Path) -> None:
    _table1(cli, tmp_path, "--workers", "1")
    result = cli("sweep", "table1", "--runs", "4", "--seed", "3", "--scenario", PAPER,
                 "--out", tmp_path)
    assert result.exit_code == InputError.exit_code
    assert "holds results of an earlier sweep; add --resume" in result.stderr
    result = cli("sweep", "table1", "--runs", "4", "--seed", "4", "--scenario", PAPER,
                 "--out", tmp_path, "--resume")
    assert result.exit_code == InputError.exit_code
    assert "from a sweep with other settings (seed)" in result.stderr
    result = cli("sweep", "table1", "--runs", "4", "--seed", "3", "--scenario", PAPER,
                 "--out", tmp_path, "--resume", "--no-drop")
    assert result.exit_code == InputError.exit_code
    assert "from a sweep with other settings (drop)" in result.stderr


def test_resume_completes_only_what_is_missing(cli: Cli, tmp_path: Path) -> None:
    full = _table1(cli, tmp_path / "full", "--workers", "1")
    part = tmp_path / "part"
    _table1(cli, part, "--workers", "1")
    lines = (part / "runs.jsonl").read_text().splitlines(keepends=True)
    # As a crash leaves it: six runs done, the seventh cut off mid-line.
    (part / "runs.jsonl").write_text("".join(lines[:6]) + lines[6][:40])
    kept = [json.loads(line)["key"] for line in lines[:6]]
    assert _table1(cli, part, "--workers", "2", "--resume") == full
    rows = (part / "runs.jsonl").read_text().splitlines()
    assert [json.loads(line)["key"] for line in rows[:6]] == kept
    assert len(rows) == 16
    assert _rows(part) == _rows(tmp_path / "full")


STOPPED_RUNS = 3
"""Runs per case of the sweep the Ctrl-C test stops: 12 runs, 3 of them done when it stops."""


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory: pytest.TempPathFactory) -> list[dict[str, Any]]:
    """The rows of the sweep the Ctrl-C test stops, run to the end without a stop."""
    from typer.testing import CliRunner

    from hrcplan.cli import app
    out = tmp_path_factory.mktemp("uninterrupted")
    result = CliRunner().invoke(app, ["sweep", "table1", "--runs", str(STOPPED_RUNS),
                                      "--workers", "1", "--scenario", str(PAPER),
                                      "--out", str(out)], env=CONSOLE_ENV)
    assert result.exit_code == 0, result.output
    return _rows(out)


@pytest.mark.parametrize(("stop", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_ctrl_c_keeps_what_finished(tmp_path: Path, stop: signal.Signals, code: int,
                                    uninterrupted: list[dict[str, Any]]) -> None:
    command = [sys.executable, "-m", "hrcplan", "sweep", "table1", "--runs", str(STOPPED_RUNS),
               "--workers", "1", "--no-cache", "--scenario", str(PAPER), "--out", str(tmp_path)]
    env = {**os.environ, "COLUMNS": "100"}
    process = subprocess.Popen(command, cwd=ROOT, env=env, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    runs = tmp_path / "runs.jsonl"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and (not runs.exists() or
                                           len(runs.read_text().splitlines()) < 3):
        time.sleep(0.05)
    process.send_signal(stop)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == code, stderr
    assert "finished runs are kept" in stderr and "run the same command with --resume" in stderr
    kept = runs.read_text().splitlines()
    assert 3 <= len(kept) < 4 * STOPPED_RUNS
    done = subprocess.run([*command, "--resume"], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert runs.read_text().splitlines()[:len(kept)] == kept  # what finished is kept as it was
    assert _rows(tmp_path) == uninterrupted  # and the resumed sweep is the one not stopped


def test_fig5_share_falls_and_is_zero_after_the_replan_from_10(cli: Cli,
                                                               tmp_path: Path) -> None:
    result = cli("sweep", "fig5", "--costs", "0,5,10,12", "--runs", "6", "--out", tmp_path,
                 "--json")
    assert result.exit_code == 0, result.output
    points = {p["cost"]: p for p in json.loads(result.stdout)["points"]}
    assert points[0.0]["human_share_pct"] > points[5.0]["human_share_pct"] \
        > points[10.0]["human_share_pct"]
    assert points[10.0]["human_share_after_first_replan_pct"] == 0.0
    assert points[12.0]["human_share_after_first_replan_pct"] == 0.0
    for p in points.values():
        assert p["success_ci"][0] <= p["success_rate"] <= p["success_ci"][1]
        assert p["human_share_ci"][0] <= p["human_share_pct"] <= p["human_share_ci"][1]
    assert (tmp_path / "fig5.png").read_bytes().startswith(b"\x89PNG")
    assert (tmp_path / "fig5.csv").read_text().splitlines()[0].startswith("cost,runs,")


@pytest.mark.parametrize(("costs", "message"), [("12:0", "--costs: '12:0'"),
                                                ("a,b", "--costs: 'a,b'")])
def test_fig5_bad_costs(cli: Cli, tmp_path: Path, costs: str, message: str) -> None:
    result = cli("sweep", "fig5", "--costs", costs, "--out", tmp_path)
    assert result.exit_code == InputError.exit_code and message in result.stderr


def _grid(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "grid.yaml"
    path.write_text(text)
    return path


GRID = f"""
scenarios: [{PAPER}]
timeline: {ROOT / "problems" / "timelines" / "paper-distracted.yaml"}
runs: 2
seed: 5
vary:
  human.motivation: [0, 10]
  model: [true, false]
"""


def test_grid_runs_every_point(cli: Cli, tmp_path: Path) -> None:
    result = cli("sweep", "grid", _grid(tmp_path, GRID), "--out", tmp_path / "out", "--json")
    assert result.exit_code == 0, result.output
    points = json.loads(result.stdout)["points"]
    assert [(p["human.motivation"], p["model"], p["runs"]) for p in points] == [
        (0, True, 2), (0, False, 2), (10, True, 2), (10, False, 2)]
    # A varied component is the true state: the model sees it, the baseline does not.
    seen, unseen = (p for p in points if p["human.motivation"] == 10)
    assert seen["model"] and seen["assigned_pct"]["human"] == 0
    assert not unseen["model"] and unseen["assigned_pct"]["human"] > 0
    assert unseen["failed_pct"] > seen["failed_pct"]
    for p in points:
        assert p["success_ci"] == wilson(round(p["success_rate"] * p["runs"] / 100), p["runs"])
    assert "success_ci_lo,success_ci_hi" in (tmp_path / "out" / "points.csv").read_text()
    runs_csv = (tmp_path / "out" / "runs.csv").read_text().splitlines()
    assert len(runs_csv) == 1 + 8 and "assigned_human" in runs_csv[0]
    assert (tmp_path / "out" / "points.csv").exists()


def test_a_run_whose_planner_fails_is_a_failed_run(cli: Cli, tmp_path: Path) -> None:
    config = _grid(tmp_path, f"scenarios: [{UNSOLVABLE}]\nruns: 1\ntimeout: 0.5\n")
    result = cli("sweep", "grid", config, "--out", tmp_path / "out", "--json")
    assert result.exit_code == 0, result.output
    (row,) = [json.loads(x) for x in (tmp_path / "out" / "runs.jsonl").read_text().splitlines()]
    assert row["success"] is False and "no plan" in row["ended"]


def test_resuming_a_finished_sweep_changes_no_byte(cli: Cli, tmp_path: Path) -> None:
    config = _grid(tmp_path, GRID)
    assert cli("sweep", "grid", config, "--out", tmp_path / "out").exit_code == 0
    files = {p.name: p.read_bytes() for p in (tmp_path / "out").glob("*.*")}
    result = cli("sweep", "grid", config, "--out", tmp_path / "out", "--resume")
    assert result.exit_code == 0, result.output
    assert {p.name: p.read_bytes() for p in (tmp_path / "out").glob("*.*")} == files


def test_grid_checks_the_timeline_against_every_scenario_first(tmp_path: Path) -> None:
    assembly = ROOT / "problems" / "assembly.yaml"
    config = _grid(tmp_path, GRID.replace(f"[{PAPER}]", f"[{PAPER}, {assembly}]"))
    with pytest.raises(InputError, match=r"paper-distracted\.yaml: events\[0\]\.capacity\.wp5"):
        grid_specs(config)


@pytest.mark.parametrize(("text", "message"), [
    ("runs: 2\n", "top level: missing field 'scenarios'"),
    ("scenarios: [nope.yaml]\n", r"grid\.yaml: scenarios\[0\]: .*nope\.yaml: no such file"),
    (f"scenarios: [{PAPER}]\nvary:\n  human.mood: [1]\n", r"vary\.human\.mood: vary model"),
    (f"scenarios: [{PAPER}]\nvary:\n  alien.motivation: [1]\n", "no agent 'alien'"),
    (f"scenarios: [{PAPER}]\nvary:\n  human.motivation: [11]\n", r"11 is outside \[0, 10\]"),
    (f"scenarios: [{PAPER}]\nvary:\n  planner: [optic]\n", "unknown planner 'optic'"),
    (f"scenarios: [{PAPER}]\nvary:\n  model: []\n", "give at least one value"),
    ("scenarios: [5]\n", r"scenarios\[0\]: expected a file path, got 5"),
    (f"scenarios: [{PAPER}]\nvary:\n  planner: [[1]]\n", r"unknown planner \[1\]"),
    (f"scenarios: [{PAPER}]\nruns: 1000\nvary:\n" + "".join(
        f"  {a}.{f}: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10]\n" for a in ("human", "robot")
        for f in ("knowledge", "motivation")), r"vary: 14641000 runs .*, more than 1000000"),
])
def test_bad_grid_config(tmp_path: Path, text: str, message: str) -> None:
    with pytest.raises(InputError, match=message):
        grid_specs(_grid(tmp_path, text))


def test_execution_settings_are_checked() -> None:
    with pytest.raises(InputError, match="needs --scheduler"):
        Execution(executor="dask")
    with pytest.raises(InputError, match="use local or dask"):
        Execution(executor="slurm")


def test_dask_cluster_gives_the_same_table(cli: Cli, tmp_path: Path) -> None:
    from distributed import LocalCluster

    local = _table1(cli, tmp_path / "local", "--workers", "1", "--no-cache")
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=":0") as cluster:  # type: ignore[no-untyped-call]
        remote = _table1(cli, tmp_path / "dask", "--executor", "dask",
                         "--scheduler", cluster.scheduler_address)
    assert remote == local
    assert _rows(tmp_path / "dask") == _rows(tmp_path / "local")


def test_a_resumed_sweep_can_add_runs(cli: Cli, tmp_path: Path) -> None:
    args = ["sweep", "fig5", "--costs", "0,10", "--out", tmp_path, "--json"]
    assert cli(*args, "--runs", "1").exit_code == 0
    result = cli(*args, "--runs", "2", "--resume")
    assert result.exit_code == 0, result.output
    assert [p["runs"] for p in json.loads(result.stdout)["points"]] == [2, 2]
    assert len((tmp_path / "runs.jsonl").read_text().splitlines()) == 4


def test_fig5_keys_tell_close_costs_apart() -> None:
    specs = fig5_specs(PAPER, [0.0, 0.0004, 0.0008], 1, 1, "kairos", 30)
    assert len({s.key for s in specs}) == 3


@pytest.mark.parametrize("costs", ["nan", "0:inf", "0:1e9", "1e400", ""])
def test_fig5_costs_must_be_finite_and_few(costs: str) -> None:
    with pytest.raises(InputError, match="--costs"):
        parse_costs(costs)


@pytest.mark.parametrize(("text", "message"), [
    (f"scenarios: [{PAPER}, {PAPER}]\n", r"scenarios\[1\]: .* is listed twice"),
    (f"scenarios: [{PAPER}]\nvary:\n  model: [true, true]\n", "a value is listed twice"),
    (f"scenarios: [{PAPER}]\nvary:\n  5: [1]\n", "line 3, column 3: .*the key 5 is not text"),
    (f"scenarios: [{PAPER}]\nruns: 1.5\n", r"runs: expected a whole number, got float 1\.5"),
    (f"scenarios: [{PAPER}]\ntimeout: .inf\n", "timeout: expected a finite number"),
    (f"scenarios: [{PAPER}]\nvary:\n  base_cost: [-1]\n", r"base_cost: -1 is outside"),
    (f"scenarios: [{PAPER}]\nvary:\n  time_weight: [.nan]\n", "expected a finite number"),
    (f"scenarios: [{PAPER}]\nvary:\n  case: [3]\n", r"vary\.case: 3: Table I's case is 1"),
])
def test_more_bad_grid_configs(tmp_path: Path, text: str, message: str) -> None:
    with pytest.raises(InputError, match=message):
        grid_specs(_grid(tmp_path, text))


def test_resume_reruns_runs_whose_inputs_changed(cli: Cli, tmp_path: Path) -> None:
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(PAPER.read_text().replace("../domains/paper",
                                                  str(ROOT / "domains" / "paper")))
    args = ["sweep", "fig5", "--costs", "0", "--runs", "2", "--scenario", scenario,
            "--out", tmp_path / "out", "--json"]
    before = json.loads(cli(*args).stdout)["points"][0]
    scenario.write_text(scenario.read_text().replace("knowledge: 1, motivation: 0",
                                                     "knowledge: 9, motivation: 0"))
    after = json.loads(cli(*args, "--resume").stdout)["points"][0]
    assert before["human_share_pct"] > after["human_share_pct"]
    assert len((tmp_path / "out" / "runs.jsonl").read_text().splitlines()) == 4  # 2 reruns


def test_a_sweep_that_finished_no_run_leaves_nothing_in_the_way(cli: Cli,
                                                                tmp_path: Path) -> None:
    result = cli("sweep", "table1", "--runs", "1", "--scenario", PAPER, "--out", tmp_path,
                 "--executor", "dask", "--scheduler", "nonsense-address")
    assert result.exit_code == ExecutorError.exit_code
    assert "cannot reach the Dask scheduler" in result.stderr
    assert _table1(cli, tmp_path, "--workers", "1")  # no --resume needed


def test_a_damaged_results_file_is_a_clear_error(cli: Cli, tmp_path: Path) -> None:
    _table1(cli, tmp_path, "--workers", "1")
    lines = (tmp_path / "runs.jsonl").read_text().splitlines(keepends=True)
    (tmp_path / "runs.jsonl").write_text('{"x": 1}\n' + "".join(lines))
    result = cli("sweep", "table1", "--runs", "4", "--seed", "3", "--scenario", PAPER,
                 "--out", tmp_path, "--resume")
    assert result.exit_code == InputError.exit_code
    assert "line 1 is not a result row" in result.stderr


def _row(success: bool, replans: int, executed: int, failed: int, human: tuple[int, int],
         robot: tuple[int, int]) -> dict[str, Any]:
    return {"success": success, "replans": replans, "executed": executed, "failed": failed,
            "assigned": {"human": human[0], "robot": robot[0]},
            "succeeded": {"human": human[1], "robot": robot[1]}}


def test_aggregate_against_hand_computed_rows() -> None:
    rows = [_row(True, 0, 7, 0, (3, 3), (4, 4)), _row(True, 1, 10, 2, (4, 2), (6, 6)),
            _row(False, 6, 20, 12, (14, 2), (6, 6)), _row(True, 1, 9, 1, (2, 1), (7, 7))]
    table = aggregate(rows, ["human", "robot"])
    assert table["runs"] == 4
    assert table["success_rate"] == 75.0  # 3 of 4
    # Wilson, z = 1.96: (p + z²/2n) / (1 + z²/n) = 0.6275, half width 0.3269.
    assert table["success_ci"] == [30.06, 95.44]
    assert table["replans"] == 2.0  # (0 + 1 + 6 + 1) / 4
    assert table["failed_pct"] == 32.61  # 15 of 46 executed
    assert table["assigned_pct"] == {"human": 50.0, "robot": 50.0}  # 23 and 23
    assert table["succeeded_pct"] == {"human": 25.81, "robot": 74.19}  # 8 and 23
    # Bootstrap intervals hold the estimate and lie within what resampling can give.
    lo, hi = table["replans_ci"]
    assert 0.0 <= lo < 2.0 < hi <= 6.0
    lo, hi = table["failed_pct_ci"]
    assert 0.0 <= lo < 32.61 < hi <= 60.0  # 12 of 20 is the worst run
    lo, hi = table["assigned_pct_ci"]["human"]
    assert 22.22 <= lo < 50.0 < hi <= 70.0  # from 2 of 9 to 14 of 20: the runs' own shares
    assert aggregate(rows, ["human", "robot"]) == table  # a fixed seed: the same intervals


def test_wilson_intervals_at_the_edges() -> None:
    assert wilson(0, 10) == [0.0, 27.75]
    assert wilson(10, 10) == [72.25, 100.0]
    assert wilson(40, 40) == [91.24, 100.0]  # the paper's 1b
    assert wilson(0, 0) == [0.0, 100.0]  # no runs: nothing known
    same = [_row(True, 1, 8, 0, (2, 2), (6, 6))] * 5
    table = aggregate(same, ["human", "robot"])
    assert table["replans_ci"] == [1.0, 1.0] and table["failed_pct_ci"] == [0.0, 0.0]
    assert table["success_ci"] == wilson(5, 5)


def test_table1_extended_is_the_same_with_one_or_two_workers_and_the_cache(
        cli: Cli, tmp_path: Path) -> None:
    one = _table1(cli, tmp_path / "one", "--extended", "--workers", "1", "--no-cache")
    two = _table1(cli, tmp_path / "two", "--extended", "--workers", "2")
    again = _table1(cli, tmp_path / "again", "--extended", "--workers", "2",
                    "--cache-dir", tmp_path / "two" / "cache")
    assert one == two == again
    assert list(one) == ["1a", "1b", "1c", "1d", "2a", "2b", "2c", "2d"]
    assert (one["1c"]["sensing"], one["2d"]["sensing"]) == ("estimated", "noisy")
    assert "paper" not in one["1c"] and "paper" in one["1b"]
    assert _rows(tmp_path / "one") == _rows(tmp_path / "two") == _rows(tmp_path / "again")
    csv = (tmp_path / "one" / "table1.csv").read_text()
    assert "\n1c,estimated,4," in csv and "\n2d,noisy,4," in csv
    result = cli("sweep", "table1", "--runs", "4", "--seed", "3", "--scenario", PAPER,
                 "--out", tmp_path / "one", "--resume")
    assert "other settings (extended)" in result.stderr


def test_table1_extended_cases_share_the_draws() -> None:
    specs = {s.key: s for s in table1_specs(PAPER, 2, 1, "kairos", 30, extended=True)}
    for i in range(2):
        for case in "12":
            a, c, d = (specs[f"{case}{x}/{i:04d}"] for x in "acd")
            assert a.events == c.events == d.events and a.seed == c.seed == d.seed
            assert (a.sensing, c.sensing, d.sensing) == (None, "estimated", "noisy")


def test_grid_varies_sensing_and_the_sensor(cli: Cli, tmp_path: Path) -> None:
    config = _grid(tmp_path, f"scenarios: [{PAPER}]\nruns: 2\nvary:\n"
                   "  sensing: [estimated, noisy]\n  sensor.sigma: [0, 2]\n")
    result = cli("sweep", "grid", config, "--out", tmp_path / "out", "--json")
    assert result.exit_code == 0, result.output
    points = json.loads(result.stdout)["points"]
    assert [(p["sensing"], p["sensor.sigma"]) for p in points] == [
        ("estimated", 0), ("estimated", 2), ("noisy", 0), ("noisy", 2)]
    bad = _grid(tmp_path, f"scenarios: [{PAPER}]\nvary:\n  sensing: [psychic]\n")
    result = cli("sweep", "grid", bad, "--out", tmp_path / "bad")
    assert result.exit_code == InputError.exit_code
    assert "vary.sensing: 'psychic': choose from perfect, none, estimated, noisy" in \
        result.stderr


def test_a_worker_sees_edits_to_the_scenario_and_timeline_it_has_loaded(tmp_path: Path) -> None:
    scenario, timeline = tmp_path / "scenario.yaml", tmp_path / "timeline.yaml"
    scenario.write_text(PAPER.read_text().replace("../domains/paper",
                                                  str(ROOT / "domains" / "paper")))
    timeline.write_text((ROOT / "problems" / "timelines" / "paper-distracted.yaml").read_text())
    spec = RunSpec("k", "g", str(scenario), seed=1, timeline=str(timeline))

    def row() -> dict[str, Any]:
        done = execute(spec).to_json()
        done.pop("planner_time_s")
        done.pop("cached_plans", None)
        return done

    distracted = row()
    assert row() == distracted and distracted["replans"] == 1
    timeline.write_text(timeline.read_text().replace("after: {agent: human, action: grasp}",
                                                     "at: 100000"))  # after the run
    assert row()["replans"] == 0
    scenario.write_text(scenario.read_text().replace("human: {knowledge: 1, motivation: 0",
                                                     "human: {knowledge: 10, motivation: 0"))
    assert row()["assigned"]["human"] == 0


def test_sweep_sensing_draws_success_and_replans_against_the_sensor(
        cli: Cli, tmp_path: Path) -> None:
    result = cli("sweep", "sensing", "--runs", "2", "--out", tmp_path, "--json")
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    sensors = sorted((p["sigma"], p["delay"]) for p in data["points"])
    assert sensors == sorted({(s, 5.0) for s in (0.0, 0.5, 1.0, 2.0, 3.0)}
                             | {(1.0, d) for d in (0.0, 10.0, 20.0, 40.0)})
    for mode in ("estimated", "noisy"):
        trace = data["error_over_time"][mode]
        assert trace[0][0] == 0.0 and trace[-1][1] < trace[0][1]  # it learns
    assert (tmp_path / "sensing.png").read_bytes()[:4] == b"\x89PNG"


def test_sweep_interaction_pairs_the_arms_on_the_same_draws(cli: Cli, tmp_path: Path) -> None:
    one = cli("sweep", "interaction", "--runs", "3", "--workers", "1", "--out",
              tmp_path / "one", "--json")
    two = cli("sweep", "interaction", "--runs", "3", "--workers", "2", "--out",
              tmp_path / "two", "--json")
    assert one.exit_code == 0, one.output
    assert json.loads(one.stdout) == json.loads(two.stdout)
    arms = {p["arm"]: p for p in json.loads(one.stdout)["points"]}
    assert set(arms) == {"reallocation", "interaction"}
    rows = _rows(tmp_path / "one")
    by_arm = {r["key"].split("/")[0]: r for r in rows if r["key"].endswith("/0002")}
    # Draw 2 has the human's motivation at 9: the robot encourages instead of taking over.
    assert by_arm["interaction"]["interactions"] == 1 and "interactions" not in \
        by_arm["reallocation"]
    assert by_arm["interaction"]["succeeded"]["human"] > \
        by_arm["reallocation"]["succeeded"]["human"]


def test_grid_varies_scenario_weights_and_table1_cases(cli: Cli, tmp_path: Path) -> None:
    config = _grid(tmp_path, f"""
scenarios: [{PAPER}]
runs: 3
seed: 2
vary:
  case: [1, 2]
  base_cost: [1, 10]
  time_weight: [0, 0.1]
""")
    specs, _ = grid_specs(config)
    assert len(specs) == 2 * 2 * 2 * 3
    table1 = {s.key: s for s in table1_specs(PAPER, 3, 2, DEFAULT_PLANNER, 30)}
    for spec in specs:
        case, i = dict(spec.params)["case"], int(spec.key[-4:])
        # Table I's draws for the same seed, the same for every point of the grid
        assert (spec.events, spec.seed) == (table1[f"{case}b/{i:04d}"].events,
                                            table1[f"{case}b/{i:04d}"].seed)
        assert dict(spec.scenario_fields) == {k: v for k, v in spec.params
                                              if k in ("base_cost", "time_weight")}
    result = cli("sweep", "grid", config, "--out", tmp_path / "out", "--json")
    assert result.exit_code == 0, result.output
    points = json.loads(result.stdout)["points"]
    assert len(points) == 8 and all(p["runs"] == 3 and "success_ci" in p for p in points)
    # A higher base cost makes the human's state a smaller part of an action's cost,
    # so the human is given more: at time_weight 0 and base_cost 1 the robot alone
    # (8 actions at 1) is cheaper than any split (the human's actions cost 2 or more
    # each); at base_cost 10 the split (4 x 10 + 3 x (10 + state)) wins up to level 2.
    share = {(p["case"], p["time_weight"], p["base_cost"]): p["assigned_pct"]["human"]
             for p in points}
    assert share[(2, 0, 1)] == 0.0 < share[(2, 0, 10)]
    for case in (1, 2):
        for weight in (0, 0.1):
            assert share[(case, weight, 10)] >= share[(case, weight, 1)]


def test_the_sensitivity_grid_of_the_readme_is_a_valid_config() -> None:
    specs, config = grid_specs(ROOT / "problems" / "grids" / "sensitivity.yaml")
    assert len(specs) == 2 * 4 * 5 * 40 and config["seed"] == 1
    assert {dict(s.params)["case"] for s in specs} == {1, 2}


KITCHEN = ROOT / "problems" / "kitchen.yaml"


@pytest.mark.parametrize("planner", ["portfolio", "fast-downward"])
def test_table1_on_a_domain_of_its_own_names_its_agents(cli: Cli, tmp_path: Path,
                                                        planner: str) -> None:
    """The kitchen (roles of its own, a generated twin, the default template): Table I
    about its cook "chef", columns keyed by the scenario's agents, the paper's too."""
    result = cli("sweep", "table1", "--runs", "2", "--scenario", KITCHEN, "--human", "chef",
                 "--planner", planner, "--out", tmp_path, "--json")
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    for row in data.values():
        assert set(row["assigned_pct"]) == {"arm", "chef"}
        assert row["paper"]["assigned_pct"].keys() == {"chef", "arm"}
    assert data["1a"]["paper"]["assigned_pct"]["chef"] == 65.60  # the paper's human
    csv = (tmp_path / "table1.csv").read_text().splitlines()
    assert "assigned_pct_chef" in csv[0] and sum(",paper," in line for line in csv) == 4


def test_human_is_asked_for_and_checked(cli: Cli, tmp_path: Path) -> None:
    two = tmp_path / "two-humans.yaml"
    two.write_text(PAPER.read_text().replace(
        "../domains/paper", str(ROOT / "domains" / "paper")).replace(
        "  - {name: human, type: human, at: wp4}",
        "  - {name: human, type: human, at: wp4}\n  - {name: ada, type: human, at: wp1}"))
    result = cli("sweep", "table1", "--runs", "1", "--scenario", two, "--out", tmp_path / "o")
    assert result.exit_code == InputError.exit_code
    assert "several humans (human, ada); say which one" in result.stderr
    result = cli("sweep", "fig5", "--runs", "1", "--scenario", PAPER, "--human", "robot",
                 "--out", tmp_path / "f")
    assert result.exit_code == InputError.exit_code
    assert "--human: 'robot' is not a human agent" in result.stderr


def test_a_sweep_run_away_from_the_project_root_says_where_its_scenario_is(
        tmp_path: Path) -> None:
    done = subprocess.run([sys.executable, "-m", "hrcplan", "sweep", "table1", "--runs", "2",
                           "--scenario", "missing.yaml"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert done.returncode == InputError.exit_code, done.stderr
    assert f"missing.yaml: no such file in {tmp_path}; give --scenario a path, or the name " \
        "of a shipped scenario: assembly, kitchen, paper, paper-interact, team" in " ".join(
        done.stderr.split())
