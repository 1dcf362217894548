"""`sbc merge`: parse options, call `sbc_cli.sim.merge.merge_runs`, print what was joined.

Exit codes: 0 ok, 1 failure (a log could not be written), 2 usage error (a
folder that is not a complete, verified shard of the same plan, a missing
shard, or an existing run in OUT without --force).
"""

from __future__ import annotations

import json
from pathlib import Path

import click

from sbc_cli.cli.common import finish, handle_errors
from sbc_cli.cli.options import force_option, format_option, out_option

__all__ = ["merge_command"]


@click.command("merge")
@click.argument("runs", nargs=-1, required=True, type=click.Path(path_type=Path))
@out_option("The run folder to create from the shards.", folder=True)
@format_option("text", "json")
@force_option
@handle_errors
def merge_command(runs: tuple[Path, ...], out: Path, fmt: str, force: bool) -> None:
    """Join the shard folders of one sweep (`sbc simulate --shard I/N`) into one run.

    Every shard must be complete and its logs must match their SHA-256; the
    merged folder has one manifest and is identical to running the plan in
    one go. Logs are hard-linked where the file system allows, else copied.

    \b
    Examples:
      sbc merge runs/part0 runs/part1 runs/part2 --out runs/full
      sbc merge runs/part* --out runs/full --format json
    """
    from sbc_cli.sim.merge import merge_runs

    result = merge_runs(list(runs), out, force=force)
    if fmt == "json":
        click.echo(json.dumps(result.summary(), indent=2))
    else:
        click.echo(f"merged {len(result.shards)} shard(s) into {out}: {result.logs} logs, "
                   f"{result.bytes / 1e6:.1f} MB ({result.linked} hard-linked) in "
                   f"{result.elapsed_s:.1f} s")
    finish(result.status)
