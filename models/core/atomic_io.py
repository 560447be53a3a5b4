"""Outputs appear whole or not at all: a folder or file built aside replaces its destination by a rename.

    with building(out_dir) as tmp: ...      # a folder (datasets, checkpoints, shards)
    with atomic_file(path) as tmp: ...      # one file written by a library (safetensors, HDF5, mp4)
    write_atomic(path, text_or_bytes)       # one small file (metrics.json, a report page)

Plain standard library, so that every layer (models included) can use it."""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


def partial_dir(output: Path) -> Path:
    """The hidden sibling a stage builds `output` in (`.NAME.partial`)."""
    return output.parent / f".{output.name}.partial"


def replace_dir(built: Path, output: Path) -> None:
    """Move the finished folder `built` to `output`, replacing any previous `output` whole.

    os.replace cannot rename onto a non-empty folder, so the previous output is first renamed
    aside (`.NAME.old`) and removed once the new one is in place.
    """
    old = output.parent / f".{output.name}.old"
    shutil.rmtree(old, ignore_errors=True)
    if output.exists():
        os.replace(output, old)
    os.replace(built, output)
    shutil.rmtree(old, ignore_errors=True)


@contextmanager
def building(output: Path) -> Iterator[Path]:
    """A fresh, empty hidden folder to build `output` in: when the block ends without an exception
    it replaces `output` whole (replace_dir); on an exception it is removed and `output` is untouched."""
    output = Path(output)
    tmp = partial_dir(output)
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    replace_dir(tmp, output)


@contextmanager
def atomic_file(path: str | Path) -> Iterator[Path]:
    """A temporary path beside `path` (`.NAME.tmp`, the parent folder created) to write the file to:
    when the block ends without an exception it is renamed over `path`; on an exception it is removed
    and `path` is untouched."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.unlink(missing_ok=True)
    try:
        yield tmp
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    os.replace(tmp, path)


def write_atomic(path: str | Path, data: str | bytes) -> None:
    """Write `data` (text as UTF-8) to `path` through `atomic_file`."""
    with atomic_file(path) as tmp:
        if isinstance(data, bytes):
            tmp.write_bytes(data)
        else:
            tmp.write_text(data, encoding="utf-8")
