"""Shared fixtures: paths, the golden-file check, and a CLI runner with a fixed console."""

from __future__ import annotations

import os
import re
from collections.abc import Callable, Iterator
from pathlib import Path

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
