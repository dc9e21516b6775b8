"""The command line as users see it: golden output, JSON, errors and exit codes."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pddl
import pytest
import typer
from typer.testing import CliRunner

from hrcplan import __version__, command_line, pipeline, simulate
from hrcplan import cli as cli_module
from hrcplan.errors import (
    InputError,
    OutputError,
    PlannerNotFound,
    PlannerTimeout,
    PlanParseError,
    Unsolvable,
)
from hrcplan.scenario import load_scenario
from tests.conftest import (
    NOMINAL,
    PAPER,
    SCENARIOS,
    by_agent,
    golden_json,
    golden_text,
    json_actions,
    mask,
    table_actions,
    val_value_on_paper,
)
from tests.test_planners import fake

Cli = Callable[..., Any]


@pytest.mark.parametrize("classical", [False, True], ids=["durative", "classical"])
@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_render_golden_and_parses_back(cli: Cli, golden: Callable[[str, str], None],
                                       tmp_path: Path, path: Path, classical: bool) -> None:
    args = ["render", path, *(["--classical"] if classical else [])]
    result = cli(*args)
    assert result.exit_code == 0, result.output
    golden(f"render-{path.stem}{'-classical' if classical else ''}.pddl", result.stdout)
    out = tmp_path / "problem.pddl"
    assert cli(*args, "-o", out).exit_code == 0
    assert out.read_text() == result.stdout
    problem = pddl.parse_problem(str(out))  # the pddl package reads what we render
    scenario = load_scenario(path)
    names = {a.name for a in scenario.agents} | set(scenario.locations)
    assert {o.name for o in problem.objects} == names | {o.name for o in scenario.objects}
    assert {str(g) for g in problem.goal.operands} == {f"({' '.join(g)})" for g in scenario.goal}


def test_plan_table_golden(cli: Cli, golden: Callable[[str, str], None]) -> None:
    result = cli("plan", PAPER)
    assert result.exit_code == 0, result.output
    golden("plan-paper.txt", mask(result.stdout))
    frozen = golden_text("plan-paper.txt")
    actions = table_actions(frozen)
    assert by_agent(actions) == NOMINAL  # the paper's plan: both agents act
    assert val_value_on_paper(actions) == 25.0  # VAL accepts it, at the cost it shows
    assert "valid (VAL): yes   cost: 25   makespan: 120   actions: 7" in frozen
    assert max(start + duration for start, _, duration in actions) == 120.0


def test_plan_json_golden(cli: Cli, golden: Callable[[str, str], None]) -> None:
    result = cli("plan", PAPER, "--json")
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["status"] == "solved" and data["valid"] is True
    assert data["assigned"]["human"] > 0 and data["assigned"]["robot"] > 0
    assert [a["start"] for a in data["actions"]] == sorted(a["start"] for a in data["actions"])
    golden("plan-paper.json", mask(result.stdout))
    frozen = golden_json("plan-paper.json")
    actions = json_actions(frozen["actions"])
    assert by_agent(actions) == NOMINAL  # the paper's plan: both agents act
    assert val_value_on_paper(actions) == frozen["cost"] == 25.0  # VAL accepts it
    assert (frozen["status"], frozen["valid"], frozen["makespan"]) == ("solved", True, 120.0)
    assert frozen["assigned"] == {"robot": 4, "human": 3}


@pytest.mark.parametrize("planner", ["lpg", "fast-downward"])
def test_plan_json_other_planners(cli: Cli, planner: str) -> None:
    data = json.loads(cli("plan", PAPER, "--json", "--planner", planner).stdout)
    assert data["status"] == "solved" and data["valid"] is True and data["planner"] == planner
    assert {a["agent"] for a in data["actions"]} == {"robot", "human"}


def test_plan_with_unmotivated_human(cli: Cli, tmp_path: Path) -> None:
    state = tmp_path / "state.yaml"
    state.write_text("agents:\n  human: {motivation: 10}\n")
    data = json.loads(cli("plan", PAPER, "--state", state, "--json").stdout)
    assert data["assigned"] == {"robot": 8, "human": 0}


def _weighted(tmp_path: Path, time_weight: float) -> Path:
    """The paper scenario with another time_weight (its domain path made absolute)."""
    text = PAPER.read_text().replace("domain: ../domains/paper",
                                     f"domain: {PAPER.parent.parent / 'domains' / 'paper'}")
    path = tmp_path / f"paper-{time_weight:g}.yaml"
    path.write_text(re.sub(r"(?m)^time_weight: [0-9.]+", f"time_weight: {time_weight:g}", text))
    return path


@pytest.mark.parametrize("time_weight", [0, 0.1, 0.125])
@pytest.mark.parametrize("planner", ["kairos", "lpg", "fast-downward"])
def test_an_unmotivated_human_gets_nothing_at_any_time_weight(
        cli: Cli, tmp_path: Path, planner: str, time_weight: float) -> None:
    # A zero time term once read as "unit costs" by Kairos, which then gave the
    # human 3 actions: the metric must still be the state's costs.
    state = tmp_path / "state.yaml"
    state.write_text("agents:\n  human: {motivation: 10}\n")
    scenario = _weighted(tmp_path, time_weight)
    assert ("(* 0 (total-time))" in cli("render", scenario).stdout) is False
    data = json.loads(cli("plan", scenario, "--state", state, "--json",
                          "--planner", planner).stdout)
    assert data["assigned"] == {"robot": 8, "human": 0}


def test_plan_out_dir_and_gantt(cli: Cli, tmp_path: Path) -> None:
    assert cli("plan", PAPER, "--out", tmp_path / "run", "--gantt", tmp_path / "plan.png"
               ).exit_code == 0
    assert (tmp_path / "run" / "plan.txt").read_text().startswith("0.0000: (")
    assert (tmp_path / "plan.png").read_bytes().startswith(b"\x89PNG")


def test_version_and_help(cli: Cli) -> None:
    assert cli("--version").stdout.strip() == f"hrcplan {__version__}"
    for args in (["-h"], ["plan", "--help"], ["render", "-h"]):
        result = cli(*args)
        assert result.exit_code == 0 and "Usage" in result.stdout


def test_help_shows_the_registry_and_the_simulator_defaults() -> None:
    assert pipeline.PLANNER_NAMES == command_line.PLANNER_NAMES
    assert command_line.DEFAULT_PLANNER == pipeline.DEFAULT_PLANNER
    assert command_line.DEFAULT_MAX_REPLANS == simulate.DEFAULT_MAX_REPLANS


def _imported(*args: str | Path) -> set[str]:
    """The modules a whole command (in a new process) imports."""
    script = ("import json, sys\nfrom hrcplan.cli import app\n"
              "app(sys.argv[1:], standalone_mode=False)\n"
              "print(json.dumps(sorted(sys.modules)), file=sys.stderr)")
    done = subprocess.run([sys.executable, "-c", script, *map(str, args)],
                          capture_output=True, text=True, check=True)
    return {name.split(".")[0] if not name.startswith("hrcplan") else name
            for name in json.loads(done.stderr.splitlines()[-1])}


PLOTS_AND_SWEEPS = {"matplotlib", "dask", "distributed", "hrcplan.sweep", "hrcplan.experiments",
                    "hrcplan.gantt"}
PARSERS = {"jinja2", "pddl", "pddlpy", "antlr4", "lark"}


def test_help_imports_typer_alone() -> None:
    assert not _imported("--help") & (PLOTS_AND_SWEEPS | PARSERS | {
        "rich", "pydantic", "yaml", "hrcplan.planners", "hrcplan.simulate"})


def test_plan_imports_neither_sweeps_nor_plots_nor_parsers() -> None:
    _imported("plan", PAPER, "--json")  # the domain is parsed once, then cached
    modules = _imported("plan", PAPER, "--json")
    assert {"hrcplan.pipeline", "jinja2"} <= modules
    assert not modules & (PLOTS_AND_SWEEPS | PARSERS - {"jinja2"})
    assert not modules & {"hrcplan.controller", "hrcplan.messages", "hrcplan.simulate"}
    assert "pydantic" not in modules, "a scenario checked before is read from the user cache"
    assert "rich" not in modules, "a JSON answer is written without rich"


def _commands(group: typer.Typer, prefix: tuple[str, ...] = ()) -> Iterator[tuple[str, ...]]:
    for command in group.registered_commands:
        yield (*prefix, cli_module._command_name(command))
    for sub in group.registered_groups:
        assert sub.name is not None and sub.typer_instance is not None
        yield from _commands(sub.typer_instance, (*prefix, sub.name))


def test_tables_into_a_file_are_not_cut_at_80_columns(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("COLUMNS", raising=False)
    assert command_line.console().width == command_line.UNCUT_WIDTH  # pytest's stdout: no tty
    monkeypatch.setenv("COLUMNS", "100")
    assert command_line.console().width == 100


def test_no_float_option_takes_nan() -> None:
    """Typer's range checks let NaN through: every float option of every command says no."""
    runner = CliRunner()
    checked = []
    for name in _commands(cli_module.app):
        command: Any = typer.main.get_command(cli_module.app)
        for part in name:
            command = command.commands[part]
        arguments = [str(PAPER) for p in command.params if p.param_type_name == "argument"]
        for option in command.params:
            if option.param_type_name == "option" and type(option.type).__name__ == "FloatRange":
                result = runner.invoke(cli_module.app, [*name, *arguments, option.opts[0], "nan"])
                assert result.exit_code == 2, (name, option.opts, result.output)
                assert "nan is not a number" in result.output, (name, option.opts)
                checked.append(option.opts[0])
    assert {"--timeout", "--sensor-sigma", "--time-scale"} <= set(checked), checked
    assert len(checked) > 10, checked


def test_the_command_alone_answers_as_the_whole_app() -> None:
    """main() builds only the command named; its help and usage errors are the whole app's."""
    runner = CliRunner()
    names = list(_commands(cli_module.app))
    assert len(names) > 10 and ("sweep", "table1") in names
    for name in names:
        for args in ([*name, "--help"], [*name, "--no-such-option"]):
            alone = runner.invoke(cli_module.only(cli_module.app, args), args)
            whole = runner.invoke(cli_module.app, args)
            assert (alone.exit_code, alone.output) == (whole.exit_code, whole.output), args
    for args in (["--help"], ["no-such-command"], []):
        assert cli_module.only(cli_module.app, args) is cli_module.app


def _script_error(cli: Cli, *args: Any) -> Any:
    result = cli(*args)
    assert result.stdout == "" or result.stdout.startswith("{"), "no partial output"
    assert "Traceback" not in result.output
    return result


@pytest.mark.parametrize(("args", "code", "message"), [
    (["plan", "missing.yaml"], InputError.exit_code, "missing.yaml: no such file"),
    (["plan", PAPER, "--planner", "optic"], InputError.exit_code,
     "--planner: unknown planner 'optic'"),
    (["plan", PAPER, "--planner-cmd", "no-such-planner DOMAIN PROBLEM"],
     PlannerNotFound.exit_code, "no-such-planner (from --planner-cmd) is not on PATH"),
    (["render", PAPER, "--state", "missing-state.yaml"], InputError.exit_code,
     "missing-state.yaml: no such file"),
])
def test_errors_are_one_clear_line(cli: Cli, args: list[Any], code: int, message: str) -> None:
    result = _script_error(cli, *args)
    assert result.exit_code == code
    assert message in result.stderr
    assert result.stderr.startswith("error: ")


@pytest.mark.parametrize(("mode", "status", "code"), [
    ("noplan", "unsolvable", Unsolvable.exit_code),
    ("garbage", "error", PlanParseError.exit_code),
])
def test_planner_failures_in_json(cli: Cli, mode: str, status: str, code: int) -> None:
    template = " ".join(fake(mode).words)
    result = _script_error(cli, "plan", PAPER, "--planner-cmd", template, "--json")
    assert result.exit_code == code
    data = json.loads(result.stdout)
    assert data["status"] == status and data["valid"] is False and data["error"]


def test_render_error_writes_no_file(cli: Cli, tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    text = PAPER.read_text().replace("../domains/paper", str(PAPER.parent.parent / "domains/paper"))
    bad.write_text(text.replace("at: wp4}", "at: wp9}"))
    out = tmp_path / "problem.pddl"
    result = _script_error(cli, "render", bad, "-o", out)
    assert result.exit_code == InputError.exit_code
    assert "agents[1].at: unknown location 'wp9'" in result.stderr
    assert not out.exists()


def test_python_dash_m_works() -> None:
    import subprocess

    done = subprocess.run([sys.executable, "-m", "hrcplan", "--version"], capture_output=True,
                          text=True, check=True)
    assert done.stdout.strip() == f"hrcplan {__version__}"


def test_planner_timeout_exit_code(cli: Cli, tmp_path: Path) -> None:
    template = " ".join(fake("hang", str(tmp_path / "pid")).words)
    result = _script_error(cli, "plan", PAPER, "--planner-cmd", template, "--timeout", "0.5",
                           "--json")
    assert result.exit_code == PlannerTimeout.exit_code
    assert json.loads(result.stdout)["status"] == "timeout"


@pytest.mark.parametrize("args", [
    ["render", PAPER, "-o", "{blocker}/problem.pddl"],
    ["plan", PAPER, "--out", "{blocker}"],
    ["simulate", PAPER, "--gantt", "{blocker}/run.png"],
])
def test_unwritable_output_is_one_clear_error(cli: Cli, tmp_path: Path, args: list[Any]) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory")
    result = _script_error(cli, *[str(a).format(blocker=blocker) for a in args])
    assert result.exit_code == OutputError.exit_code
    assert "choose another path" in result.stderr


@pytest.mark.parametrize(("suffix", "magic"), [(".svg", b"<?xml"), (".pdf", b"%PDF")])
def test_gantt_in_vector_formats_the_same_bytes_every_time(cli: Cli, tmp_path: Path,
                                                           suffix: str, magic: bytes) -> None:
    charts = [tmp_path / f"plan{i}{suffix}" for i in (1, 2)]
    for chart in charts:
        assert cli("plan", PAPER, "--gantt", chart).exit_code == 0
    assert charts[0].read_bytes().startswith(magic)
    assert charts[0].read_bytes() == charts[1].read_bytes()


def test_gantt_must_be_png(cli: Cli, tmp_path: Path) -> None:
    result = _script_error(cli, "plan", PAPER, "--gantt", tmp_path / "chart.txt")
    assert result.exit_code == InputError.exit_code
    assert "does not end in .png" in result.stderr


def test_bad_planner_template_is_an_input_error(cli: Cli) -> None:
    result = _script_error(cli, "plan", PAPER, "--planner-cmd", "cat DOMAIN")
    assert result.exit_code == InputError.exit_code
    assert "--planner-cmd: 'cat DOMAIN' must" in result.stderr


def test_missing_domain_directory_names_the_field(cli: Cli, tmp_path: Path) -> None:
    bad = tmp_path / "scenario.yaml"
    bad.write_text(PAPER.read_text().replace("../domains/paper", "../domains/nope"))
    result = _script_error(cli, "plan", bad)
    assert result.exit_code == InputError.exit_code
    assert f"{bad}: domain: " in result.stderr and "is not a directory" in result.stderr


@pytest.mark.parametrize("args", [["--seed", "-5"], ["--timeout", "inf"]])
def test_out_of_range_options_are_usage_errors(cli: Cli, args: list[str]) -> None:
    result = cli("simulate", PAPER, *args)
    assert result.exit_code == 2 and "Traceback" not in result.output
