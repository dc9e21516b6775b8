"""A plan cache on disk: identical planning problems are solved once.

The key is a hash of the planner's whole command line (binary, options, seed,
with placeholder file names) and its time limit, the domain text it reads and
the problem texts, so any change to any of them is a miss. Entries are written
whole (a temporary file renamed into place), so processes that share the
directory never read half an entry; two that solve the same problem at once
both write the same entry. Planners run with fixed seeds and one thread, so
a hit gives exactly what a new run would, but for the planner time, which is
the first run's.

The key and each entry's hash are keyed (HMAC-SHA256) with a secret of the
user's, made once and kept outside any cache directory, readable by the user
alone (``plan-cache.key`` in the user cache directory, hrcplan.files): someone
else who can write a shared cache can put files in it, but no entry that a
process of this user takes for a plan, so results never change behind its back.
On reading, an entry whose key is not the one asked for (a file copied or
swapped), whose hash does not match (edited, damaged, or written with another
secret) or that does not read as a plan is a miss, never a result. Users who
mean to share their plans share the key file (copied, private).

A process about to solve a problem holds that key's lock (one of 256 lock
files, an advisory lock the system releases when the process ends, however it
ends), so a second process that meets the same problem at the same time waits
and reads the first one's entry rather than run the planner again. A thread
that holds a lock file already (a cached stage around another) does not wait
for itself.
"""

from __future__ import annotations

import contextlib
import fcntl
import hmac
import json
import os
import secrets
import stat
import tempfile
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

from hrcplan.errors import OutputError
from hrcplan.files import make_dir, user_cache_dir, write_whole
from hrcplan.memo import Recent
from hrcplan.plan import Plan, PlanAction

FORMAT = 4
KEY_FILE = "plan-cache.key"
KEY_BYTES = 32
KEYS_KEPT = 1024
"""Keys computed lately, kept per cache (see PlanCache.key)."""
_HELD = threading.local()
"""The lock files this thread holds."""


@dataclass(frozen=True)
class Entry:
    """What the cache keeps of a solved request: the plan, VAL's value of it, who found
    it, and the planner time it took the first time."""

    planner: str
    plan: Plan
    value: float
    planner_time_s: float
    stopped_at_limit: bool

    def to_json(self) -> dict[str, object]:
        return {"planner": self.planner, "plan": _plan_json(self.plan), "value": self.value,
                "planner_time_s": self.planner_time_s,
                "stopped_at_limit": self.stopped_at_limit}

    @classmethod
    def from_json(cls, data: object) -> Entry:
        """The entry ``data`` records; KeyError, TypeError or ValueError if it is not one."""
        if not isinstance(data, dict):
            raise TypeError("an entry is an object")
        return cls(str(data["planner"]), _plan_of(data["plan"]), float(data["value"]),
                   float(data["planner_time_s"]), bool(data["stopped_at_limit"]))


class PlanCache:
    """The plan cache in ``directory``, keyed with the user's secret (see the module)."""

    def __init__(self, directory: Path) -> None:
        self.directory = directory
        self._secret = secret()
        self._keys: Recent[tuple[object, ...], str] = Recent(KEYS_KEPT)

    def key(self, *parts: object) -> str:
        """The keyed hash of ``parts``, each one's length before it, so that no two lists
        of parts hash alike but by a collision. The last KEYS_KEPT are kept: a sweep's
        runs ask for the same few problems again and again, their texts the same
        objects (hrcplan.render keeps them), whose hashes Python keeps."""
        try:
            known = self._keys.get(parts)
        except TypeError:  # a part Python cannot hash: computed, not kept
            return self._hashed(parts)
        if known is None:
            known = self._hashed(parts)
            self._keys.put(parts, known)
        return known

    def _hashed(self, parts: tuple[object, ...]) -> str:
        digest = hmac.new(self._secret, f"hrcplan plan cache {FORMAT}".encode(), "sha256")
        for part in parts:
            data = str(part).encode("utf-8")
            digest.update(len(data).to_bytes(8, "big"))
            digest.update(data)
        return digest.hexdigest()

    def _digest(self, key: str, data: object) -> str:
        text = json.dumps([key, data], sort_keys=True).encode("utf-8")
        return hmac.new(self._secret, text, "sha256").hexdigest()

    def _path(self, key: str) -> Path:
        return self.directory / key[:2] / f"{key}.json"

    def get(self, key: str) -> Entry | None:
        """The entry stored under ``key``, or None if there is none or it is not sound."""
        try:
            stored = json.loads(self._path(key).read_bytes().decode("utf-8"))
            data = stored["data"]
            if stored["key"] != key or not isinstance(stored["hash"], str) or \
                    not hmac.compare_digest(stored["hash"], self._digest(key, data)):
                return None
            return Entry.from_json(data)
        except (OSError, ValueError, KeyError, TypeError, IndexError, RecursionError):
            return None  # json.JSONDecodeError and UnicodeDecodeError are ValueErrors

    @contextlib.contextmanager
    def solving(self, key: str, wait_s: float) -> Iterator[None]:
        """Held while the problem of ``key`` is solved and its entry written; another
        process's hold is waited for at most ``wait_s`` (the solve's own time limit:
        a holder that fails, or is stopped, leaves no entry to wait for). A cache where
        locks cannot be taken (unwritable, or a file system without them) is used
        unlocked: two processes may then both solve a problem, as before."""
        path = self.directory / "locks" / f"{key[:2]}.lock"
        held: set[Path] = _HELD.__dict__.setdefault("paths", set())
        if path in held:  # this thread's own: an outer stage holds it (256 lock files)
            yield
            return
        try:
            make_dir(path.parent)
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o666)  # not a link
        except (OSError, OutputError):
            fd = None
        try:
            if fd is not None:
                _lock(fd, time.monotonic() + wait_s)
                held.add(path)
            yield
        finally:
            held.discard(path)
            if fd is not None:
                os.close(fd)  # releases the lock

    def put(self, key: str, entry: Entry) -> None:
        """Store an entry; if it cannot be written (a damaged or full cache), the plan
        simply is not cached: the results are the same without it."""
        data = entry.to_json()
        stored = {"key": key, "hash": self._digest(key, data), "data": data}
        with contextlib.suppress(OutputError):
            write_whole(self._path(key), json.dumps(stored, sort_keys=True))


def _lock(fd: int, until: float) -> None:
    """Take the lock on ``fd``, or give up at ``until`` (or if it cannot be had at all)."""
    delay = 0.0005
    while True:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return
        except BlockingIOError:
            if time.monotonic() >= until:
                return
        except OSError:
            return
        time.sleep(delay)
        delay = min(2 * delay, 0.002)


def secret() -> bytes:
    """The user's plan cache key, made on first use (an OutputError if it cannot be had,
    or if others could read or write it)."""
    root = user_cache_dir()
    if root is None:
        raise OutputError("the plan cache keeps its key in the user cache directory, but "
                          "XDG_CACHE_HOME is not an absolute path; set it to one, or plan "
                          "without the cache (--no-cache)")
    return _secret(root / KEY_FILE)


@cache
def _secret(path: Path) -> bytes:
    try:
        if not path.exists():
            _make_secret(path)
        # Not blocking: a pipe put there would make the open wait for a writer for ever.
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK)
        try:
            status, data = os.fstat(fd), os.read(fd, KEY_BYTES + 1)
        finally:
            os.close(fd)
    except OSError as e:
        raise OutputError(f"{path}: cannot read or make the plan cache's key: {e.strerror}; "
                          "check the directory, or plan without the cache (--no-cache)"
                          ) from None
    if not stat.S_ISREG(status.st_mode):
        raise OutputError(f"{path}: the plan cache's key is not a file; remove it, hrcplan "
                          "makes a new one")
    if status.st_uid != os.getuid() or status.st_mode & 0o077:
        raise OutputError(f"{path}: the plan cache's key is not yours alone (others may "
                          "read or write it), so entries keyed with it prove nothing; "
                          "remove it (hrcplan makes a new one) or make it private "
                          "(chmod 600)")
    if len(data) != KEY_BYTES:
        raise OutputError(f"{path}: the plan cache's key is damaged (not {KEY_BYTES} bytes); "
                          "remove it, hrcplan makes a new one")
    return data


def _make_secret(path: Path) -> None:
    """A new key, written whole and private, then linked into place: processes that make
    one at once all end up reading the one that got there first."""
    make_dir(path.parent)
    fd, partial = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")  # mode 0600
    try:
        os.write(fd, secrets.token_bytes(KEY_BYTES))
        os.close(fd)
        with contextlib.suppress(FileExistsError):
            os.link(partial, path)
    finally:
        os.unlink(partial)


def _plan_json(plan: Plan) -> dict[str, object]:
    return {"actions": [[a.start, a.duration, a.name, list(a.args)] for a in plan.actions],
            "planner_cost": plan.planner_cost,
            "sequence": [[name, list(args)] for name, args in plan.sequence]}


def _plan_of(data: Any) -> Plan:
    """The plan ``data`` (JSON, as read) records; KeyError, TypeError or ValueError if
    it is not one."""
    return Plan(tuple(PlanAction(s, d, n, tuple(a)) for s, d, n, a in data["actions"]),
                data["planner_cost"],
                tuple((name, tuple(args)) for name, args in data["sequence"]))
