"""The one map from file extension to format, for inputs and outputs.

Every command decides what a file is from here: a log (`.mcap`, a ROS 2
SQLite3 bag `.db3`, a ROS 1 bag `.bag`), a
per-approach table (`.csv`, `.parquet`/`.pq`, `.json`), a text document
(`.txt`, `.md`) or a web page (`.html`). This module does no I/O.
"""

from __future__ import annotations

from pathlib import Path

from sbc_cli.errors import ConfigError

__all__ = [
    "BAG_INFO_KEY",
    "BAG_METADATA",
    "MCAP_MAGIC",
    "ROS1_MAGIC",
    "SQLITE_MAGIC",
    "EXTENSIONS",
    "LOG_FORMATS",
    "LOG_SUFFIX",
    "MANIFEST_NAME",
    "QUESTIONNAIRE_NAME",
    "TABLE_FORMATS",
    "format_of",
    "input_kind",
    "output_format",
]

MCAP_MAGIC = b"\x89MCAP0\r\n"
"""The first (and last) bytes of every MCAP file."""
ROS1_MAGIC = b"#ROSBAG V2.0\n"
"""The first bytes of a ROS 1 bag."""
SQLITE_MAGIC = b"SQLite format 3\x00"
"""The first bytes of an SQLite3 database (a rosbag2 `.db3`)."""
BAG_METADATA = "metadata.yaml"
"""The file that makes a folder a ROS 2 bag."""
BAG_INFO_KEY = "rosbag2_bagfile_information"
"""The top-level key of a rosbag2 metadata.yaml."""

EXTENSIONS: dict[str, str] = {
    ".mcap": "mcap",
    ".db3": "db3",
    ".bag": "rosbag1",
    ".csv": "csv",
    ".parquet": "parquet",
    ".pq": "parquet",
    ".json": "json",
    ".txt": "text",
    ".md": "text",
    ".html": "html",
    ".htm": "html",
}
"""Extension (lower case) -> format name."""

LOG_SUFFIX = ".mcap"
LOG_FORMATS: tuple[str, ...] = ("mcap", "db3", "rosbag1")
"""The formats read as logs: MCAP, ROS 2 SQLite3 bags (.db3) and ROS 1 bags (.bag); a ROS 2
bag folder (with metadata.yaml) is a log too, found by `sbc_cli.files.discover`."""
MANIFEST_NAME = "manifest.json"
QUESTIONNAIRE_NAME = "questionnaire.csv"
"""The questionnaire file's name inside an experiment session folder."""
TABLE_FORMATS: tuple[str, ...] = ("csv", "parquet", "json")
"""The formats a per-approach or per-step table is read from and written to."""


def format_of(path: str | Path) -> str | None:
    """The format a file's extension names, or None for an unknown extension."""
    return EXTENSIONS.get(Path(path).suffix.lower())


def input_kind(path: str | Path) -> str | None:
    """What an input file is: "manifest", "log", "table", or None (unknown extension)."""
    p = Path(path)
    if p.name == MANIFEST_NAME:
        return "manifest"
    fmt = format_of(p)
    if fmt in LOG_FORMATS:
        return "log"
    if fmt in TABLE_FORMATS:
        return "table"
    return None


def output_format(path: str | Path, allowed: tuple[str, ...], given: str | None = None,
                  default: str | None = None, option: str = "--out",
                  override: str | None = None) -> str:
    """The format to write `path` in: its extension's, checked against `given`.

    Args:
        path: the output file.
        allowed: the formats the command can write.
        given: a format the user asked for explicitly (e.g. --format), or None.
        default: the format when the extension names none of `allowed` and none is given;
            None makes an unknown extension an error.
        option: the option's name, for messages.
        override: the option that sets the format for an unknown extension, for messages.

    Raises:
        ConfigError: the extension and the explicit format disagree, or neither names a
            format the command writes.
    """
    fmt = format_of(path)
    ext = Path(path).suffix or "(none)"
    if fmt in allowed:
        if given is not None and given != fmt:
            raise ConfigError(f"{path}: {option} ends in {ext} ({fmt}) but the format asked "
                              f"for is {given}; use a matching extension")
        return fmt
    if fmt is not None:
        raise ConfigError(f"{path}: {option} ends in {ext} ({fmt}), which this command does "
                          f"not write; use {_suffixes(allowed)}")
    if given is not None:
        return given
    if default is not None:
        return default
    raise ConfigError(f"{path}: cannot tell the format of {option} from its extension {ext}; "
                      f"use {_suffixes(allowed)}" + (f", or {override}" if override else ""))


def _suffixes(allowed: tuple[str, ...]) -> str:
    return ", ".join(e for e, f in EXTENSIONS.items() if f in allowed)
