"""Which PDDL reader should give hrcplan the durative semantics? Speed and agreement.

hrcplan needs, from each ``domain.pddl`` (read as ``load_domain`` reads it: the
file's text as it is), every action's parameters, duration, and literals split
into at start / over all / at end (conditions) and at start / at end (effects);
the cost terms and numeric effects come from hrcplan.twin's reading of the same
text. The candidates, each turning the text into those action schemas:

  (a) pddlpy, driven through its ANTLR lexer, parser and listener (hrcplan's
      reader before hrcplan.durative);
  (b) hrcplan.durative, the project's s-expression reader;
  (c) unified-planning's PDDLReader, if it is installed.

Neither (a) nor (c) is a dependency of hrcplan: install them into the
environment to compare (``pip install pddlpy==1.2.2 unified-planning==1.3.0``);
a candidate that is not installed is left out.

Per domain, the candidates run interleaved (a b c a b c ...), ``--repeats`` times;
the table gives the median time with min-max and the ratio of the medians to
(a). One-off import times are measured in fresh interpreters. Then, for every
scenario in problems/, every action of its domain is grounded (``Domain.ground``)
with every type-correct argument tuple of the scenario's names, once with each
candidate's schemas, and the ground actions are compared with (b)'s. Last, the
whole parse of each domain on a cache miss (``hrcplan.domain._parse``: the
durative semantics, the cost terms, the twin, the roles).

    python bench/readers.py [--repeats 10]
"""

from __future__ import annotations

import argparse
import importlib
import itertools
import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

from hrcplan.domain import Domain, load_domain
from hrcplan.durative import ActionSchema, action_schemas, read_durative
from hrcplan.scenario import Scenario, load_scenario

ROOT = Path(__file__).resolve().parent.parent
Parts = dict[str, frozenset[tuple[str, ...]]]
Reader = Callable[[str, Path], dict[str, ActionSchema]]
POINTS = {"cond": ("start", "over", "end"), "effect": ("start", "end")}
IMPORTS = {"a": "import antlr4, pddlpy.pddl", "b": "import hrcplan.durative",
           "c": "import unified_planning.io"}


def _freeze(parts: Mapping[str, Any], points: tuple[str, ...]) -> Parts:
    return {when: frozenset(tuple(atom) for atom in parts.get(when, ())) for when in points}


def _schema(name: str, parameters: list[tuple[str, str]], duration: float,
            parts: Mapping[str, Mapping[str, Any]]) -> ActionSchema:
    return ActionSchema(name, tuple(parameters), duration,
                        _freeze(parts["cond_pos"], POINTS["cond"]),
                        _freeze(parts["cond_neg"], POINTS["cond"]),
                        _freeze(parts["add"], POINTS["effect"]),
                        _freeze(parts["delete"], POINTS["effect"]))


# -- (a) pddlpy through its ANTLR classes ---------------------------------------------


def read_pddlpy(text: str, path: Path) -> dict[str, ActionSchema]:
    antlr: Any = importlib.import_module("antlr4")
    lexer: Any = importlib.import_module("pddlpy.pddlLexer")
    parser_module: Any = importlib.import_module("pddlpy.pddlParser")
    listener: Any = importlib.import_module("pddlpy.pddl").DomainListener()
    parser = parser_module.pddlParser(antlr.CommonTokenStream(
        lexer.pddlLexer(antlr.InputStream(text))))
    antlr.ParseTreeWalker().walk(listener, parser.domain())
    schemas = {}
    for name, op in {**listener.operators, **listener.durative_operators}.items():
        if name in listener.operators:
            parts = {"cond_pos": {"start": op.precondition_pos},
                     "cond_neg": {"start": op.precondition_neg},
                     "add": {"end": op.effect_pos}, "delete": {"end": op.effect_neg}}
            duration = 0.0
        else:
            parts = {"cond_pos": op.condition_pos, "cond_neg": op.condition_neg,
                     "add": op.effect_pos, "delete": op.effect_neg}
            duration = float(op.duration)
        parts = {key: {when: [a.predicate for a in atoms] for when, atoms in value.items()}
                 for key, value in parts.items()}
        schemas[name] = _schema(name, list(op.variable_list.items()), duration, parts)
    return schemas


# -- (b) hrcplan's own reader ---------------------------------------------------------


def read_own(text: str, path: Path) -> dict[str, ActionSchema]:
    return action_schemas(read_durative(text, path), path)


# -- (c) unified-planning ---------------------------------------------------------------


def _up_atom(node: Any) -> tuple[str, ...]:
    args = [f"?{a.parameter().name}" if a.is_parameter_exp() else a.object().name
            for a in node.args]
    return (node.fluent().name, *args)


def _up_literals(node: Any) -> Iterator[tuple[bool, tuple[str, ...]]]:
    """The literals of a condition; numeric comparisons are left out, as hrcplan does."""
    if node.is_and():
        for arg in node.args:
            yield from _up_literals(arg)
    elif node.is_not() and node.arg(0).is_fluent_exp():
        yield False, _up_atom(node.arg(0))
    elif node.is_fluent_exp() and node.fluent().type.is_bool_type():
        yield True, _up_atom(node)


def read_up(text: str, path: Path) -> dict[str, ActionSchema]:
    shortcuts: Any = importlib.import_module("unified_planning.shortcuts")
    io: Any = importlib.import_module("unified_planning.io")
    environment = shortcuts.get_environment()
    environment.error_used_name = False
    problem = io.PDDLReader(environment=environment).parse_problem_string(text)
    schemas = {}
    for action in problem.actions:
        parts: dict[str, dict[str, list[tuple[str, ...]]]] = {
            key: {} for key in ("cond_pos", "cond_neg", "add", "delete")}
        for interval, conditions in action.conditions.items():
            when = ("over" if interval.lower != interval.upper
                    else "start" if interval.lower.is_from_start() else "end")
            for node in conditions:
                for positive, atom in _up_literals(node):
                    parts["cond_pos" if positive else "cond_neg"].setdefault(when, []).append(atom)
        for timing, effects in action.effects.items():
            when = "start" if timing.is_from_start() else "end"
            for effect in effects:
                if effect.is_assignment() and effect.fluent.fluent().type.is_bool_type():
                    key = "add" if effect.value.bool_constant_value() else "delete"
                    parts[key].setdefault(when, []).append(_up_atom(effect.fluent))
        parameters = [(f"?{p.name}", p.type.name) for p in action.parameters]
        duration = float(action.duration.lower.constant_value())
        schemas[action.name] = _schema(action.name, parameters, duration, parts)
    return schemas


CANDIDATES: dict[str, tuple[str, Reader, str]] = {
    "a": ("pddlpy (ANTLR)", read_pddlpy, "pddlpy"),
    "b": ("hrcplan.durative", read_own, "hrcplan.durative"),
    "c": ("unified-planning", read_up, "unified_planning"),
}


def available() -> dict[str, tuple[str, Reader, str]]:
    found = {}
    for key, (label, reader, module) in CANDIDATES.items():
        try:
            importlib.import_module(module)
        except ImportError:
            print(f"({key}) {label}: not installed, left out")
            continue
        found[key] = (label, reader, module)
    return found


def _spread(times: list[float]) -> str:
    return (f"{statistics.median(times) * 1000:8.2f} ms "
            f"({min(times) * 1000:.2f}-{max(times) * 1000:.2f})")


def _table(title: str, rows: dict[str, dict[str, list[float]]]) -> None:
    """Per row, each candidate's median (min-max) and its ratio to (a)'s median."""
    print(f"\n{title}")
    for row, times in rows.items():
        base = statistics.median(times["a"]) if "a" in times else None
        cells = [f"({key}) {_spread(ts)}" + (f" x{statistics.median(ts) / base:.3f}"
                                             if base else "")
                 for key, ts in times.items()]
        print(f"  {row:16} " + "   ".join(cells))


def time_readers(candidates: Mapping[str, tuple[str, Reader, str]], repeats: int) -> None:
    rows: dict[str, dict[str, list[float]]] = {}
    for directory in sorted((ROOT / "domains").iterdir()):
        path = directory / "domain.pddl"
        text = path.read_text(encoding="utf-8")
        times: dict[str, list[float]] = {key: [] for key in candidates}
        for _, (_, reader, _) in candidates.items():
            reader(text, path)  # the imports and any first-call set-up are not timed
        for _ in range(repeats):
            for key, (_, reader, _) in candidates.items():
                began = time.perf_counter()
                reader(text, path)
                times[key].append(time.perf_counter() - began)
        rows[directory.name] = times
    _table(f"durative semantics from the text, {repeats} repeats interleaved: median "
           "(min-max), ratio to (a)", rows)


def time_imports(candidates: Mapping[str, tuple[str, Reader, str]], repeats: int) -> None:
    """The import of each reader, once per fresh interpreter (a cache miss pays it)."""
    script = "import time\nbegan = time.perf_counter()\n{}\nprint(time.perf_counter() - began)"
    times: dict[str, list[float]] = {key: [] for key in candidates}
    for _ in range(repeats):
        for key in candidates:
            done = subprocess.run([sys.executable, "-c", script.format(IMPORTS[key])],
                                  capture_output=True, text=True, check=True)
            times[key].append(float(done.stdout))
    _table(f"import in a fresh interpreter, {repeats} repeats interleaved", {"import": times})


def _names_of(scenario: Scenario, domain: Domain) -> dict[str, str]:
    kinds = {a.name: a.kind.value for a in scenario.agents}
    kinds |= {loc: domain.roles.location for loc in scenario.locations}
    return kinds | {o.name: o.type for o in scenario.objects}


def _is_a(types: Mapping[str, str], kind: str, ancestor: str) -> bool:
    while kind != ancestor and kind in types:
        kind = types[kind]
    return kind == ancestor or ancestor == "object"


def _fields(ground: object) -> tuple[object, ...]:
    """A ground action's contents: the readers' classes may differ, their values not."""
    return tuple(getattr(ground, f.name) for f in fields(ground))  # type: ignore[arg-type]


def compare_groundings(candidates: Mapping[str, tuple[str, Reader, str]]) -> bool:
    """Every type-correct grounding of every action of every shipped scenario, by each
    candidate's schemas through Domain.ground, against (b)'s."""
    print("\nground actions (Domain.ground) of every scenario in problems/, against (b):")
    same = True
    for scenario_path in sorted((ROOT / "problems").glob("*.yaml")):
        scenario = load_scenario(scenario_path)
        domain = load_domain(scenario.domain_dir)
        kinds = _names_of(scenario, domain)
        path = domain.directory / "domain.pddl"
        readers = {key: replace(domain, actions=reader(domain.durative_text, path))
                   for key, (_, reader, _) in candidates.items()}
        counts = dict.fromkeys(readers, 0)
        for name, schema in readers["b"].actions.items():
            choices = [[n for n, k in kinds.items() if _is_a(domain.types, k, kind)]
                       for _, kind in schema.parameters]
            for args in itertools.product(*choices):
                truth = _fields(readers["b"].ground(name, args))
                for key, other in readers.items():
                    counts[key] += _fields(other.ground(name, args)) == truth
        total = counts["b"]
        line = ", ".join(f"({k}) {n}/{total}" for k, n in counts.items())
        print(f"  {scenario_path.name:20} {line} identical")
        same &= all(n == total for n in counts.values())
    return same


def time_whole_parse(repeats: int) -> None:
    """hrcplan.domain._parse, what a cache miss of load_domain runs."""
    domain_module: Any = importlib.import_module("hrcplan.domain")
    rows = {}
    for directory in sorted((ROOT / "domains").iterdir()):
        texts = [domain_module._read(directory / name) for name in
                 (domain_module.DOMAIN_FILE, domain_module.CLASSICAL_FILE, "domain.yaml")]
        own = (directory / domain_module.TEMPLATE_FILE).is_file()
        domain_module._parse(directory.resolve(), *texts, own)
        times = []
        for _ in range(repeats):
            began = time.perf_counter()
            domain_module._parse(directory.resolve(), *texts, own)
            times.append(time.perf_counter() - began)
        rows[directory.name] = {"now": times}
    print(f"\nthe whole parse of a domain (hrcplan.domain._parse), {repeats} repeats")
    for row, times_of in rows.items():
        print(f"  {row:16} {_spread(times_of['now'])}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=10)
    args = parser.parse_args()
    candidates = available()
    for key, (label, _, _) in candidates.items():
        print(f"({key}) {label}")
    time_readers(candidates, args.repeats)
    time_imports(candidates, args.repeats)
    print("\nall identical" if compare_groundings(candidates) else "\nDIFFERENCES")
    time_whole_parse(args.repeats)


if __name__ == "__main__":
    main()
