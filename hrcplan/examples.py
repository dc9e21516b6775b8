"""The examples hrcplan ships: scenarios, timelines, grids and domains, found by name.

They are the project's top-level ``problems/`` and ``domains/``, which the package holds
as ``hrcplan/problems`` and ``hrcplan/domains`` (links in a source checkout, folders in
the wheel), so a scenario's ``domain: ../domains/paper`` reads the same in both.
A command given ``paper`` where it takes a scenario file, with no file of that name
where it runs, uses the shipped ``problems/paper.yaml``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from enum import Enum
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hrcplan.errors import InputError

if TYPE_CHECKING:
    from rich.table import Table

SHIPPED = Path(__file__).resolve().parent
"""The folder that holds the shipped ``problems/`` and ``domains/``."""


class Kind(str, Enum):
    """What an example is, as the argument that takes it names it."""

    SCENARIO = "scenario"
    TIMELINE = "timeline"
    GRID = "grid"
    DOMAIN = "domain"


_FOLDERS = {Kind.SCENARIO: "problems", Kind.TIMELINE: "problems/timelines",
            Kind.GRID: "problems/grids", Kind.DOMAIN: "domains"}


@dataclass(frozen=True)
class Example:
    """One shipped example: its name, its kind, where it is and what it is."""

    name: str
    kind: Kind
    path: Path
    description: str


@cache
def examples(kind: Kind | None = None) -> tuple[Example, ...]:
    """The shipped examples (of one kind, or all), by kind then name; read once a
    process (they are the installed package's)."""
    found = []
    for each in Kind if kind is None else (kind,):
        folder = SHIPPED / _FOLDERS[each]
        if each is Kind.DOMAIN:
            paths = sorted(p for p in folder.iterdir() if (p / "domain.pddl").is_file())
            found += [Example(p.name, each, p.resolve(), _description(p / "domain.pddl", ";"))
                      for p in paths]
        else:
            paths = sorted(folder.glob("*.yaml"), key=lambda p: p.stem)
            found += [Example(p.stem, each, p.resolve(), _description(p, "#")) for p in paths]
    return tuple(found)


def shipped(given: Path, kind: Kind) -> Path | None:
    """The shipped example ``given`` names, by its name (``paper``) or by its path among
    the shipped files (``problems/paper.yaml``); None if it names none."""
    for example in examples(kind):
        if given in (Path(example.name), Path(_FOLDERS[kind], example.path.name)):
            return example.path
    return None


def names(kind: Kind) -> str:
    """The shipped names of a kind, for a message."""
    return ", ".join(e.name for e in examples(kind))


def locate(given: str | Path, kind: Kind) -> Path:
    """The file (or domain folder) a command is given: the path if it exists, otherwise
    the shipped example of that name; an InputError listing the names if neither."""
    given = Path(given)
    found = shipped(given, kind)
    if exists(given):
        if found is not None and given.is_dir():  # an output directory named like one
            raise InputError(f"{given}: is a directory here, not a {kind.value} file; for "
                             f"the shipped {kind.value} of that name give its path, {found}")
        return given
    if found is None:
        raise InputError(f"{given}: no such file; check the path, or name a shipped "
                         f"{kind.value}: {names(kind)} (hrcplan examples)")
    return found


def given_or_shipped(given: Path, kind: Kind) -> Path:
    """``given``, unless no such path exists and it names a shipped example: that one.
    (What does not exist either way is left for loading it to report.)"""
    return given if exists(given) else shipped(given, kind) or given


def exists(path: Path) -> bool:
    """Whether something is at ``path``. A path the system cannot look up (too long, say)
    counts: reading it then says what is wrong with it."""
    try:
        return path.exists()
    except OSError:
        return True


def examples_json(found: tuple[Example, ...]) -> dict[str, Any]:
    """The examples as ``hrcplan examples --json`` prints them."""
    return {"examples": [{"name": e.name, "kind": e.kind.value, "path": str(e.path),
                          "description": e.description} for e in found]}


def examples_table(found: tuple[Example, ...]) -> Table:
    """The examples as ``hrcplan examples`` shows them, with where they are."""
    from rich.markup import escape
    from rich.table import Table

    where = (SHIPPED / "problems").resolve().parent
    table = Table(title=f"Shipped in {escape(str(where))}: give a name where a file is "
                  "asked for", title_justify="left")
    for column in ("kind", "name", "description"):
        table.add_column(column, overflow="fold")
    for e in found:
        table.add_row(e.kind.value, escape(e.name), escape(e.description))
    return table


_SENTENCE_END = re.compile(r"[.:]$|\.(?=\s+[A-Z])")


def _description(path: Path, comment: str) -> str:
    """The first sentence of the comment a file starts with ("" if none): up to a full
    stop before a capital, or a line ending in a full stop or a colon."""
    words: list[str] = []
    for line in path.read_text(encoding="utf-8").splitlines():
        if not line.startswith(comment):
            break
        text = line.lstrip(comment).strip()
        if not text and words:  # the first paragraph had no full stop
            break
        end = _SENTENCE_END.search(text)
        if end is not None:
            words.append(text[:end.start()] + ("." if end.group() == "." else ""))
            break
        words.append(text)
    return " ".join(w for w in words if w)
