"""Opening an input file: regular files only, sizes bounded, OS errors in words.

Every reader of sbc opens its inputs here (recordings, mappings, session
tables, a bag's metadata.yaml, configs, manifests): `open_regular(path)`
checks with `os.stat` *before* opening that the path (a symbolic link
followed) is a regular file, so a FIFO, a device such as `/dev/zero`, a
socket or a folder is refused instead of blocking or streaming without end;
the file is then opened with `O_NONBLOCK` and checked again on the open
descriptor, so a FIFO swapped in between cannot block either.
`read_regular(path, max_bytes, key)` reads a whole small file after checking
its size against a limit, naming the config key that raises it. Every
failure is an `InputFileError` whose `problem` says in words what is wrong
(a symbolic link loop as a loop, EMFILE as too many open files). This
module is the bottom layer of file input; it imports nothing of sbc but the
errors.
"""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path
from typing import BinaryIO

from sbc_cli.errors import SbcError

__all__ = ["InputFileError", "check_regular", "describe", "open_regular", "os_problem",
           "read_regular", "read_text"]

_KINDS = (
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
    (stat.S_ISDIR, "a folder"),
)

_ERRNO_WORDS = {
    errno.ENOENT: "no such file",
    errno.ELOOP: "a symbolic link loop (the link leads back to itself)",
    errno.EMFILE: "too many open files (the process's limit, `ulimit -n`, is reached)",
    errno.ENFILE: "too many open files (the system's limit is reached)",
    errno.EACCES: "permission denied",
    errno.EPERM: "permission denied",
    errno.ENOTDIR: "a part of the path is not a folder",
    errno.ENAMETOOLONG: "the file name is too long",
    errno.EISDIR: "a folder, not a file",
    errno.EIO: "an input/output error (a damaged disk or a lost network share)",
}


class InputFileError(SbcError):
    """An input file that cannot be opened or read; `problem` is the text without the path."""

    def __init__(self, path: Path | str, problem: str):
        super().__init__(f"{path}: {problem}")
        self.path = Path(path)
        self.problem = problem

    def __reduce__(self) -> tuple[type, tuple[Path, str]]:  # crosses process boundaries
        return type(self), (self.path, self.problem)


def os_problem(e: OSError) -> str:
    """An OSError in words (never a bare class name)."""
    if e.errno in _ERRNO_WORDS:
        return _ERRNO_WORDS[e.errno]
    return (e.strerror or type(e).__name__).lower()


def describe(mode: int) -> str:
    """What a file of this `st_mode` is, for a message ("a FIFO (named pipe)", ...)."""
    for test, words in _KINDS:
        if test(mode):
            return words
    return "not a regular file"


def check_regular(path: Path | str) -> os.stat_result:
    """The stat of a regular file (symbolic links followed); InputFileError otherwise."""
    p = Path(path)
    try:
        st = os.stat(p)
    except OSError as e:
        if e.errno == errno.ENOENT and p.is_symlink():
            raise InputFileError(p, "a dangling symbolic link (its target does not "
                                    "exist)") from None
        raise InputFileError(p, os_problem(e)) from None
    if not stat.S_ISREG(st.st_mode):
        raise InputFileError(p, f"{describe(st.st_mode)}, not a regular file; sbc reads "
                                "only regular files")
    return st


def open_regular(path: Path | str) -> BinaryIO:
    """A regular file opened for binary reading (module docstring); InputFileError otherwise."""
    p = Path(path)
    check_regular(p)
    try:
        fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as e:
        raise InputFileError(p, os_problem(e)) from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):  # replaced between the stat and the open
            raise InputFileError(p, f"{describe(st.st_mode)}, not a regular file; sbc reads "
                                    "only regular files")
        os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def read_regular(path: Path | str, max_bytes: int, key: str | None) -> bytes:
    """The bytes of a regular file of at most `max_bytes` (the config key `key`, if any)."""
    p = Path(path)
    with open_regular(p) as f:
        try:
            size = os.fstat(f.fileno()).st_size
            if size > max_bytes:
                raise InputFileError(p, _too_large(size, max_bytes, key))
            data = f.read(max_bytes + 1)
        except OSError as e:
            raise InputFileError(p, os_problem(e)) from None
    if len(data) > max_bytes:  # it grew while being read
        raise InputFileError(p, _too_large(len(data), max_bytes, key))
    return data


def read_text(path: Path | str, max_bytes: int, key: str | None, what: str = "text",
              encoding: str = "utf-8") -> str:
    """A regular file's text (see `read_regular`); text that is not UTF-8 is an error."""
    data = read_regular(path, max_bytes, key)
    try:
        return data.decode(encoding)
    except UnicodeDecodeError:
        raise InputFileError(path, f"not UTF-8 text, so not {what}") from None


def _too_large(size: int, limit: int, key: str | None) -> str:
    if key is None:
        return f"{size} bytes, more than the {limit} sbc reads"
    return f"{size} bytes, more than the {limit} sbc reads ({key}; raise it in the config " \
           "if the file is genuine)"
