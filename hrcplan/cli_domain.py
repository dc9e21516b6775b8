"""The command line's domain commands: ``hrcplan check`` (a domain, and a scenario,
against the agent-state convention) and ``hrcplan import`` (a scenario from a PDDL
problem). hrcplan.cli registers them with ``register``."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Optional

import typer

from hrcplan.command_line import JsonOpt, console, print_json, reported


def check(
    domain: Annotated[Path, typer.Argument(help="The domain directory (holding domain.pddl).")],
    scenario: Annotated[Optional[Path], typer.Argument(  # noqa: UP045 (Typer reads Optional)
        help="A scenario to check against the domain.")] = None,
    json_output: JsonOpt = False,
) -> None:
    """Check a domain against the agent-state convention, listing every problem at once,
    the roles as inferred or declared and which agent types can perform which actions;
    with a scenario, its problems and the agents that can perform no action. Exit 3 for
    a domain problem, 2 for a scenario problem, 0 otherwise (warnings included)."""
    from hrcplan.check import check as check_domain

    with reported(json_output):
        report = check_domain(domain, scenario)
        if json_output:
            print_json(report.to_json())
        else:
            for line in report.lines():
                console().print(line, soft_wrap=True, markup=False)
    if report.exit_code:
        raise typer.Exit(report.exit_code)


def import_problem(
    problem: Annotated[Path, typer.Argument(help="The PDDL problem file.")],
    domain: Annotated[Path, typer.Option(
        "--domain", help="The directory of the problem's domain (with the convention's "
        "additions).")],
    out: Annotated[Optional[Path], typer.Option(  # noqa: UP045
        "-o", "--out", help="Write the scenario here (whole, or not at all); default: "
        "print it.")] = None,
) -> None:
    """A scenario from an existing PDDL problem: its objects by type through the domain's
    roles, the agents' start locations, other facts as init, the goal and the agent state.
    What a scenario cannot carry is reported on stderr, not dropped in silence."""
    from hrcplan.importer import import_problem as imported_from

    with reported():
        imported = imported_from(problem, domain, out)
        errors = console(stderr=True)
        for note in imported.notes:
            errors.print(f"note: {note}", soft_wrap=True, markup=False)
        if out is None:
            sys.stdout.write(imported.text)
        else:
            errors.print(f"scenario in {out}", soft_wrap=True, markup=False)


def register(app: typer.Typer) -> None:
    """Add the domain commands to hrcplan's command line."""
    app.command("check")(check)
    app.command("import")(import_problem)
