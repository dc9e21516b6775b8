#!/usr/bin/env bash
# The wheel works anywhere: build it from a clean copy of this tree, install it into a
# fresh virtual environment (its dependencies come from the package index), and run the
# shipped examples by name from an empty directory. Any failure fails the check.
set -euo pipefail

python=${PYTHON:-python3}
root=$(cd "$(dirname "$0")/.." && pwd)
work=$(mktemp -d "${TMPDIR:-/tmp}/hrcplan-wheel-check.XXXXXX")
trap 'rm -rf "$work"' EXIT
step() { printf '\n=== %s\n' "$*"; }

# A copy, not the tree itself: setuptools builds in the source folder, and a build/ left
# from an earlier build could put files in the wheel that the tree no longer has.
step "build the wheel from a clean copy of $root"
mkdir "$work/src"
tar -C "$root" --exclude=./.git --exclude=./.venv --exclude=./build --exclude=./out \
    --exclude='*.egg-info' --exclude=__pycache__ --exclude=.mypy_cache \
    --exclude=.ruff_cache --exclude=.pytest_cache -cf - . | tar -C "$work/src" -xf -
"$python" -m pip wheel --quiet --no-deps --wheel-dir "$work/dist" "$work/src"
wheel=$(echo "$work"/dist/hrcplan-*.whl)

step "install $(basename "$wheel") into a fresh virtual environment"
"$python" -m venv "$work/venv"
"$work/venv/bin/python" -m pip install --quiet "$wheel"

step "hrcplan's modules are installed compiled (pip compiles a wheel's files by default)"
"$work/venv/bin/python" -c '
import importlib.util, pathlib, sys
import hrcplan
root = pathlib.Path(hrcplan.__file__).parent
missing = [str(p.relative_to(root)) for p in sorted(root.rglob("*.py"))
           if not pathlib.Path(importlib.util.cache_from_source(str(p))).is_file()]
sys.exit(f"modules installed without bytecode: {missing}" if missing else None)'

mkdir "$work/empty"
cd "$work/empty"
run() {
    step "hrcplan $* (in an empty directory)"
    "$work/venv/bin/hrcplan" "$@"
}
run --version
run examples
step "the examples listed are the wheel's own, not a checkout's"
"$work/venv/bin/hrcplan" examples --json | "$work/venv/bin/python" -c '
import json, sys
elsewhere = [e["path"] for e in json.load(sys.stdin)["examples"]
             if not e["path"].startswith(sys.prefix + "/")]
sys.exit(f"examples outside the installed package: {elsewhere}" if elsewhere else None)'
run plan paper
run simulate paper --timeline paper-distracted
run sweep table1 --runs 2
printf '\nwheel check passed: %s works from any directory\n' "$(basename "$wheel")"
