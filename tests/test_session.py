"""Sessions that cannot be lost: ``hrcplan serve --out``'s numbered folders, the journal
written as the run happens, run.json rebuilt from it after the server was killed."""

from __future__ import annotations

import errno
import json
import os
import shutil
import signal
import time
from pathlib import Path
from typing import Any

import pytest
from websockets.sync.client import connect

from hrcplan.session import JOURNAL, Journal, SessionError, rebuild
from tests.test_serve import START, complete, receive, served


def _journal(folder: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in (folder / JOURNAL).read_text("utf-8").splitlines()]


def test_a_killed_server_loses_nothing(tmp_path: Path) -> None:
    out = tmp_path / "study"
    with served("--time-scale", "20", "--out", out, "--participant", "P07",
                "--condition", "model") as server, connect(server.ws) as ws:
        ws.send(START)
        seen = receive(ws, "dispatch", accept=lambda m: m["agent"] == "human")
        grasp = seen[-1]
        ws.send(json.dumps({"type": "pause"}))
        paused = receive(ws, "pause")[-1]["time"]
        time.sleep(0.3)
        info = server.get("/api/console")
        assert info["paused"] is True and info["now"] == paused, "a pause stops the clock"
        assert info["session"]["participant"] == "P07"
        ws.send(json.dumps({"type": "pause"}))
        assert "is paused" in receive(ws, "error")[-1]["error"]
        ws.send(json.dumps({"type": "resume"}))
        assert receive(ws, "resume")[-1]["time"] == paused
        ws.send(json.dumps({"type": "state", "agent": "human", "capacity": {"wp5": 10}}))
        ws.send(json.dumps({"type": "done", "id": grasp["id"], "outcome": "succeeded"}))
        seen += receive(ws, "plan", timeout=20, accept=lambda m: m["index"] == 1)
        receive(ws, "dispatch", accept=lambda m: m["agent"] == "human")
        server.process.kill()  # SIGKILL: no clean shutdown, no run.json
        server.process.wait(10)
        folder = out / "session-001"
        assert not (folder / "run.json").exists()
        lines = _journal(folder)
        assert lines[0]["type"] == "session" and lines[0]["condition"] == "model"
        kinds = [line["message"]["type"] for line in lines[1:]]
        assert kinds[0] == "start" and {"pause", "resume", "state", "done", "plan"} <= set(kinds)
        assert [line["source"] for line in lines if line.get("message", {}).get("type") ==
                "state"] == ["connection 1"]
        server.process.send_signal = lambda sig: None  # type: ignore[method-assign]
        server.process.returncode = 130  # for served's check: it was killed on purpose

    # The next server on the same --out rebuilds run.json and opens session-002 beside it.
    with served("--out", out) as again:
        assert again.get("/api/console")["session"]["folder"] == "session-002"
    assert "session-001" in again.stderr and "rebuilt" in again.stderr
    assert "no run was started" in again.stderr and not (out / "session-002").exists()
    run = json.loads((folder / "run.json").read_text("utf-8"))
    assert run["session"]["rebuilt"] is True and run["session"]["participant"] == "P07"
    assert run["session"]["started"] is not None and run["session"]["time_scale"] == 20
    assert "server stopped before the run ended" in run["ended"] and run["success"] is False
    plans = [m for m in seen if m["type"] == "plan"]
    assert [(p["index"], p["reason"], p["time"]) for p in run["plans"]] == \
        [(p["index"], p["reason"], p["time"]) for p in plans]
    assert run["state_changes"][0]["event"] == "human: capacity at wp5 = 10"
    done = next(a for a in run["actions"] if a["agent"] == "human")
    assert (done["name"], done["outcome"]) == ("grasp", "succeeded")


def test_a_finished_session_rebuilds_to_the_same_run_json(tmp_path: Path) -> None:
    """The journal of a whole run, replayed, gives its run.json again, exactly; SIGHUP (a
    closed terminal) ends the server as SIGTERM does, with the run kept."""
    out = tmp_path / "out"
    with served("--robot", "bridge", "--time-scale", "200", "--out", out,
                ending=signal.SIGHUP, code=128 + signal.SIGHUP) as server, \
            connect(server.ws) as bridge:
        bridge.send(START)
        seen = complete(bridge, {"robot", "human"})
        assert seen[-1]["success"] is True
    folder = out / "session-001"
    kept = json.loads((folder / "run.json").read_text("utf-8"))
    assert kept["session"]["rebuilt"] is False
    sent = [m for m in seen if m["type"] in ("plan", "dispatch", "done", "end")]
    journaled = [line["message"] for line in _journal(folder)[1:]
                 if line["message"]["type"] in ("plan", "dispatch", "done", "end")]
    assert journaled == sent, "every tab's messages are the journal's"
    copy = tmp_path / "copy"
    shutil.copytree(folder, copy)
    (copy / "run.json").unlink()
    rebuild(copy)
    again = json.loads((copy / "run.json").read_text("utf-8"))
    assert again["session"].pop("rebuilt") is True
    kept["session"].pop("rebuilt")
    assert again == kept

    # A journal cut short by a kill as it wrote its last line (the end): that line is left
    # out, and the replayed controller, on the last done, reaches the goal as it did.
    text = (folder / JOURNAL).read_text("utf-8")
    assert json.loads(text.splitlines()[-1])["message"]["type"] == "end"
    cut = text[:text.rindex('{"wall"')] + '{"wall": 1, "sou'
    (copy / JOURNAL).write_text(cut, "utf-8")
    rebuild(copy)
    again = json.loads((copy / "run.json").read_text("utf-8"))
    assert again["session"].pop("rebuilt") is True
    assert again == kept
    # A journal whose controller now says otherwise is refused, saying where.
    header, *rest = text.splitlines()
    lines = [json.loads(line) for line in rest]
    plan = next(line for line in lines if line["message"]["type"] == "plan")
    plan["message"]["time"] = 12345.0
    (copy / JOURNAL).write_text("\n".join([header, *map(json.dumps, lines)]) + "\n", "utf-8")
    with pytest.raises(SessionError, match=r"line \d+: the replayed controller says"):
        rebuild(copy)


def test_a_journal_that_cannot_be_written_does_not_end_the_run(tmp_path: Path) -> None:
    """The folder removed mid-run: every tab and stderr are told once, the run goes on, and
    at its end the journal, run.json and log.csv are written again, whole."""
    out = tmp_path / "out"
    folder = out / "session-001"
    with served("--time-scale", "20", "--out", out) as server, connect(server.ws) as ws:
        ws.send(START)
        receive(ws, "dispatch", accept=lambda m: m["agent"] == "human")
        shutil.rmtree(folder)
        ws.send(json.dumps({"type": "note", "text": "after the folder went"}))
        notice = receive(ws, "notice")[-1]
        assert "cannot write the session's journal" in notice["text"]
        ws.send(json.dumps({"type": "state", "agent": "human", "motivation": 3}))
        receive(ws, "state")
        ws.send(json.dumps({"type": "stop", "why": "enough"}))
        receive(ws, "end")
        with connect(server.ws) as late:  # a tab that comes later is told too
            assert [m for m in receive(late, "end") if m["type"] == "notice"]
    assert server.stderr.count("cannot write the session's journal") == 1, server.stderr
    run = json.loads((folder / "run.json").read_text("utf-8"))
    assert "enough" in run["ended"]
    kinds = [line["message"]["type"] for line in _journal(folder)[1:]]
    assert kinds[0] == "start" and {"note", "state", "stop", "end"} <= set(kinds)
    assert "after the folder went" in (folder / "log.csv").read_text("utf-8")


def test_a_full_disk_is_said_once(tmp_path: Path) -> None:
    """A stand-in file that fails as a full disk does (no real one on demand)."""
    journal = Journal(tmp_path / JOURNAL)
    told: list[str] = []
    journal.broken = told.append

    real = journal.file
    assert real is not None
    descriptor = real.fileno()

    class Full:
        def fileno(self) -> int:
            return descriptor

        def write(self, text: str) -> int:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

        def close(self) -> None:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    journal.file = Full()  # type: ignore[assignment]
    journal.write({"n": 1})
    journal.write({"n": 2})
    assert len(told) == 1 and "No space left on device" in told[0]
    assert journal.failure == told[0] and journal.file is None
    real.close()
