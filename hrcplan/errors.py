"""One exception tree for everything hrcplan reports to a user.

Each error carries the exit code the command line ends with and, for planner
outcomes, the status that ``--json`` reports. Messages say what failed, where,
and what to try.
"""

from __future__ import annotations

import errno
import signal
from enum import Enum


class JsonStatus(str, Enum):
    """The ``status`` an error's JSON object reports (``--json``); a plan result's own
    status is hrcplan.pipeline.PlanStatus."""

    SOLVED = "solved"
    UNSOLVABLE = "unsolvable"
    TIMEOUT = "timeout"
    ERROR = "error"


class HrcplanError(Exception):
    """Root of hrcplan's errors."""

    exit_code = 1
    status = JsonStatus.ERROR


class InputError(HrcplanError):
    """A scenario, agent-state or timeline file is missing or wrong."""

    exit_code = 2


class DomainError(HrcplanError):
    """A domain directory or PDDL file cannot be used."""

    exit_code = 3


class PlannerNotFound(HrcplanError):
    """The planner (or validator) binary is not installed or not on PATH."""

    exit_code = 4


class PlannerTimeout(HrcplanError):
    """The planner did not finish within its time limit."""

    exit_code = 5
    status = JsonStatus.TIMEOUT


class PlannerCrashed(HrcplanError):
    """The planner exited abnormally without a plan."""

    exit_code = 6


class PlanParseError(HrcplanError):
    """The planner printed something that is not a plan in its format."""

    exit_code = 7


class Unsolvable(HrcplanError):
    """The planner found no plan (proved unsolvable or gave up)."""

    exit_code = 8
    status = JsonStatus.UNSOLVABLE


class InvalidPlan(HrcplanError):
    """VAL rejected the plan a planner returned."""

    exit_code = 9


class OutputError(HrcplanError):
    """An output file or directory cannot be written."""

    exit_code = 10


CLOSED = OSError(errno.EBADF, "closed")
"""The cause of a StdoutLost when the process started without a standard output."""


class StdoutLost(OutputError):
    """Standard output cannot take the answer (closed, or a full disk). A reader that
    left (a broken pipe: `| head`) is no one's error: nothing is said, and the exit code
    is a shell's for a program that SIGPIPE ended."""

    def __init__(self, cause: OSError) -> None:
        super().__init__(
            "standard output was closed when the command started, so the answer cannot be "
            "written; run the command with one" if cause is CLOSED else
            f"standard output: cannot write the answer ({cause.strerror}); write it to a "
            "file with room, or to a reader that reads it all")
        self.reader_left = cause.errno == errno.EPIPE
        if self.reader_left:
            self.exit_code = 128 + signal.SIGPIPE


class PlannerRejected(HrcplanError):
    """The planner refused its options or input files: a configuration error, not an
    outcome of the problem, so a sweep stops rather than count failed runs."""

    exit_code = 12


class ExecutorError(HrcplanError):
    """The machines or worker processes that should run a sweep cannot be reached, or died."""

    exit_code = 11


class WorldError(HrcplanError):
    """The world of ``hrcplan run`` cannot be started, or closed before the run ended."""

    exit_code = 13
