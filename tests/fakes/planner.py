"""A stand-in planner for the fault paths a real planner will not produce on demand.

Usage: planner.py MODE DOMAIN PROBLEM [PIDFILE]
  crash    print a little and exit 3
  garbage  exit 0 with output that is not a plan
  badline  exit 0 with a plan block holding an unreadable line
  noplan   exit 0 saying the problem is unsolvable
  hang     start a child, write its pid to PIDFILE, and sleep forever
"""

import subprocess
import sys
import time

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
elif mode == "hang":
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)"])
    with open(sys.argv[4], "w") as f:
        f.write(str(child.pid))
    print(";;;; Solution Found", flush=True)
    print("0.000: (move robot wp1 wp3)  [50.000]", flush=True)
    time.sleep(600)
