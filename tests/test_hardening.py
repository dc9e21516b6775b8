"""Hardening: no wrong result reported as success, no hang, no unbounded memory, no
traceback, no code run from a template. One test (at least) per class of fault."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import random
import re
import shlex
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml

from hrcplan.cache import Entry, PlanCache
from hrcplan.domain import check_scenario, load_domain
from hrcplan.errors import (
    DomainError,
    InputError,
    InvalidPlan,
    OutputError,
    PlannerNotFound,
    PlannerRejected,
    PlannerTimeout,
    PlanParseError,
)
from hrcplan.pipeline import PLANNER_NAMES, planner_named, solve
from hrcplan.plan import Plan
from hrcplan.planners import ADAPTERS, FastDownward, Kairos, Options, run_planner
from hrcplan.process import Finished
from hrcplan.reading import MAX_ALIASES, MAX_INPUT_BYTES, MAX_YAML_CHARS, read_document
from hrcplan.render import pddl_number, render_problem
from hrcplan.scenario import load_scenario
from hrcplan.sweep import results_lock
from hrcplan.sweep.store import _append
from hrcplan.validate import FINAL_VALUE, Validation, _write_over, check_cost
from tests.conftest import PAPER, ROOT
from tests.test_faults import _solve
from tests.test_planners import fake

Cli = Callable[..., Any]
DOMAIN = str(ROOT / "domains" / "paper")


def _scenario(tmp_path: Path, **changes: object) -> Path:
    data = yaml.safe_load(PAPER.read_text())
    data["domain"] = DOMAIN
    data.update(changes)
    path = tmp_path / "scenario.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _scenario_text(tmp_path: Path, **fields: str) -> Path:
    """The paper's scenario with each field's value given as YAML text: a long value is
    written in milliseconds this way, where yaml.safe_dump takes seconds."""
    path = _scenario(tmp_path, **{name: name.upper() for name in fields})
    text = path.read_text()
    for name, value in fields.items():
        assert f"\n{name}: {name.upper()}\n" in text
        text = text.replace(f"\n{name}: {name.upper()}\n", f"\n{name}: {value}\n")
    path.write_text(text)
    return path


def _gone(pid: int) -> bool:
    """The process ended (a zombie waiting for its parent has ended too)."""
    for _ in range(100):
        try:
            if Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] == "Z":
                return True
        except (FileNotFoundError, ProcessLookupError):
            return True
        time.sleep(0.05)
    return False


def _plan_command(*args: str | Path, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    """``hrcplan plan`` as its own process, as users run it."""
    return subprocess.run([sys.executable, "-m", "hrcplan", "plan", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout)


# -- 1. wrong results reported as success ------------------------------------------


def test_a_swapped_or_damaged_cache_entry_is_a_miss(tmp_path: Path) -> None:
    cache = PlanCache(tmp_path)
    scenario = load_scenario(PAPER)
    tired = scenario.with_state(scenario.state.with_agent(
        "human", scenario.state.of("human").with_component("motivation", 10, None)))
    options = Options(timeout_s=30)
    fresh = [solve(s, planner_named("kairos", options)) for s in (scenario, tired)]
    [solve(s, planner_named("kairos", options, cache=cache)) for s in (scenario, tired)]
    first, second = sorted(tmp_path.rglob("*.json"))
    a, b = first.read_bytes(), second.read_bytes()
    first.write_bytes(b)  # swapped: valid entries, each under the other's key
    second.write_bytes(a)
    again = [solve(s, planner_named("kairos", options, cache=cache)) for s in (scenario, tired)]
    assert [r.plan.actions for r in again] == [r.plan.actions for r in fresh]
    assert [r.cost for r in again] == [r.cost for r in fresh]
    for damage in (b"{}", b"\xff\xfe", b'{"key": 1, "hash": [], "data": 5}', b"[" * 10**5):
        first.write_bytes(damage)
        key = first.stem
        assert cache.get(key) is None
    entry = json.loads(second.read_text())
    entry["data"]["value"] = 0.0  # edited: the hash no longer matches
    second.write_text(json.dumps(entry))
    assert cache.get(second.stem) is None


NUMBERS = [3.0000000000000004, 1e-7, 1e-12, 1e-300, 5e-324, 0.1, 2.5, 1e6, 3e9, 2**31,
           2**31 - 1, 2**53 + 2, 1.7976931348623157e308, 0.0, 123456.789]


def test_every_finite_number_renders_as_a_pddl_number_that_reads_back() -> None:
    draw = random.Random("pddl-number")
    values = NUMBERS + [10 ** draw.uniform(-300, 300) for _ in range(3000)]
    values += [draw.uniform(0, 10) for _ in range(2000)]
    values += [float(draw.randrange(10**12)) / 10 ** draw.randrange(12) for _ in range(2000)]
    for value in values:
        text = pddl_number(value)
        assert re.fullmatch(r"\d+(\.\d+)?", text), (value, text)
        assert float(text) == value, (value, text)
        if "." not in text:
            assert int(text) < 2**31  # VAL reads whole numbers as 32-bit integers
    for bad in (math.inf, math.nan, -1.0):
        with pytest.raises(ValueError):
            pddl_number(bad)


@pytest.mark.parametrize("planner", sorted(PLANNER_NAMES))
def test_values_that_once_rendered_wrongly_plan_correctly(tmp_path: Path, planner: str) -> None:
    state = {"agents": {"human": {"knowledge": 3.0000000000000004, "motivation": 1e-7,
                                  "capacity": 1e-12}}}
    scenario = load_scenario(_scenario(tmp_path, state=state))
    problem = render_problem(scenario, load_domain(scenario.domain_dir))
    assert "(= (knowledge human) 3.0000000000000004)" in problem
    assert "(= (motivation human) 0.0000001)" in problem
    result = solve(scenario, planner_named(planner, Options(timeout_s=60)))
    assert result.plan.actions and result.cost > 0


def test_fast_downward_gets_whole_seconds_and_plans_with_a_fractional_timeout() -> None:
    command = FastDownward().command(Path("D"), Path("P"), Options(timeout_s=2.5))
    assert command[command.index("--overall-time-limit") + 1] == "3s"
    result = solve(load_scenario(PAPER), planner_named("fast-downward", Options(timeout_s=2.5)))
    assert result.plan.actions


@pytest.mark.parametrize(("code", "error"), [(36, PlannerRejected), (33, PlannerRejected),
                                             (232, PlannerTimeout), (21, PlannerTimeout)])
def test_fast_downward_exit_codes(tmp_path: Path, code: int, error: type[Exception]) -> None:
    domain = load_domain(load_scenario(PAPER).domain_dir)
    with pytest.raises(error):
        FastDownward().outcome(Finished(code, "", tmp_path, 0.1), domain)


class _RejectedKairos(Kairos):
    """Kairos given a problem it refuses, as a broken template would make."""

    def command(self, domain: Path, problem: Path, options: Options) -> list[str]:
        problem.write_text(problem.read_text().replace("(= (base-cost) 1)", "(= (base-cost) 1.)"))
        return super().command(domain, problem, options)


def test_a_planner_refusing_its_input_stops_a_simulation_rather_than_fail_a_run() -> None:
    from hrcplan.simulate import Settings, simulate
    from hrcplan.timeline import Timeline

    with pytest.raises(PlannerRejected, match="kairos refused the domain or problem"):
        simulate(load_scenario(PAPER), Timeline(), planner_named(_RejectedKairos()), Settings())


def test_numbers_are_bounded_and_val_must_agree_with_the_planner(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"base_cost: 3000000000(\.0)? is outside \[0, 1e\+06\]"):
        load_scenario(_scenario(tmp_path, base_cost=3e9))
    with pytest.raises(InputError, match=r"knowledge: 10+\.\.\.0+ is outside"):
        load_scenario(_scenario(tmp_path, state={"agents": {"human": {"knowledge": 10**400}}}))
    big = load_scenario(_scenario(tmp_path, base_cost=1e6, state={"max_cost": 1e6, "agents": {
        "human": {"knowledge": 1e6, "motivation": 1e6, "capacity": 1e6}}}))
    result = solve(big, planner_named("kairos", Options(timeout_s=60)))
    assert result.plan.planner_cost is not None
    assert abs(result.cost - result.plan.planner_cost) < 1e-3 * result.cost
    with pytest.raises(InputError, match="above Fast Downward's limit"):
        render_problem(big, load_domain(big.domain_dir), classical=True)
    with pytest.raises(InvalidPlan, match=r"VAL computed the plan's value as -9\.06e\+09"):
        check_cost(Validation(-9.06e9, ""), 2.1e10, "kairos")
    check_cost(Validation(22.0004, ""), 22.0, "kairos")
    match = FINAL_VALUE.search("Plan valid\nFinal value: 2.100000002e+10 \n")
    assert match and float(match.group(1)) == 2.100000002e10


@pytest.mark.parametrize(("change", "message"), [
    ({"locations": ["wp1", "wp2", "wp3", "wp4", "wp5\n"]}, r"locations\[4\]: 'wp5\\n' is not"),
    ({"locations": ["wp1", "wp2", "wp3", "wp4", "either"]}, r"locations\[4\]: 'either' is a PDDL"),
    ({"name": "define"}, "name: 'define' is a PDDL keyword"),
    ({"objects": [{"name": "and", "type": "box", "at": "wp3"}]}, r"objects\[0\]\.name: 'and'"),
    ({"objects": [{"name": "number", "type": "box", "at": "wp3"}]}, "'number' is a PDDL"),
    ({"objects": [{"name": "total-time", "type": "box"}]}, "'total-time' is a PDDL"),
    ({"agents": [{"name": "not", "type": "robot", "at": "wp1"}]}, "'not' is a PDDL keyword"),
    ({"locations": ["wp1", "typing"]}, "'typing' is a PDDL keyword"),
    ({"locations": ["w" * 65]}, "at most 64 characters"),
])
def test_names_are_whole_pddl_names_and_not_keywords(tmp_path: Path, change: dict[str, Any],
                                                     message: str) -> None:
    with pytest.raises(InputError, match=message):
        load_scenario(_scenario(tmp_path, **change))


@pytest.mark.parametrize(("goal", "message"), [
    (["at wp1 wp2"], r"goal\[0\]: \(at wp1 wp2\): argument 1 of at must be a locatable; "
                     "wp1 is a location"),
    (["at blue green"], r"argument 2 of at must be a location; green is a box"),
    (["holding blue blue"], r"argument 1 of holding must be a agent; blue is a box"),
    (["hand-free wp3"], r"argument 1 of hand-free must be a agent; wp3 is a location"),
])
def test_fact_arguments_are_type_checked(tmp_path: Path, goal: list[str], message: str) -> None:
    scenario = load_scenario(_scenario(tmp_path, goal=goal))
    with pytest.raises(InputError, match=message) as raised:
        check_scenario(scenario, load_domain(scenario.domain_dir))
    assert str(raised.value).startswith(str(scenario.path))


def test_a_badly_typed_fact_is_exit_2_on_the_command_line(cli: Cli, tmp_path: Path) -> None:
    result = cli("plan", _scenario(tmp_path, goal=["at wp1 wp2"]))
    assert result.exit_code == InputError.exit_code
    assert "goal[0]" in result.stderr and "Traceback" not in result.stderr


def test_a_problem_being_solved_elsewhere_is_waited_for_not_solved_again(
        tmp_path: Path) -> None:
    scenario, kairos, options = load_scenario(PAPER), ADAPTERS["kairos"], Options(timeout_s=30)
    solve(scenario, planner_named(kairos, options, cache=PlanCache(tmp_path / "first")))
    [entry] = (tmp_path / "first").rglob("*.json")
    key, data = entry.stem, json.loads(entry.read_text())["data"]
    cache = PlanCache(tmp_path / "shared")
    results: list[Any] = []
    with cache.solving(key, 30):  # another process is solving this very problem
        waiting = threading.Thread(target=lambda: results.append(
            solve(scenario, planner_named(kairos, options, cache=cache))))
        waiting.start()
        waiting.join(0.5)
        assert waiting.is_alive(), "it waits for the lock rather than run the planner"
        # The other process's plan:
        cache.put(key, dataclasses.replace(Entry.from_json(data), planner_time_s=123.0))
    waiting.join(30)
    assert results[0].planner_time_s == 123.0, "the entry is read, not solved again"


def test_a_hold_is_waited_for_no_longer_than_the_time_limit(tmp_path: Path) -> None:
    scenario, kairos, options = load_scenario(PAPER), ADAPTERS["kairos"], Options(timeout_s=1)
    solve(scenario, planner_named(kairos, options, cache=PlanCache(tmp_path / "first")))
    [entry] = (tmp_path / "first").rglob("*.json")
    cache = PlanCache(tmp_path / "shared")
    held, done = threading.Event(), threading.Event()

    def hold() -> None:  # another holder, stopped or failing (its own file description)
        with cache.solving(entry.stem, 30):
            held.set()
            done.wait(30)

    holder = threading.Thread(target=hold)
    holder.start()
    held.wait(10)
    began = time.monotonic()
    result = solve(scenario, planner_named(kairos, options, cache=cache))
    assert 1 <= time.monotonic() - began < 10
    done.set()
    holder.join(10)
    assert result.validation.report != "(from the plan cache)", "solved after the wait"


def test_validation_files_written_over_keep_no_old_tail(tmp_path: Path) -> None:
    path = tmp_path / "plan.txt"
    for text in ("(move robot wp1 wp3)\n" * 50, "(move robot wp1 wp3)\n", ""):
        _write_over(path, text)
        assert path.read_text() == text


# -- 2. hangs and leaks -------------------------------------------------------------


def _fake_command(mode: str, *extra: str | Path) -> str:
    return shlex.join(fake(mode, *map(str, extra)).words)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="Linux subreaper")
def test_a_child_in_its_own_session_cannot_hold_hrcplan_past_the_timeout(tmp_path: Path) -> None:
    pidfile = tmp_path / "child.pid"
    began = time.monotonic()
    done = _plan_command(PAPER, "--planner-cmd", _fake_command("session", pidfile),
                         "--timeout", "1")
    assert done.returncode == PlannerTimeout.exit_code, done.stderr
    assert time.monotonic() - began < 30
    assert _gone(int(pidfile.read_text())), "the planner's child outlived hrcplan"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="Linux subreaper")
def test_a_planner_that_exits_leaving_a_child_holding_its_output(tmp_path: Path) -> None:
    pidfile = tmp_path / "child.pid"
    began = time.monotonic()
    done = _plan_command(PAPER, "--planner-cmd", _fake_command("leave", pidfile),
                         "--timeout", "100", "--json")
    assert done.returncode == 0, done.stderr
    assert time.monotonic() - began < 60  # not the 100 s of the timeout
    assert len(json.loads(done.stdout)["actions"]) == 7
    assert _gone(int(pidfile.read_text())), "the planner's child outlived hrcplan"
    began = time.monotonic()  # in a library's host, no wait either
    leaves = planner_named(fake("leave", str(pidfile)), Options(timeout_s=100))
    result = solve(load_scenario(PAPER), leaves)
    assert time.monotonic() - began < 60 and len(result.plan.actions) == 7
    os.kill(int(pidfile.read_text()), signal.SIGKILL)


def _children(pid: int) -> list[int]:
    found = []
    for path in Path(f"/proc/{pid}/task").glob("*/children"):
        found += [int(p) for p in path.read_text().split()]
    return found


def _sweep_process(out: Path, runs: int = 40) -> subprocess.Popen[bytes]:
    command = [sys.executable, "-m", "hrcplan", "sweep", "table1", "--runs", str(runs),
               "--workers", "2", "--no-cache", "--scenario", str(PAPER), "--out", str(out)]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    for _ in range(600):
        if (out / "runs.jsonl").exists() and (out / "runs.jsonl").read_text():
            return process
        time.sleep(0.05)
    process.kill()
    pytest.fail("the sweep wrote no run")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="Linux parent-death signal")
@pytest.mark.parametrize("how", [signal.SIGKILL, signal.SIGTERM])
def test_sweep_workers_end_with_the_main_process(tmp_path: Path, how: signal.Signals) -> None:
    process = _sweep_process(tmp_path)
    workers = _children(process.pid)
    assert len(workers) >= 2
    process.send_signal(how)
    process.wait(timeout=30)
    for worker in workers:
        assert _gone(worker), f"sweep worker {worker} outlived the main process ({how.name})"
    if how == signal.SIGTERM:
        assert process.returncode == 128 + signal.SIGTERM
        assert process.stderr is not None
        stderr = process.stderr.read()
        assert b"Traceback" not in stderr, stderr


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc")
def test_a_killed_worker_is_a_one_line_error_and_resume_completes(cli: Cli,
                                                                   tmp_path: Path) -> None:
    process = _sweep_process(tmp_path, runs=5)  # 20 runs, a worker killed after the first
    os.kill(_children(process.pid)[0], signal.SIGKILL)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 11, stderr
    assert b"a sweep worker process died" in stderr and b"Traceback" not in stderr
    kept = (tmp_path / "runs.jsonl").read_text().splitlines()
    result = cli("sweep", "table1", "--runs", "5", "--workers", "1", "--scenario", PAPER,
                 "--out", tmp_path, "--resume", "--json")
    assert result.exit_code == 0, result.output
    rows = (tmp_path / "runs.jsonl").read_text().splitlines()
    assert 1 <= len(kept) < len(rows) == 20 and rows[:len(kept)] == kept


# -- 3. unbounded memory and output ----------------------------------------------------


def test_endless_planner_output_is_capped_and_the_plan_kept() -> None:
    result = run_planner(fake("endless"), load_domain(load_scenario(PAPER).domain_dir),
                         render_problem(load_scenario(PAPER),
                                        load_domain(load_scenario(PAPER).domain_dir)),
                         Options(timeout_s=3))
    assert result.plan is not None and len(result.plan.actions) == 7
    assert len(result.output) < 3 * 2**20
    assert "bytes of output left out here" in result.output


def test_yaml_alias_bombs_huge_files_and_long_lists_are_refused_briefly(tmp_path: Path) -> None:
    bomb = tmp_path / "bomb.yaml"
    lines = ['a0: &a0 ["x", "x", "x", "x", "x", "x", "x", "x", "x"]']
    lines += [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 9)}]" for i in range(1, 13)]
    bomb.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match=f"more than {MAX_ALIASES} aliases"):
        load_scenario(bomb)
    huge = tmp_path / "huge.yaml"
    huge.write_bytes(b"#" * (MAX_INPUT_BYTES + 1))
    with pytest.raises(InputError, match="larger than 4 MiB"):
        load_scenario(huge)
    # Values whose quoting would take tens of kilobytes (a list of the wrong items, a
    # mapping where a list belongs): the error quotes a cut of one of them at most.
    n = 10**4
    many = _scenario_text(tmp_path, init="{" + ", ".join(f"k{i}: {i}" for i in range(n)) + "}",
                          locations="[" + ", ".join(map(str, range(n))) + "]")
    with pytest.raises(InputError) as raised:
        load_scenario(many)
    assert len(str(raised.value)) < 300


def test_the_duplicate_name_check_names_a_few(tmp_path: Path) -> None:
    names = [f"wp{i}" for i in range(25_000)]  # many: a check quadratic in them would hang
    path = _scenario_text(tmp_path, locations="[" + ", ".join(names + names[:30]) + "]")
    with pytest.raises(InputError, match=r"names used twice: wp0, wp1, .* \(20 more\)") as raised:
        load_scenario(path)
    assert len(str(raised.value)) < 400


# -- 4. tracebacks -> one-line errors ----------------------------------------------------


@pytest.mark.parametrize(("text", "message"), [
    (b"name: \xff\xfe\n", "byte 7 is not UTF-8"),
    (b"name: paper\n1: x\n", "line 2, column 1: not valid YAML: the key 1 is not text"),
    (b"name: paper\nname: other\n", "line 2, column 1: .*the key 'name' is given twice "
                                    r"\(first on line 1\)"),
    (b"base_cost: " + b"9" * 5000 + b"\n", "line 1, column 12: not valid YAML: a number of "
                                           "5000 digits"),
    (b"name: paper\nx: a\x00b\n", r"line 2, column 5: not valid YAML: the character #x0000 "
                                 "cannot be in YAML"),
    (b"name: paper\ndate: 2024-02-30\n", "line 2, column 7: not valid YAML: '2024-02-30' "
                                        r"cannot be read \(day is out of range"),
    (b"x: " + b"[" * 5000 + b"]" * 5000 + b"\n", "nested too deeply|not valid YAML"),
])
def test_bad_yaml_is_a_one_line_error(tmp_path: Path, text: bytes, message: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_bytes(text)
    with pytest.raises(InputError, match=message):
        load_scenario(path)


def test_sums_cannot_overflow(tmp_path: Path) -> None:
    state = {"max_cost": 1e308, "agents": {"human": {"knowledge": 1e308, "motivation": 1e308}}}
    with pytest.raises(InputError, match=r"max_cost: 1e\+308 is outside"):
        load_scenario(_scenario(tmp_path, state=state))


def test_results_that_are_not_utf8_or_not_a_file(cli: Cli, tmp_path: Path) -> None:
    args = ["sweep", "table1", "--runs", "1", "--workers", "1", "--scenario", PAPER,
            "--out", tmp_path, "--resume", "--json"]
    (tmp_path / "runs.jsonl").write_bytes(b'{"key": "\xff"}\n')
    result = cli(*args)
    assert result.exit_code == InputError.exit_code
    assert "is not UTF-8" in json.loads(result.stdout)["error"]
    (tmp_path / "runs.jsonl").unlink()
    (tmp_path / "runs.jsonl").symlink_to("/dev/zero")
    result = cli(*args)
    assert result.exit_code == InputError.exit_code
    assert "not a regular file" in json.loads(result.stdout)["error"]


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs /dev/full")
def test_a_full_disk_is_an_output_error() -> None:
    with open("/dev/full", "ab", buffering=0) as sink, \
            pytest.raises(OutputError, match="the disk is full"):
        _append(sink, Path("runs.jsonl"), b'{"key": "x"}\n', sync=True)


def test_a_planner_script_without_a_shebang(cli: Cli, tmp_path: Path) -> None:
    script = tmp_path / "planner"
    script.write_text("echo hello\n")
    script.chmod(0o755)
    result = cli("plan", PAPER, "--planner-cmd", f"{script} DOMAIN PROBLEM", "--json")
    assert result.exit_code == PlannerNotFound.exit_code
    assert "a '#!' first line" in json.loads(result.stdout)["error"]


@pytest.mark.parametrize(("mode", "message"), [
    ("noop", r"has an action without arguments"),
    ("badcost", r"cannot read the number '1\.2\.3'"),
])
def test_odd_planner_lines(mode: str, message: str) -> None:
    with pytest.raises(PlanParseError, match=message):
        _solve(fake(mode))


def _domain_with_template(tmp_path: Path, template: str) -> Path:
    domain = tmp_path / "domain"
    domain.mkdir()
    for name in ("domain.pddl", "classical.pddl"):
        (domain / name).write_text((ROOT / "domains" / "paper" / name).read_text())
    (domain / "problem.pddl.j2").write_text(template)
    return _scenario(tmp_path, domain=str(domain))


@pytest.mark.parametrize(("template", "message"), [
    ("{{ 1/0 }}", "ZeroDivisionError"),
    ("{% macro f() %}{{ f() }}{% endmacro %}{{ f() }}", "recurses without end"),
    ("{{ 'a' * 10**9 }}", r"\* would build a value larger"),
    ("{{ 10 ** 100000 }}", "an exponent above 64"),
    ("{{ cycler.__init__.__globals__.os.system('touch PWNED') }}", "unsafe"),
    ("{{ lipsum.__globals__['os'].system('touch PWNED') }}", "unsafe|'lipsum' is undefined"),
    ("{{ name.__class__.__mro__ }}", "unsafe"),
])
def test_templates_run_in_a_sandbox(cli: Cli, tmp_path: Path, template: str,
                                    message: str) -> None:
    scenario = _domain_with_template(tmp_path, template)
    with pytest.raises(DomainError, match=message):
        render_problem(load_scenario(scenario), load_domain(scenario.parent / "domain"))
    result = cli("render", scenario)
    assert result.exit_code == DomainError.exit_code and "Traceback" not in result.output
    assert not list(Path.cwd().glob("PWNED")) and not list(tmp_path.glob("PWNED"))


# -- 5. security ------------------------------------------------------------------------


def test_an_error_does_not_print_a_file_given_in_the_wrong_place(cli: Cli,
                                                                 tmp_path: Path) -> None:
    secret = tmp_path / "secret"
    secret.write_text("root:x:0:0:s3cr3t-value:/root:/bin/bash\nuser:x:1000:1000::/home\n")
    grid = tmp_path / "grid.yaml"
    grid.write_text(f"scenarios: [{PAPER}]\ntimeline: {secret}\n")
    result = cli("sweep", "grid", grid, "--out", tmp_path / "out")
    assert result.exit_code == InputError.exit_code
    assert "s3cr3t" not in result.output and "root:x" not in result.output
    for option in ("--state", "--timeline"):
        result = cli("simulate", PAPER, option, secret)
        assert result.exit_code == InputError.exit_code
        assert "s3cr3t" not in result.output


def test_two_sweeps_cannot_write_one_results_directory(cli: Cli, tmp_path: Path) -> None:
    with results_lock(tmp_path):
        result = cli("sweep", "table1", "--runs", "1", "--scenario", PAPER, "--out", tmp_path)
    assert result.exit_code == OutputError.exit_code
    assert "another sweep is writing its results here" in result.stderr
    assert not (tmp_path / "runs.jsonl").exists()
    result = cli("sweep", "table1", "--runs", "1", "--workers", "1", "--scenario", PAPER,
                 "--out", tmp_path)
    assert result.exit_code == 0, result.output  # the lock went with its holder


# -- 6. smaller ---------------------------------------------------------------------------


@pytest.mark.parametrize("planner", sorted(PLANNER_NAMES))
@pytest.mark.parametrize("goal", [[], ["at blue wp4", "hand-free robot"]], ids=["empty", "true"])
def test_a_goal_that_holds_is_solved_by_the_empty_plan(cli: Cli, tmp_path: Path, planner: str,
                                                       goal: list[str]) -> None:
    result = cli("plan", _scenario(tmp_path, goal=goal), "--planner", planner, "--json")
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["actions"] == [] and data["cost"] == 0 and data["valid"]


def test_duplicate_costs_are_refused(cli: Cli, tmp_path: Path) -> None:
    for costs in ("1,1", "1,1.0", "0:0.0000001:0.00000001"):
        result = cli("sweep", "fig5", "--costs", costs, "--out", tmp_path)
        assert result.exit_code == InputError.exit_code, costs
        assert "--costs" in result.stderr


def test_resume_accepts_another_spelling_of_the_same_paths(tmp_path: Path) -> None:
    out = tmp_path / "out"
    base = [sys.executable, "-m", "hrcplan", "sweep", "table1", "--runs", "1", "--workers",
            "1", "--json"]
    first = subprocess.run([*base, "--scenario", "problems/paper.yaml", "--out", str(out)],
                           cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert first.returncode == 0, first.stderr
    again = subprocess.run([*base, "--scenario", str(PAPER), "--out", "out", "--resume"],
                           cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert again.returncode == 0, again.stderr
    assert json.loads(again.stdout) == json.loads(first.stdout)


def test_the_grid_timeline_is_stored_resolved(cli: Cli, tmp_path: Path) -> None:
    (tmp_path / "t.yaml").write_text("events:\n  - {at: 5, agent: human, motivation: 3}\n")
    grid = tmp_path / "grid.yaml"
    grid.write_text(f"scenarios: [{PAPER}]\ntimeline: ./t.yaml\nruns: 1\n")
    result = cli("sweep", "grid", grid, "--workers", "1", "--out", tmp_path / "out")
    assert result.exit_code == 0, result.output
    stored = json.loads((tmp_path / "out" / "sweep.json").read_text())["timeline"]
    assert stored == str((tmp_path / "t.yaml").resolve())


def test_error_text_is_printed_as_it_is(cli: Cli) -> None:
    result = cli("plan", "run:x:1.yaml")
    assert result.exit_code == InputError.exit_code
    assert "run:x:1.yaml" in result.stderr and "\u274c" not in result.stderr


def test_an_empty_planner_command_is_an_error(cli: Cli) -> None:
    result = cli("plan", PAPER, "--planner-cmd", "")
    assert result.exit_code == InputError.exit_code
    assert "--planner-cmd" in result.stderr


# -- found by the adversarial pass ----------------------------------------------------


def test_grid_values_equal_as_numbers_are_duplicates(tmp_path: Path) -> None:
    from hrcplan.experiments import grid_specs

    grid = tmp_path / "grid.yaml"
    grid.write_text(f"scenarios: [{PAPER}]\nvary:\n  human.motivation: [1, 1.0]\n")
    with pytest.raises(InputError, match="a value is listed twice"):
        grid_specs(grid)


def test_result_rows_of_the_wrong_shape_are_refused(cli: Cli, tmp_path: Path) -> None:
    args = ["sweep", "table1", "--runs", "1", "--workers", "1", "--scenario", PAPER,
            "--out", tmp_path]
    assert cli(*args).exit_code == 0
    rows = (tmp_path / "runs.jsonl").read_text()
    (tmp_path / "runs.jsonl").write_text(rows.replace('"success": true', '"success": "yes"')
                                         .replace('"success": false', '"success": "no"'))
    result = cli(*args, "--resume")
    assert result.exit_code == InputError.exit_code
    assert "line 1 is not a result row" in result.stderr


def test_a_cache_entry_that_cannot_be_written_is_not_cached(tmp_path: Path) -> None:
    cache = PlanCache(tmp_path)
    key = cache.key("x")
    cache._path(key).mkdir(parents=True)  # in the way of the entry
    cache.put(key, Entry("kairos", Plan(()), 0.0, 0.0, False))
    assert cache.get(key) is None


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs /dev/full")
def test_an_output_onto_a_device_writes_into_it_and_never_replaces_it(cli: Cli) -> None:
    result = cli("render", PAPER, "-o", "/dev/full")
    assert result.exit_code == OutputError.exit_code
    assert "No space left on device" in result.stderr
    assert Path("/dev/full").is_char_device()


CLOSED_SAID = "standard output was closed when the command started"


@pytest.mark.parametrize(("args", "code", "said"), [
    (["plan", PAPER, "-p", "kairos", "--json"], OutputError.exit_code, CLOSED_SAID),
    (["render", PAPER], OutputError.exit_code, CLOSED_SAID),
    (["--help"], OutputError.exit_code, CLOSED_SAID),
    (["plan", "missing.yaml", "--json"], 2, "missing.yaml"),  # the error itself, on stderr
])
def test_an_answer_to_a_closed_stdout_is_an_error_on_stderr(args: list[str], code: int,
                                                            said: str) -> None:
    command = [sys.executable, "-m", "hrcplan", *map(str, args)]
    done = subprocess.run(["sh", "-c", 'exec "$@" >&-', "sh", *command], capture_output=True,
                          text=True, timeout=120)
    assert (done.returncode, "Traceback" in done.stderr) == (code, False), done.stderr
    assert said in done.stderr


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs /dev/full")
@pytest.mark.parametrize(("world", "redirect", "code", "said"), [
    (True, ">/dev/full", OutputError.exit_code, "No space left on device"),
    (True, ">&-", OutputError.exit_code, CLOSED_SAID),
    (False, ">/dev/full", 13, "cannot write to the world: No space left on device"),
    (False, ">&-", 13, "standard output is closed"),
])
def test_a_live_run_whose_stdout_fails_says_why(world: bool, redirect: str, code: int,
                                               said: str) -> None:
    hrcplan = shlex.join([sys.executable, "-m", "hrcplan"])
    run = f"{hrcplan} run {shlex.quote(str(PAPER))} -p kairos"
    if world:
        run += " --world " + shlex.quote(f"{hrcplan} world {shlex.quote(str(PAPER))}")
    else:
        run = "(echo '{\"type\": \"advance\", \"time\": 0}'; sleep 1) | " + run
    done = subprocess.run(["sh", "-c", f"{run} {redirect}"], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == code, done.stderr
    assert said in done.stderr and "internal error" not in done.stderr, done.stderr


def test_a_cache_dir_that_cannot_serve_is_refused_not_passed_over(cli: Cli,
                                                                    tmp_path: Path) -> None:
    (tmp_path / "a-file").write_text("")
    result = cli("sweep", "table1", "--runs", "2", "--planner", "kairos", "--cache-dir",
                 tmp_path / "a-file", "--out", tmp_path / "out")
    assert result.exit_code == OutputError.exit_code, result.output
    assert "a-file: cannot create this directory" in result.stderr
    assert not (tmp_path / "out").exists()


def test_ctrl_c_while_hrcplan_loads_is_an_interrupt_not_a_traceback() -> None:
    interrupt_at_load = """
import sys
class Interrupt:  # Ctrl-C as the command line's libraries load
    def find_spec(self, name, path, target=None):
        if name == "typer":
            raise KeyboardInterrupt
sys.meta_path.insert(0, Interrupt())
from hrcplan.__main__ import main
main()
"""
    interrupt_as_typer_builds = """
import sys
from hrcplan import cli
def interrupted(*args):
    raise KeyboardInterrupt  # Ctrl-C as Typer builds the command, before it runs
cli.only = interrupted
cli.main()
"""
    for script in (interrupt_at_load, interrupt_as_typer_builds):
        done = subprocess.run([sys.executable, "-c", script, "plan", PAPER],
                              capture_output=True, text=True, timeout=60)
        assert (done.returncode, done.stderr) == (130, "interrupted\n")


def test_a_termination_while_the_planners_module_loads_is_still_143(
        monkeypatch: pytest.MonkeyPatch) -> None:
    import types

    from hrcplan.cli import _terminated

    monkeypatch.setitem(sys.modules, "hrcplan.planners", types.ModuleType("hrcplan.planners"))
    with pytest.raises(SystemExit) as ended:
        _terminated(signal.SIGTERM, None)  # the module has no end_running_planners yet
    assert ended.value.code == 128 + signal.SIGTERM


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs /dev/full")
@pytest.mark.parametrize(("args", "code"), [
    (["plan", PAPER, "-p", "kairos", "--json"], OutputError.exit_code),
    (["plan", PAPER, "-p", "kairos"], OutputError.exit_code),
    (["render", PAPER], OutputError.exit_code),
    (["plan", "--help"], OutputError.exit_code),
    (["plan", "missing.yaml", "--json"], 2),  # the error itself, on stderr
])
def test_an_answer_stdout_cannot_take_is_an_error_on_stderr(args: list[str], code: int) -> None:
    command = [sys.executable, "-m", "hrcplan", *args]
    with open("/dev/full", "w") as full:
        done = subprocess.run(command, stdout=full, stderr=subprocess.PIPE, text=True,
                              timeout=120)
    assert done.returncode == code, done.stderr
    assert "Traceback" not in done.stderr and "Exception ignored" not in done.stderr
    assert ("No space left on device" if code == OutputError.exit_code
            else "missing.yaml") in done.stderr


@pytest.mark.parametrize("what", ["render", "plan", "render a problem larger than a pipe"])
def test_an_answer_whose_reader_left_ends_quietly_as_sigpipe_would(what: str,
                                                                   tmp_path: Path) -> None:
    args = {"render": ["render", PAPER], "plan": ["plan", PAPER, "-p", "kairos"]}.get(what)
    if args is None:  # Python's text layer drops the rest of a write a pipe cut short
        text = Path(PAPER).read_text().replace("../domains/paper", str(ROOT / "domains/paper"))
        many = ", ".join(f"l{i}" for i in range(3000))
        big = tmp_path / "big.yaml"
        big.write_text(text.replace("locations: [wp1, wp2, wp3, wp4, wp5]",
                                    f"locations: [wp1, wp2, wp3, wp4, wp5, {many}]"))
        args = ["render", big]
    process = subprocess.Popen([sys.executable, "-m", "hrcplan", *map(str, args)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert process.stdout is not None and process.stderr is not None
    if what.startswith("render a problem"):
        process.stdout.read(5)  # then leaves, as `| head -c 5` does
    process.stdout.close()  # the reader leaves before the end
    error = process.stderr.read()
    assert (process.wait(timeout=120), error) == (128 + signal.SIGPIPE, "")


def test_a_json_answer_is_escaped_for_a_stdout_that_cannot_take_unicode(tmp_path: Path) -> None:
    missing = tmp_path / "ünï.yaml"
    done = subprocess.run([sys.executable, "-m", "hrcplan", "plan", str(missing), "--json"],
                          capture_output=True, timeout=120,
                          env={**os.environ, "PYTHONIOENCODING": "ascii"})
    assert done.returncode == 2, done.stderr
    assert "ünï.yaml" in json.loads(done.stdout)["error"]


def test_no_planner_or_validator_directory_is_left_behind(tmp_path: Path) -> None:
    """An ended planner run's directory is removed while the next planner runs, and the
    last one when the process ends, sweep workers' too."""
    temp = tmp_path / "tmp"
    temp.mkdir()
    env = {**os.environ, "TMPDIR": str(temp)}
    for args in (["plan", PAPER, "--json"],
                 ["sweep", "table1", "--runs", "2", "--workers", "2", "--planner", "kairos",
                  "--out", tmp_path / "out", "--json"]):
        done = subprocess.run([sys.executable, "-m", "hrcplan", *map(str, args)],
                              capture_output=True, text=True, timeout=300, env=env)
        assert done.returncode == 0, done.stderr
        assert list(temp.iterdir()) == [], args


def test_a_thread_holding_a_lock_file_does_not_wait_for_itself(tmp_path: Path) -> None:
    """Locks are shared by key prefix: a cached stage around another cached stage may
    meet the lock file it holds already."""
    cache = PlanCache(tmp_path)
    began = time.monotonic()
    with cache.solving("ab" + "0" * 62, 30), cache.solving("ab" + "1" * 62, 30):
        pass
    assert time.monotonic() - began < 10, "it waited for its own lock"
    with cache.solving("ab" + "1" * 62, 30):  # released: taken again at once
        pass


def test_fast_downward_plans_with_a_twin_that_names_numeric_fluents_twice(
        tmp_path: Path) -> None:
    """Fast Downward's translator refuses :numeric-fluents: every occurrence is taken out
    of a hand-written twin, not only the first."""
    directory = tmp_path / "domain"
    shutil.copytree(load_scenario(PAPER).domain_dir, directory)
    twin = directory / "classical.pddl"
    text = twin.read_text()
    assert text.count(":numeric-fluents") == 1
    twin.write_text(text.replace(":numeric-fluents", ":numeric-fluents :numeric-fluents"))
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(PAPER.read_text().replace("../domains/paper", str(directory)))
    result = solve(load_scenario(scenario), planner_named("fast-downward", Options(timeout_s=30)))
    assert result.plan.actions and result.cost > 0


def test_a_yaml_input_larger_than_a_scenario_needs_is_refused_before_it_is_read(
        tmp_path: Path) -> None:
    """YAML takes seconds a MiB: a file far larger than any scenario, state or timeline is
    refused at once, saying the limit; one just under it is read."""
    events = "- {at: 1.5, agent: human, knowledge: 3}\n"
    path = tmp_path / "timeline.yaml"
    path.write_text("events:\n" + events * (MAX_YAML_CHARS // len(events) + 1))
    with pytest.raises(InputError, match=r"timeline.yaml: \d+ characters, more than the 256 KiB "
                                         r"a YAML input may have .*is this the right file\?"):
        read_document(path)
    path.write_text("events:\n" + events * ((MAX_YAML_CHARS - 8) // len(events)))
    assert len(read_document(path).data["events"]) == (MAX_YAML_CHARS - 8) // len(events)
