"""The one atomic writer of sbc, its temporary files, and the checks on outputs.

Every file sbc writes goes through `AtomicFile`: the bytes go to a hidden
temporary file beside the destination (`.NAME.PID-RANDOM.tmp`), which is
flushed, synced and renamed over the destination only when it is complete,
and removed on any failure. A reader never sees a half-written file under a
final name, and an interrupted writer leaves at most a temporary file that
`clean_temp_files` recognises (its process is gone) and removes. A write
that fails raises `OutputError` naming the output. This module owns files
being written; it must not know what is in them.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import secrets
import shutil
from collections.abc import Callable, Iterable
from pathlib import Path
from types import TracebackType
from typing import IO, Any

from sbc_cli.errors import ConfigError, OutputError, OutputExistsError

__all__ = [
    "AtomicFile",
    "TEMP_PATTERN",
    "check_outputs",
    "clean_temp_files",
    "is_temp_file",
    "place_file",
    "refuse_inputs",
    "temp_path",
    "write_bytes",
    "write_json",
    "write_text",
]

TEMP_PATTERN = re.compile(r"^\..+\.(\d+)-[0-9a-f]{8}\.tmp$")
"""Names of sbc's temporary files; group 1 is the writing process's id."""


def temp_path(path: Path) -> Path:
    """A fresh hidden temporary name beside `path`."""
    return path.with_name(f".{path.name}.{os.getpid()}-{secrets.token_hex(4)}.tmp")


def is_temp_file(path: Path) -> bool:
    """True for a temporary file of sbc's atomic writer."""
    return TEMP_PATTERN.match(path.name) is not None


def _problem(e: OSError) -> str:
    return e.strerror or type(e).__name__


class AtomicFile:
    """A file written under a temporary name and renamed into place when complete.

    Use as a context manager (commit on success, discard on an exception) or
    call `commit()` / `discard()`. `mode` is "wb" or "w" (UTF-8 text).

    Raises:
        OutputError: the temporary file cannot be created, written or renamed.
    """

    def __init__(self, path: str | Path, mode: str = "wb"):
        if mode not in ("wb", "w"):
            raise ValueError(f"mode must be 'wb' or 'w', got {mode!r}")
        self.path = Path(path)
        self.tmp = temp_path(self.path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            if mode == "w":
                self.stream: IO[Any] = open(self.tmp, "w", encoding="utf-8",  # noqa: SIM115
                                            newline="")
            else:
                self.stream = open(self.tmp, "wb")  # noqa: SIM115 - closed in commit/discard
        except OSError as e:
            raise OutputError(self.path, _problem(e)) from None
        self.done = False

    def write(self, data: Any) -> None:
        """Write text or bytes (per the mode)."""
        try:
            self.stream.write(data)
        except OSError as e:
            self.discard()
            raise OutputError(self.path, _problem(e)) from None

    def commit(self) -> Path:
        """Flush, sync and rename the file into place; returns the final path."""
        if self.done:
            return self.path
        try:
            self.stream.flush()
            os.fsync(self.stream.fileno())
            self.stream.close()
            os.replace(self.tmp, self.path)
        except OSError as e:
            self.discard()
            raise OutputError(self.path, _problem(e)) from None
        self.done = True
        return self.path

    def discard(self) -> None:
        """Drop the temporary file; the destination is left as it was (idempotent)."""
        if self.done:
            return
        self.done = True
        with contextlib.suppress(OSError):
            self.stream.close()
        with contextlib.suppress(OSError):
            self.tmp.unlink(missing_ok=True)

    def __enter__(self) -> AtomicFile:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if exc_type is None:
            self.commit()
        else:
            self.discard()


def write_bytes(path: str | Path, data: bytes) -> Path:
    """Write bytes to `path` atomically."""
    with AtomicFile(path, "wb") as f:
        f.write(data)
    return Path(path)


def write_text(path: str | Path, text: str) -> Path:
    """Write UTF-8 text to `path` atomically."""
    with AtomicFile(path, "w") as f:
        f.write(text)
    return Path(path)


def write_json(path: str | Path, doc: Any, indent: int | None = 2) -> Path:
    """Write a JSON document (no NaN) with a final newline to `path` atomically."""
    return write_text(path, json.dumps(doc, indent=indent, allow_nan=False) + "\n")


def place_file(src: Path, dst: Path, check: Callable[[Path], None] | None = None) -> bool:
    """Put a copy of `src` at `dst` atomically: hard-linked where the file system allows.

    The link (or copy) is made under a temporary name beside `dst`, given to
    `check` (which raises to refuse it, e.g. on a hash that differs), and
    renamed into place; on any failure nothing is left at the temporary name
    and `dst` is as it was. Returns True when `dst` is a hard link to `src`.

    Raises:
        OutputError: the link, copy or rename failed (naming `dst`).
    """
    tmp = temp_path(dst)
    try:
        dst.parent.mkdir(parents=True, exist_ok=True)
        try:
            os.link(src, tmp)
            linked = True
        except OSError:
            shutil.copyfile(src, tmp)
            linked = False
        if check is not None:
            check(tmp)
        os.replace(tmp, dst)
    except OSError as e:
        raise OutputError(dst, _problem(e)) from None
    finally:
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)
    return linked


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve() or (a.exists() and b.exists() and a.samefile(b))
    except (OSError, RuntimeError):  # RuntimeError: a symbolic link loop (Python < 3.13)
        return False


def refuse_inputs(outputs: Iterable[Path | None], inputs: Iterable[str | Path],
                  option: str = "--out") -> None:
    """Refuse an output that is one of the input files (or a log inside an input folder).

    Raises:
        OutputExistsError: naming the output and the input it would overwrite.
    """
    ins = [Path(p) for p in inputs]
    for out in outputs:
        if out is None:
            continue
        for p in ins:
            inside_log = (p.is_dir() and out.suffix.lower() == ".mcap"
                          and out.resolve().is_relative_to(p.resolve()))
            if _same_file(out, p) or inside_log:
                raise OutputExistsError(f"{out}: {option} names one of the inputs ({p}); "
                                        "write the output somewhere else")


def check_outputs(outputs: Iterable[Path | None], force: bool,
                  inputs: Iterable[str | Path] = ()) -> None:
    """Before any work: refuse existing outputs without force, folders, and inputs.

    Raises:
        OutputExistsError: an output exists and not force, or it is one of the inputs.
        ConfigError: two outputs are the same file, or an output is a folder.
    """
    outs = [Path(o) for o in outputs if o is not None]
    for i, out in enumerate(outs):
        if out.is_dir():
            raise ConfigError(f"{out}: is a folder; give a file name")
        if any(_same_file(out, other) for other in outs[:i]):
            raise ConfigError(f"{out}: two outputs name the same file")
        if (out.exists() or out.is_symlink()) and not force:
            raise OutputExistsError(f"{out}: exists; use --force to overwrite")
    refuse_inputs(outs, inputs)


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True
    return True


def clean_temp_files(folder: Path, include_own: bool = False) -> list[Path]:
    """Remove sbc temporary files under `folder` whose writing process is gone.

    With `include_own`, this process's temporary files go too (after a run it
    interrupted itself). Returns the files removed.
    """
    removed: list[Path] = []
    if not folder.is_dir():
        return removed
    for root, _dirs, files in os.walk(folder):
        for name in files:
            m = TEMP_PATTERN.match(name)
            if m is None:
                continue
            pid = int(m.group(1))
            if _pid_alive(pid) and not (include_own and pid == os.getpid()):
                continue
            p = Path(root) / name
            with contextlib.suppress(OSError):
                p.unlink()
                removed.append(p)
    return removed
