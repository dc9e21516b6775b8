"""Output files are written whole or not at all; where hrcplan keeps its caches."""

from __future__ import annotations

import atexit
import os
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

from hrcplan.errors import InputError, OutputError

CHART_FORMATS = {".png": "png", ".svg": "svg", ".pdf": "pdf"}
"""The file formats a chart can be written in, by file suffix."""


def write_whole(path: Path, data: str | bytes) -> None:
    """Write to a temporary file beside ``path``, then rename it into place.

    The temporary name is unique, so processes writing the same file at once
    (a plan cache shared by workers) each rename a whole file of their own.
    """
    raw = data.encode("utf-8") if isinstance(data, str) else data
    if path.is_dir():
        raise OutputError(f"{path}: is a directory; give a file's path")
    if path.exists() and not path.is_file():
        # A device or pipe (/dev/stdout): renaming onto it would replace it; write into it.
        try:
            with path.open("wb") as f:
                f.write(raw)
        except OSError as e:
            raise OutputError(f"{path}: cannot write: {e.strerror}") from None
        return
    make_dir(path.parent)
    try:
        fd, partial = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.",
                                       suffix=".partial")
    except OSError as e:
        raise OutputError(f"{path}: cannot write here: {e.strerror}; choose another path"
                          ) from None
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(raw)
        os.chmod(partial, 0o666 & ~_umask())  # mkstemp makes it private; files are not
        os.replace(partial, path)
    except OSError as e:
        Path(partial).unlink(missing_ok=True)
        raise OutputError(f"{path}: cannot write: {e.strerror}; choose another path") from None
    except BaseException:
        Path(partial).unlink(missing_ok=True)
        raise


def user_cache_dir() -> Path | None:
    """hrcplan's directory in the user's cache: ``$XDG_CACHE_HOME/hrcplan``, by default
    ``~/.cache/hrcplan``; None if that is not an absolute path (the XDG spec: ignore it)."""
    root = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(root) / "hrcplan" if os.path.isabs(root) else None


def make_dir(path: Path) -> None:
    """Create an output directory (and its parents), or say why it cannot be."""
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(f"{path}: cannot create this directory: {e.strerror}; "
                          "choose another path") from None


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def check_chart_path(path: Path | None, option: str) -> None:
    """Refuse a chart file whose format is not known, before any work is done."""
    if path is not None and path.suffix.lower() not in CHART_FORMATS:
        raise InputError(f"{option}: {path} does not end in .png, .svg or .pdf; "
                         "name the chart file with one of these")


def at_exit(function: Callable[[], None]) -> None:
    """Call ``function`` when this process ends normally, a multiprocessing worker too
    (which ends by os._exit, past atexit). A process forked from this one calls it as
    well: ``function`` must leave alone what is not its own process's."""
    if "multiprocessing" in sys.modules:
        from multiprocessing.util import Finalize

        Finalize(None, function, exitpriority=0)
    else:
        atexit.register(function)
