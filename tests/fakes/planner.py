"""A stand-in planner for the fault paths a real planner will not produce on demand.

Usage: planner.py MODE DOMAIN PROBLEM [PIDFILE]
  crash    print a little and exit 3
  garbage  exit 0 with output that is not a plan
  badline  exit 0 with a plan block holding an unreadable line
  noplan   exit 0 saying the problem is unsolvable
  hang     start a child, write its pid to PIDFILE, and sleep forever
  session  the same, the child in a session of its own (out of the process group)
  leave    print the paper's plan and exit 0, leaving a child in its own session
           that holds the output open (its pid in PIDFILE)
  endless  print chatter, the paper's plan, then chatter without end
  noop     a plan block with an action without arguments
  badcost  a plan block whose cost is not a number
  mute     print the paper's plan, close its output, and sleep forever
"""

import os
import subprocess
import sys
import time

PLAN = """;;;; Solution Found
; Cost: 22.000
0.000: (grasp human blue wp4)  [10.000]
0.000: (move robot wp1 wp3)  [50.000]
10.000: (move human wp4 wp5)  [50.000]
50.000: (grasp robot green wp3)  [10.000]
60.000: (place human blue wp5)  [10.000]
60.000: (move robot wp3 wp2)  [50.000]
110.000: (place robot green wp2)  [10.000]"""
SLEEPER = [sys.executable, "-c", "import time; time.sleep(600)"]


def child(own_session: bool) -> None:
    started = subprocess.Popen(SLEEPER, start_new_session=own_session)
    with open(sys.argv[4], "w") as f:
        f.write(str(started.pid))


mode = sys.argv[1]
if mode == "crash":
    print("Segmentation fault (core dumped)")
    sys.exit(3)
elif mode == "garbage":
    print("Hello! I am not a planner.\nHave a nice day.")
elif mode == "badline":
    print(";;;; Solution Found\n; Cost: 1.000\n0.000: (move robot wp1 wp3  [50.000]")
elif mode == "noplan":
    print(";; Problem unsolvable!")
elif mode in ("hang", "session"):
    child(own_session=mode == "session")
    print(";;;; Solution Found", flush=True)
    print("0.000: (move robot wp1 wp3)  [50.000]", flush=True)
    time.sleep(600)
elif mode == "mute":
    print(PLAN, flush=True)
    os.close(1)
    time.sleep(600)
elif mode == "leave":
    print(PLAN, flush=True)
    child(own_session=True)
elif mode == "endless":
    chatter = "searching... " * 10 + "\n"
    sys.stdout.write(chatter * 20000)
    print(PLAN)
    while True:
        sys.stdout.write(chatter * 1000)
elif mode == "noop":
    print(";;;; Solution Found\n; Cost: 1.000\n0.000: (noop)  [1.000]")
elif mode == "badcost":
    print(";;;; Solution Found\n; Cost: 1.2.3\n0.000: (move robot wp1 wp3)  [50.000]")
