"""The ``hrcplan`` command (console script and ``python -m hrcplan``): Ctrl-C while it
loads ends it as an interrupt, as it does once a command runs."""

import sys


def main() -> None:
    try:
        from hrcplan.cli import main as run
    except KeyboardInterrupt:
        sys.stderr.write("interrupted\n")
        raise SystemExit(130) from None
    run()


if __name__ == "__main__":
    main()
