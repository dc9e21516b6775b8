"""Domains: every shipped one loads; a broken one gets a clear DomainError."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

import hrcplan.domain as domain_module
from hrcplan.domain import Domain, load_domain
from hrcplan.errors import DomainError
from tests.conftest import DOMAINS, ROOT


@pytest.mark.parametrize("directory", DOMAINS, ids=lambda p: p.name)
def test_every_domain_follows_the_convention(directory: Path) -> None:
    domain = load_domain(directory)
    assert domain.actions and set(domain.cost_location) == set(domain.actions)
    for action in domain.actions.values():
        kind = action.parameters[0][1]  # the acting agent: agent, or a subtype (robot)
        while kind != "agent":
            kind = domain.types[kind]
        assert action.duration > 0
    assert domain.predicates[domain.roles.agent_at] == 2
    assert domain.roles.object_at is not None  # every shipped domain has objects
    assert domain.predicates[domain.roles.object_at] == 2


def test_paper_domain_semantics_come_from_the_file() -> None:
    domain = load_domain(ROOT / "domains" / "paper")
    grasp = domain.ground("grasp", ("human", "blue", "wp4"))
    assert grasp.duration == 10
    assert grasp.cond_pos["start"] == {("hand-free", "human"), ("at", "blue", "wp4")}
    assert grasp.cond_pos["over"] == {("at", "human", "wp4")}
    assert grasp.delete["start"] == {("hand-free", "human"), ("at", "blue", "wp4")}
    assert grasp.add["end"] == {("holding", "human", "blue")}
    assert domain.cost_location == {"move": 2, "grasp": 2, "place": 2}
    assert domain.ground("grasp", ("human", "blue", "wp4")) is grasp  # grounded once


def _broken(tmp_path: Path, file: str, old: str, new: str) -> Path:
    """A copy of the paper domain with ``old`` replaced by ``new`` (``|`` separates pairs)."""
    directory = tmp_path / "domain"
    shutil.copytree(ROOT / "domains" / "paper", directory)
    text = (directory / file).read_text()
    for before, after in zip(old.split("|"), new.split("|"), strict=True):
        assert before in text
        text = text.replace(before, after, 1)
    (directory / file).write_text(text)
    return directory


@pytest.mark.parametrize(("file", "old", "new", "message"), [
    ("domain.pddl", "(:durative-action move", "(:durative-action move (",
     r"domain\.pddl: line \d+, column \d+"),
    ("domain.pddl", "(base-cost)\n", "\n", r"function\(s\) base-cost not declared"),
    ("classical.pddl", ":parameters (?a - agent ?from ?to - location)",
     ":parameters (?a - agent ?to - location ?from - location ?x - location)",
     r"action move takes \(agent location location location\) but \(agent location "
     r"location\) in domain\.pddl"),
    # A twin that charges another location than the durative domain.
    ("classical.pddl", "(increase (total-cost) (cost-move ?a ?to))",
     "(increase (total-cost) (cost-move ?a ?from))",
     r"action move charges the capacity at \?from but domain\.pddl charges it at \?to"),
    # A cost term that names an item as the capacity's location.
    ("domain.pddl", "(capacity ?a ?l)))))))\n\n  (:durative-action place",
     "(capacity ?a ?b)))))))\n\n  (:durative-action place",
     r"action grasp's cost term .*: capacity is per location, but \?b is a box"),
    # A durative action with no cost term.
    ("domain.pddl", """                 (at end (holding ?a ?b))
                 (at end (increase (total-cost)
                   (+ (base-cost) (+ (+ (knowledge ?a) (motivation ?a)) (capacity ?a ?l)))))))""",
     """                 (at end (holding ?a ?b))))""",
     r"action grasp has 0 cost terms"),
    ("domain.pddl", "(+ (base-cost) (+ (+ (knowledge ?a) (motivation ?a)) (capacity ?a ?to)))",
     "(+ (base-cost) (+ (knowledge ?a) (capacity ?a ?to)))",
     r"action move's cost term .*: it does not use motivation"),
    ("domain.pddl", "robot human - agent|(:durative-action move\n    :parameters (?a",
     "robot human - agent\n          gripper|(:durative-action move\n    :parameters "
     "(?g - gripper ?a",
     r"action move: its first parameter is of type gripper; it must be the acting agent"),
    # A cost that falls as the agent's state worsens turns the model upside down.
    ("domain.pddl", "(+ (base-cost) (+ (+ (knowledge ?a) (motivation ?a)) (capacity ?a ?to)))",
     "(- (base-cost) (+ (+ (knowledge ?a) (motivation ?a)) (capacity ?a ?to)))",
     r"action move's cost term .*: it does not grow with the agent's knowledge"),
    ("domain.pddl", "(+ (base-cost) (+ (+ (knowledge ?a) (motivation ?a)) (capacity ?a ?to)))",
     "(+ (+ (knowledge ?a) (motivation ?a)) (capacity ?a ?to))",
     r"action move's cost term .*: it does not use base-cost"),
    ("domain.pddl", "(+ (base-cost) (+ (+ (knowledge ?a) (motivation ?a)) (capacity ?a ?to)))",
     "(+ (base-cost) (/ (+ (knowledge ?a) (motivation ?a)) (- (capacity ?a ?to) 5)))",
     r"action move's cost term .*divides by a state function"),
    ("domain.pddl", "location)\n  (:predicates", "place)\n  (:predicates",
     r"the location type 'location' \(capacity's argument\) is not declared in :types"),
    ("classical.pddl", "(increase (total-cost) (cost-move ?a ?to))",
     "(increase (total-cost) (cost-grasp ?a ?to))",
     r"action move must add \(cost-move \?agent \?location\)"),
    ("classical.pddl", "(:action place|(cost-place ?a ?l))", "(:action drop|(cost-drop ?a ?l))",
     "the twin must match"),
])
def test_broken_domain(tmp_path: Path, file: str, old: str, new: str, message: str) -> None:
    with pytest.raises(DomainError, match=message):
        load_domain(_broken(tmp_path, file, old, new))


def test_missing_file(tmp_path: Path) -> None:
    directory = _broken(tmp_path, "domain.pddl", "(define", "(define")
    (directory / "domain.pddl").unlink()
    with pytest.raises(DomainError, match=r"no domain\.pddl; a domain directory needs"):
        load_domain(directory)


def test_only_domain_pddl_the_twin_generated_the_convention_template(tmp_path: Path) -> None:
    directory = _broken(tmp_path, "domain.pddl", "(define", "(define")
    written = load_domain(directory)
    (directory / "classical.pddl").unlink()
    (directory / "problem.pddl.j2").unlink()
    generated = load_domain(directory)
    assert generated.generated_twin and not generated.own_template
    assert generated.template_name == "agent-state-problem.pddl.j2"
    assert generated.cost_location == written.cost_location
    assert generated.roles == written.roles
    assert "(:action move" in generated.text(True) and ":durative" not in generated.text(True)


@pytest.mark.parametrize(("roles", "message"), [
    ("roles: {holds: hands-empty}\n", r"roles\.holds: 'hands-empty' is not a predicate saying"),
    ("roles: {grip: carries}\n", r"roles\.grip: unknown role"),
    ("roles: {location: item}\n", r"roles\.location: 'item', but \(capacity \?a \?l\) takes"),
    ("", r"apron-on, hands-empty all fit; declare it in domain\.yaml"),
])
def test_roles_declared_or_a_clear_error(tmp_path: Path, roles: str, message: str) -> None:
    directory = tmp_path / "kitchen"
    shutil.copytree(ROOT / "domains" / "kitchen", directory)
    (directory / "domain.yaml").write_text(roles)
    with pytest.raises(DomainError, match=message):
        load_domain(directory)


# -- parsed once: per process by contents, across processes in the user cache --------


@pytest.fixture
def fresh(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """An empty user cache and an empty in-process cache; the cache's domains directory."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "user-cache"))
    monkeypatch.setattr(domain_module, "_LOADED", {})
    return tmp_path / "user-cache" / "hrcplan" / "domains"


def _reparsed(domain: Domain) -> Domain:
    roles = domain.directory / "domain.yaml"
    return domain_module._parse(domain.directory, domain.durative_text,
                                "" if domain.generated_twin else domain.classical_text,
                                roles.read_text(encoding="utf-8") if roles.is_file() else "",
                                domain.own_template)


@pytest.mark.parametrize("directory", DOMAINS, ids=lambda p: p.name)
def test_a_cached_domain_is_the_parsed_one(directory: Path, fresh: Path,
                                           monkeypatch: pytest.MonkeyPatch) -> None:
    parsed = load_domain(directory)
    assert [p.suffix for p in fresh.iterdir()] == [".json"]
    monkeypatch.setattr(domain_module, "_LOADED", {})
    with monkeypatch.context() as patched:
        patched.setattr(domain_module, "_parse", None)  # a parse now would fail
        cached = load_domain(directory)
        assert load_domain(directory) is cached
    assert cached == parsed == _reparsed(cached)


@pytest.mark.parametrize("damage", [
    "", "{", "[]", '{"key": "other"}', "\x00\xff", "{}", "truncate",
    '{"key": "KEY", "name": "x", "actions": [{"name": "move"}]}',
])
def test_a_damaged_cache_entry_is_a_miss_and_rewritten(damage: str, fresh: Path,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    directory = ROOT / "domains" / "paper"
    parsed = load_domain(directory)
    (entry,) = fresh.iterdir()
    whole = entry.read_text()
    entry.write_bytes((whole[: len(whole) // 2] if damage == "truncate"
                       else damage.replace("KEY", entry.stem)).encode("utf-8", "surrogateescape"))
    monkeypatch.setattr(domain_module, "_LOADED", {})
    assert load_domain(directory) == parsed
    assert entry.read_text() == whole


def test_an_edited_domain_is_parsed_anew(tmp_path: Path, fresh: Path) -> None:
    directory = _broken(tmp_path, "domain.pddl", "(define", "(define")
    assert load_domain(directory).actions["grasp"].duration == 10
    text = (directory / "domain.pddl").read_text()
    (directory / "domain.pddl").write_text(text.replace("(= ?duration 10)", "(= ?duration 12)"))
    assert load_domain(directory).actions["grasp"].duration == 12
    assert len(list(fresh.iterdir())) == 2


def test_an_unwritable_cache_costs_nothing_but_time(tmp_path: Path, fresh: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    blocker = tmp_path / "not-a-directory"
    blocker.write_text("")
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker))
    assert load_domain(ROOT / "domains" / "paper").actions["move"].duration == 50
    monkeypatch.setattr(domain_module, "_LOADED", {})
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/dir")  # ignored, as the XDG spec says
    assert load_domain(ROOT / "domains" / "paper").actions["move"].duration == 50
    assert not (tmp_path / "relative").exists() and not Path("relative").exists()


def test_a_broken_domain_is_never_cached(tmp_path: Path, fresh: Path) -> None:
    directory = _broken(tmp_path, "domain.pddl", "(base-cost)\n", "\n")
    for _ in range(2):
        with pytest.raises(DomainError, match=r"function\(s\) base-cost not declared"):
            load_domain(directory)
    assert not fresh.exists()


@pytest.mark.parametrize("file", ["domain.pddl", "classical.pddl"])
def test_a_domain_file_that_is_not_utf8(tmp_path: Path, file: str) -> None:
    directory = _broken(tmp_path, "domain.pddl", "(define", "(define")
    with (directory / file).open("ab") as f:
        f.write(b"; caf\xe9\n")
    with pytest.raises(DomainError, match=rf"{file}: byte \d+ is not UTF-8 text"):
        load_domain(directory)


def test_the_cache_key_changes_with_the_parsing_code(monkeypatch: pytest.MonkeyPatch) -> None:
    """A cached domain is one that today's code parsed: editing the cost terms' or the
    roles' module (not only domain.py) is a miss."""
    texts = ("(define (domain d))", "", "")
    first = domain_module._cache_path(*texts)
    real = Path.read_bytes

    def edited(path: Path) -> bytes:
        data = real(path)
        return data + b"\n# edited\n" if path.name == "twin.py" else data

    domain_module._code_digest.cache_clear()
    monkeypatch.setattr(Path, "read_bytes", edited)
    try:
        assert domain_module._cache_path(*texts) != first
    finally:
        monkeypatch.undo()
        domain_module._code_digest.cache_clear()
