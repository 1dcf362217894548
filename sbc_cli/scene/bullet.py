"""PyBullet, imported once with its build banner silenced.

pybullet's C module prints "pybullet build time: ..." on stdout when it is
first imported, outside Python's streams; sbc's stdout carries results and
its stderr only sbc's own lines, so the import runs with file descriptors 1
and 2 pointed at /dev/null. Every module of sbc gets pybullet from here
(`from sbc_cli.scene.bullet import pb`). This module owns nothing else.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator
from typing import Any

__all__ = ["pb", "quiet_fds"]


@contextlib.contextmanager
def quiet_fds() -> Iterator[None]:
    """Point the process's fds 1 and 2 at /dev/null for the block (C-level output)."""
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    try:
        saved = [os.dup(1), os.dup(2)]
    except OSError:  # no real fds (an embedding host): nothing to silence
        yield
        return
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        os.dup2(null, 2)
        yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, null):
            os.close(fd)


with quiet_fds():
    import pybullet as _pybullet

pb: Any = _pybullet
