"""A robot bridge for ``hrcplan run``: the pattern a ROS 2 node would follow.

    hrcplan run problems/paper.yaml --clock wall --world "python examples/bridge_world.py"

``hrcplan run`` writes its messages, one JSON object per line, on this
script's stdin and reads this script's stdout. This bridge:

- on ``dispatch`` of a robot action, starts it -- here it only waits for the
  action's duration -- and reports ``done`` when it ends;
- on ``dispatch`` of a human action, asks the person at the terminal, once the
  action's time is up, whether the human did it (``--yes``: yes, without asking);
  an answer that comes after the controller's overdue margin counts as a failure;
- on ``cancel``, forgets those actions; on ``end``, exits.

On the wall clock the controller stamps each message with its own clock, so
the bridge sends no times. A ROS 2 node would send each robot action to its
action server and report the result, and could report an agent's sensed state
(``{"type": "state", "agent": "human", "motivation": 8}``) or an observed change
of the world (``{"type": "facts", ...}``) at any time. Use the same
``--time-scale`` as ``hrcplan run``.
"""

from __future__ import annotations

import argparse
import json
import queue
import sys
import threading
import time
from typing import Any, TextIO


def _read(source: TextIO, lines: queue.Queue[str | None]) -> None:
    for line in source:
        lines.put(line)
    lines.put(None)  # the controller closed its end


def _ask(tty: TextIO | None, action: dict[str, Any]) -> bool:
    if tty is None:
        return True
    call = f"({' '.join([action['name'], *action['args']])})"
    tty.write(f"did the human do {call}? [Y/n] ")
    tty.flush()
    return not tty.readline().strip().lower().startswith("n")


def main() -> None:
    parser = argparse.ArgumentParser(description="A robot bridge for hrcplan run.")
    parser.add_argument("--time-scale", type=float, default=1.0,
                        help="time units per second, as given to hrcplan run")
    parser.add_argument("--yes", action="store_true",
                        help="every human action succeeds; ask no one")
    parser.add_argument("--human", action="append", default=None,
                        help="a human agent's name (default: human); repeat for several")
    args = parser.parse_args()
    if args.yes:
        bridge(args.time_scale, set(args.human or ["human"]), None)
        return
    with open("/dev/tty", "r+") as tty:  # stdin is the controller's
        bridge(args.time_scale, set(args.human or ["human"]), tty)


def bridge(time_scale: float, humans: set[str], tty: TextIO | None) -> None:
    """Carry out the controller's dispatches until its end."""
    lines: queue.Queue[str | None] = queue.Queue()
    threading.Thread(target=_read, args=(sys.stdin, lines), daemon=True).start()
    due: dict[str, tuple[float, dict[str, Any]]] = {}  # action id -> (when it ends, action)
    while True:
        wait = min((when for when, _ in due.values()), default=None)
        try:
            line = lines.get(timeout=None if wait is None else max(wait - time.monotonic(), 0))
        except queue.Empty:
            line = ""
        if line is None:
            return
        message = json.loads(line) if line.strip() else {}
        kind = message.get("type")
        if kind == "dispatch":
            ends = time.monotonic() + message["duration"] / time_scale
            due[message["id"]] = (ends, message)
        elif kind == "cancel":
            for action_id in message["ids"]:
                due.pop(action_id, None)
        elif kind == "error":
            print(f"bridge: the controller could not use line {message['line']}: "
                  f"{message['error']}", file=sys.stderr)
        elif kind == "end":
            return
        for action_id, (when, action) in sorted(due.items(), key=lambda item: item[1][0]):
            if when <= time.monotonic():
                del due[action_id]
                ok = action["agent"] not in humans or _ask(tty, action)
                print(json.dumps({"type": "done", "id": action_id,
                                  "outcome": "succeeded" if ok else "failed"}), flush=True)


if __name__ == "__main__":
    main()
