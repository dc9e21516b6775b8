"""A sweep's results directory: runs.jsonl (a row a finished run), sweep.json (the
sweep's settings), the lock that keeps one sweep at a time in it, and resuming."""

from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import io
import json
import os
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path

from hrcplan.errors import InputError, OutputError
from hrcplan.files import make_dir, write_whole
from hrcplan.scenario import load_scenario
from hrcplan.sweep.row import Row
from hrcplan.sweep.specs import RunSpec

RUNS_FILE = "runs.jsonl"
SWEEP_FILE = "sweep.json"
LOCK_FILE = ".lock"
EXTENSIBLE = ("runs", "costs")
"""Settings a resumed sweep may change: more runs or more points add runs."""
Config = Mapping[str, object]
"""A sweep's settings, as sweep.json holds them."""


def spec_hashes(specs: Sequence[RunSpec]) -> dict[str, str]:
    """Per key, what its run is made of, input files' contents included: a resumed
    sweep reruns a key whose spec or inputs changed. Each set of input files
    (scenario, timeline, the scenario's domain) is read once."""
    inputs: dict[tuple[str, str | None], bytes] = {}
    hashes = {}
    for spec in specs:
        files = (spec.scenario, spec.timeline)
        if files not in inputs:
            domain = spec.inputs.scenario.domain_dir if spec.inputs else \
                load_scenario(Path(spec.scenario)).domain_dir
            inputs[files] = _input_digest(*files, domain)
        digest = hashlib.sha256(repr(spec).encode("utf-8") + inputs[files])
        hashes[spec.key] = digest.hexdigest()[:16]
    return hashes


def _input_digest(scenario: str, timeline: str | None, domain: Path) -> bytes:
    paths = [Path(scenario), *([Path(timeline)] if timeline else []),
             *sorted(p for p in domain.iterdir() if p.is_file())]
    return hashlib.sha256(b"".join(p.read_bytes() for p in paths)).digest()


@contextlib.contextmanager
def results_lock(out: Path) -> Iterator[None]:
    """Hold ``out`` for one sweep: a second sweep on the same directory is refused, so
    that two never append to one runs.jsonl (an advisory lock, released on exit)."""
    make_dir(out)
    try:
        lock = (out / LOCK_FILE).open("a")
    except OSError as e:
        raise OutputError(f"{out / LOCK_FILE}: cannot write: {e.strerror}; choose another "
                          "--out") from None
    with lock:
        try:
            fcntl.flock(lock.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise OutputError(f"{out}: another sweep is writing its results here; wait for it "
                              "to end, or choose another --out") from None
        except OSError:
            pass  # a file system without locks: go on unprotected, as before
        yield


def open_results(out: Path, config: Config, resume: bool) -> dict[str, Row]:
    """Make ``out`` ready for a sweep; return the rows an earlier run of it finished.

    ``config`` describes the sweep: a resumed sweep must have the same, and a
    directory that holds results is only reused with ``resume``.
    """
    make_dir(out)
    runs_path, config_path = out / RUNS_FILE, out / SWEEP_FILE
    if not runs_path.exists() or not _read(runs_path).strip():
        # Nothing finished here (a sweep that never ran a run): start afresh.
        write_whole(config_path, json.dumps(config, indent=2, sort_keys=True) + "\n")
        return {}
    if not resume:
        raise InputError(f"{out}: holds results of an earlier sweep; add --resume to "
                         "complete it, or choose another --out (or delete this directory)")
    _check_config(config_path, config)
    write_whole(config_path, json.dumps(config, indent=2, sort_keys=True) + "\n")
    return _read_rows(runs_path)


def append(sink: io.FileIO, path: Path, row: Row, sync: bool) -> None:
    """Append ``row`` to runs.jsonl open as ``sink`` (at ``path``)."""
    _append(sink, path, (json.dumps(row.to_json()) + "\n").encode("utf-8"), sync)


def _append(sink: io.FileIO, path: Path, line: bytes, sync: bool) -> None:
    """Append a whole line (and with ``sync`` force the file to disk); if that fails,
    leave no part of it. An unbuffered write survives a crash of this process; syncing
    every row took longer than running it when its plans came from the cache."""
    size = os.fstat(sink.fileno()).st_size
    try:
        view = memoryview(line)
        while view:
            view = view[sink.write(view) or 0:]
        if sync:
            os.fsync(sink.fileno())
    except OSError as e:
        with contextlib.suppress(OSError):
            os.ftruncate(sink.fileno(), size)
        full = " (the disk is full)" if e.errno == errno.ENOSPC else ""
        raise OutputError(f"{path}: cannot write{full}: {e.strerror}; the runs written so far "
                          "are kept: make room and run the same command with --resume"
                          ) from None


def _read(path: Path) -> str:
    """A results file as text; bytes that are not UTF-8 make an error naming the file."""
    if not path.is_file():  # a device such as /dev/zero would never end
        raise InputError(f"{path}: not a regular file; choose another --out")
    try:
        return path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as e:
        raise InputError(f"{path}: byte {e.start + 1} is not UTF-8; the file was damaged or "
                         "edited; choose another --out (or delete this directory)") from None
    except OSError as e:
        raise InputError(f"{path}: cannot read: {e.strerror}") from None


def _check_config(path: Path, config: Config) -> None:
    try:
        earlier = json.loads(path.read_bytes().decode("utf-8"))
        if not isinstance(earlier, dict):
            raise ValueError
    except (OSError, ValueError):
        raise InputError(f"{path}: missing or unreadable; cannot tell which sweep these "
                         "results belong to; choose another --out") from None
    now = json.loads(json.dumps(config))
    changed = sorted(k for k in set(earlier) | set(now)
                     if k not in EXTENSIBLE and earlier.get(k) != now.get(k))
    if changed:
        raise InputError(f"{path}: these results come from a sweep with other settings "
                         f"({', '.join(changed)}); use the same settings, or another --out "
                         "(or delete that directory)")


def _read_rows(path: Path) -> dict[str, Row]:
    """The rows already written; a last line cut off by a crash is dropped."""
    rows: dict[str, Row] = {}
    if not path.exists():
        return rows
    lines = _read(path).splitlines(keepends=True)
    kept = []
    for number, line in enumerate(lines, 1):
        try:
            row = Row.from_json(json.loads(line))
        except ValueError:  # json.JSONDecodeError is one
            if number == len(lines):
                break
            raise InputError(f"{path}: line {number} is not a result row; the file was "
                             "edited or damaged; remove that line or choose another --out"
                             ) from None
        rows[row.key] = row
        kept.append(line if line.endswith("\n") else line + "\n")
    write_whole(path, "".join(kept))
    return rows
