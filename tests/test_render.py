"""Rendering: templates are compiled once per domain directory, and edits are still seen."""

from __future__ import annotations

import os
import shutil
from functools import cache
from pathlib import Path

import pytest

from hrcplan import render
from hrcplan.domain import load_domain
from hrcplan.errors import DomainError
from hrcplan.render import render_problem
from hrcplan.scenario import load_scenario
from tests.conftest import PAPER, ROOT


def _paper_in(tmp_path: Path) -> Path:
    """The paper's scenario on a copy of its domain; returns the copy's template."""
    shutil.copytree(ROOT / "domains" / "paper", tmp_path / "paper")
    scenario = PAPER.read_text().replace("domain: ../domains/paper", "domain: paper")
    (tmp_path / "paper.yaml").write_text(scenario)
    return tmp_path / "paper" / "problem.pddl.j2"


def _render(tmp_path: Path) -> str:
    scenario = load_scenario(tmp_path / "paper.yaml")
    return render_problem(scenario, load_domain(scenario.domain_dir))


def test_an_edited_template_is_rendered_anew(tmp_path: Path) -> None:
    template = _paper_in(tmp_path)
    first = _render(tmp_path)
    paper = load_scenario(PAPER)
    assert first == render_problem(paper, load_domain(paper.domain_dir))
    template.write_text(template.read_text() + "{% block init_extra %} (edited){% endblock %}")
    later = os.stat(template).st_mtime + 5  # a new mtime, however coarse the file system's
    os.utime(template, (later, later))
    second = _render(tmp_path)
    last = "(= (capacity human wp5) 0)"
    assert second == first.replace(f"{last})", f"{last} (edited))")


def test_an_edited_included_template_is_rendered_anew(tmp_path: Path) -> None:
    """The problems kept with a domain are forgotten when a template they read changes."""
    template = _paper_in(tmp_path)
    extra = template.parent / "extra.j2"
    template.write_text('{% extends "agent-state-problem.pddl.j2" %}'
                        '{% block init_extra %}{% include "extra.j2" %}{% endblock %}')
    extra.write_text("\n    ; version one\n")
    assert "; version one" in _render(tmp_path)
    extra.write_text("\n    ; version two\n")
    later = os.stat(extra).st_mtime + 5  # a new mtime, however coarse the file system's
    os.utime(extra, (later, later))
    assert "; version two" in _render(tmp_path)


def test_a_broken_template_names_its_file_and_line(tmp_path: Path) -> None:
    template = _paper_in(tmp_path)
    broken = "\n{% block init_extra %}{{ nothing( }}{% endblock %}"
    template.write_text(template.read_text() + broken)
    with pytest.raises(DomainError, match=r"problem\.pddl\.j2: line 4: "):
        _render(tmp_path)


@pytest.mark.parametrize("keep", [0, 8, 12, 40, -1])
def test_compiled_templates_are_kept_and_a_damaged_one_is_a_miss(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, keep: int) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "user-cache"))
    monkeypatch.setattr(render, "_environment", cache(render._environment.__wrapped__))
    _paper_in(tmp_path)
    first = _render(tmp_path)
    # Named by the sandbox's code (templates-HASH): its checks are compiled in.
    kept = sorted(next((tmp_path / "user-cache" / "hrcplan").glob("templates-*")).iterdir())
    assert len(kept) == 2  # the domain's template and the convention's it extends
    for entry in kept:  # cut short, or (-1) the right header and then garbage
        data = entry.read_bytes()
        entry.write_bytes(data[:keep] if keep >= 0 else data[:len(data) // 3] + b"\x00garbage")
    render._environment.cache_clear()
    assert _render(tmp_path) == first
    assert all(entry.read_bytes() for entry in kept)


def test_a_template_that_is_not_utf8(tmp_path: Path) -> None:
    template = _paper_in(tmp_path)
    template.write_bytes(template.read_bytes() + b"{# caf\xe9 #}")
    with pytest.raises(DomainError, match=r"problem\.pddl\.j2 \(or a template it extends\): "
                       r"byte \d+ is not UTF-8"):
        _render(tmp_path)
