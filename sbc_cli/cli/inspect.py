"""`sbc inspect`: what a recording holds, and a drafted mapping for it.

The command parses options, calls `sbc_cli.recordings.inspect.inspect_recording`
per input (and `sbc_cli.recordings.draft.draft_mapping` for
`--mapping-draft`), and renders the result: a text tree or the JSON of
`Inspection.to_json`. A recording that cannot be opened is one skipped line
and the others are still inspected (exit 3); a topic that cannot be decoded
is listed with the reason.
"""

from __future__ import annotations

import json
from datetime import datetime, timezone
from pathlib import Path
from typing import TYPE_CHECKING

import click

from sbc_cli.cli.common import error, finish, handle_errors, one_line, warn
from sbc_cli.cli.options import force_option, format_option
from sbc_cli.errors import ConfigError, LogError, Status

if TYPE_CHECKING:
    from sbc_cli.recordings.inspect import Inspection, TopicInfo

__all__ = ["inspect_command", "inspection_text"]


def _when(ns: int | None) -> str:
    if ns is None:
        return "-"
    return datetime.fromtimestamp(ns / 1e9, timezone.utc).strftime("%Y-%m-%d %H:%M:%S.%f")[:-3]


def _topic_text(t: TopicInfo) -> list[str]:
    rate = f"{t.rate_hz:.3g} Hz" if t.rate_hz else "once" if t.count == 1 else "-"
    lines = [f"  {one_line(t.topic)}  {one_line(t.type) or '?'}  {t.count} msg  {rate}"]
    if t.problem:
        lines.append(f"      not decoded: {one_line(t.problem)}")
    for f in t.fields:
        depth = f.path.count(".") + f.path.count("[")
        name = f.path.rsplit(".", 1)[-1]
        size = f" (up to {f.largest:.4g})" if f.largest is not None and f.kind in (
            "3-vector", "number", "list of numbers") else ""
        lines.append(f"      {'  ' * depth}{one_line(name):<{max(24 - 2 * depth, 8)}} "
                     f"{f.kind}{size}")
    for k, values in t.json_keys.items():
        lines.append(f"      JSON key {one_line(k)}: {one_line(', '.join(values))}")
    if t.texts and not t.json_keys:
        lines.append("      texts: " + one_line(", ".join(repr(x) for x in t.texts[:5])))
    if t.frames:
        lines.append("      tf links: " + one_line(", ".join(f"{p} -> {c}" for p, c in t.frames)))
    return lines


def inspection_text(ins: Inspection) -> str:
    """The human listing of one recording."""
    first, last = ins.first_ns, ins.last_ns
    span = f"{(last - first) / 1e9:.2f} s" if first is not None and last is not None else "-"
    lines = [f"{one_line(str(ins.path))}: {ins.storage}; {span} from {_when(first)} to "
             f"{_when(last)} UTC; {len(ins.topics)} topics, "
             f"{sum(t.count for t in ins.topics)} messages"]
    for name, keys in ins.metadata.items():
        lines.append(f"  metadata record {one_line(name)}: {one_line(', '.join(keys))}")
    for t in ins.topics:
        lines += _topic_text(t)
    return "\n".join(lines)


@click.command("inspect")
@click.argument("inputs", nargs=-1, required=True, type=click.Path(path_type=Path))
@format_option("text", "json")
@click.option("--mapping-draft", "draft", type=click.Path(dir_okay=False, path_type=Path),
              default=None, help="Also write a drafted mapping of the (one) recording here, "
                                 "every guess commented as a guess.")
@force_option
@handle_errors
def inspect_command(inputs: tuple[Path, ...], fmt: str, draft: Path | None,
                    force: bool) -> None:
    """What a recording holds: storage, time span, and per topic type, count, rate, fields.

    INPUTS are MCAP files, ROS 2 bag folders (MCAP or SQLite3 storage), .db3
    files and ROS 1 bags. Each topic's fields are listed as a tree of paths
    with their kinds (3-vector, quaternion, pose, time, number, string, JSON
    keys seen in a string), from its first messages; what cannot be decoded
    is listed with the reason. --mapping-draft writes a mapping to start
    from: candidate topics for each quantity, every guess marked as one.

    Exit codes: 0 ok, 1 no input could be opened, 2 usage error (an
    existing --mapping-draft without --force), 3 some inputs could not be
    opened.

    \b
    Examples:
      sbc inspect bags/P07_trial3
      sbc inspect bags/P07_trial3 --mapping-draft lab.toml
      sbc inspect bags/*.bag --format json
    """
    from sbc_cli.files.atomic import check_outputs, write_text
    from sbc_cli.recordings.draft import draft_mapping
    from sbc_cli.recordings.inspect import inspect_recording

    if draft is not None and len(inputs) != 1:
        raise ConfigError("--mapping-draft drafts the mapping of one recording; give one input")
    check_outputs([draft], force, inputs)
    found: list[Inspection] = []
    status = Status()
    for path in inputs:
        try:
            found.append(inspect_recording(path))
        except LogError as e:
            status.skipped.append((path, str(getattr(e, "problem", e))))
            warn(f"skipped {path}: {getattr(e, 'problem', e)}")
    if fmt == "json":
        click.echo(json.dumps([i.to_json() for i in found], indent=2, allow_nan=False))
    else:
        click.echo("\n\n".join(inspection_text(i) for i in found))
    if not found:
        status.failed.append("no input could be opened")
        error(status.failed[0])
    elif draft is not None:
        write_text(draft, draft_mapping(found[0]))
        warn(f"wrote {draft} (a draft: check every GUESS and CHECK line)")
    finish(status)
