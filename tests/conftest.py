"""Shared fixtures: paths, the golden-file check and what the goldens hold, and a CLI
runner with a fixed console."""

from __future__ import annotations

import json
import os
import re
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

ROOT = Path(__file__).resolve().parent.parent
PROBLEMS = ROOT / "problems"
PAPER = PROBLEMS / "paper.yaml"
FIXTURES = Path(__file__).parent / "fixtures"
GOLDEN = Path(__file__).parent / "golden"
SCENARIOS = sorted(PROBLEMS.glob("*.yaml"))
DOMAINS = sorted(p for p in (ROOT / "domains").iterdir() if (p / "domain.pddl").exists())
CONSOLE_ENV = {"COLUMNS": "100", "NO_COLOR": "1", "TERM": "dumb"}


@pytest.fixture(autouse=True, scope="session")
def user_cache(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """The tests' own user cache directory (parsed domains), not the user's."""
    before = os.environ.get("XDG_CACHE_HOME")
    os.environ["XDG_CACHE_HOME"] = str(tmp_path_factory.mktemp("user-cache"))
    yield Path(os.environ["XDG_CACHE_HOME"])
    if before is None:
        del os.environ["XDG_CACHE_HOME"]
    else:
        os.environ["XDG_CACHE_HOME"] = before


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--update-golden", action="store_true",
                     help="Rewrite tests/golden/ from the current output.")


@pytest.fixture
def golden(request: pytest.FixtureRequest) -> Callable[[str, str], None]:
    """Compare text with tests/golden/NAME (or rewrite it with --update-golden)."""
    update = request.config.getoption("--update-golden")

    def check(name: str, text: str) -> None:
        path = GOLDEN / name
        if update:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text, encoding="utf-8")
            return
        assert path.exists(), f"no golden file {path}; run pytest --update-golden"
        assert text == path.read_text(encoding="utf-8")

    return check


NOMINAL = {
    "robot": ["(move robot wp1 wp3)", "(grasp robot green wp3)", "(move robot wp3 wp2)",
              "(place robot green wp2)"],
    "human": ["(grasp human blue wp4)", "(move human wp4 wp5)", "(place human blue wp5)"],
}
"""The paper's nominal plan (its Fig. 4A), each agent's actions in order: the human brings
the blue box from wp4 to wp5, the robot the green one from wp3 to wp2, in parallel."""

TIMED_ACTION = re.compile(r"(\d+\.\d+): \(([^()]+)\) \[(\d+(?:\.\d+)?)\]")
"""An action as the plan tables print it: ``start: (name args) [duration]``."""


def golden_text(name: str) -> str:
    return (GOLDEN / name).read_text(encoding="utf-8")


def golden_json(name: str) -> Any:
    """A JSON golden file, its masked timings read as null."""
    return json.loads(golden_text(name).replace("<time>", "null"))


def table_actions(table: str) -> list[tuple[float, str, float]]:
    """The actions of a plan table: (start, "(name args)", duration), in the table's order."""
    return [(float(start), f"({action})", float(duration))
            for start, action, duration in TIMED_ACTION.findall(table)]


def json_actions(actions: Iterable[dict[str, Any]]) -> list[tuple[float, str, float]]:
    """The actions of a plan as the JSON output writes them, as table_actions reads them."""
    found = []
    for a in actions:
        assert a["agent"] == a["args"][0]  # the acting agent is the first argument
        found.append((a["start"], f"({' '.join([a['name'], *a['args']])})", a["duration"]))
    return found


def by_agent(actions: Iterable[tuple[float, str, float]]) -> dict[str, list[str]]:
    """Each agent's actions in start order (the agent is an action's first argument)."""
    agents: dict[str, list[str]] = {}
    for _, action, _ in sorted(actions, key=lambda a: a[0]):
        agents.setdefault(_name_args(action)[1][0], []).append(action)
    return agents


def val_value_on_paper(actions: Iterable[tuple[float, str, float]]) -> float:
    """VAL's metric value of the timed plan on the paper's problem, as hrcplan renders and
    validates it; InvalidPlan if VAL rejects the plan."""
    from hrcplan.domain import load_domain
    from hrcplan.plan import Plan, PlanAction, in_start_order
    from hrcplan.render import render_problem
    from hrcplan.scenario import load_scenario
    from hrcplan.validate import validate

    scenario = load_scenario(PAPER)
    domain = load_domain(scenario.domain_dir)
    plan = Plan(in_start_order(PlanAction(start, duration, *_name_args(action))
                               for start, action, duration in actions))
    return validate(domain.text(False), render_problem(scenario, domain), plan.to_val()).value


def _name_args(action: str) -> tuple[str, tuple[str, ...]]:
    name, *args = action[1:-1].split()
    return name, tuple(args)


def mask(text: str) -> str:
    """Hide what changes from run to run: timings and temporary paths."""
    text = re.sub(r'("planner_time_s": )[0-9.e-]+', r"\1<time>", text)
    text = re.sub(r"(planner time:? )[0-9.]+ s", r"\1<time> s", text)
    return re.sub(r"/tmp/[^\s'\"]+", "<tmp>", text)


@pytest.fixture
def cli() -> Callable[..., object]:
    from hrcplan.cli import app

    runner = CliRunner()

    def run(*args: str | Path) -> object:
        return runner.invoke(app, [str(a) for a in args], env=CONSOLE_ENV)

    return run
