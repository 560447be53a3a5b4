"""Outputs appear whole or not at all: a folder built aside replaces its destination by renames."""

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
