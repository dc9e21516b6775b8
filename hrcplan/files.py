"""Output files are written whole or not at all."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from hrcplan.errors import OutputError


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
