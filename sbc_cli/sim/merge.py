"""`merge_runs()`: join the shard folders of one plan (`simulate --shard I/N`) into one run.

Every shard must be a complete, verified run of the same plan (same seed,
sets, policies, conditions, config, calibration and plan digest; shard
indices 0..N-1 each once). Their logs are linked (or copied, across file
systems) into the new run folder and checked against their SHA-256 again;
the one manifest plans the logs in the unsharded order and records them as
an unsharded run would, so the merged folder is identical to running the
plan in one go (only `elapsed_s` differs, and `merged_from` names the
shards; the record, `manifest.jsonl`, is the same bytes). The output
folder is prepared by `sbc_cli.files.lifecycle` (an existing run is
refused without `force`, which replaces only sbc's own files), each log
is placed atomically (`sbc_cli.files.atomic.place_file`), and a failed
merge leaves no half-merged folder it created. This module owns the
joining; it runs no unit.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sbc_cli.errors import ConfigError, Status
from sbc_cli.files.atomic import place_file
from sbc_cli.files.formats import MANIFEST_NAME
from sbc_cli.files.lifecycle import RUN, prepare_output
from sbc_cli.files.manifest import (
    MANIFEST_FORMAT,
    MANIFEST_VERSION,
    Manifest,
    ManifestError,
    read_manifest,
    sha256_file,
    verify_run,
)
from sbc_cli.sim.tracking import TrackingStats

__all__ = ["MergeResult", "merge_runs"]

# Keys every shard must agree on (besides the plan digest and the calibration).
_PLAN_KEYS = ("format", "format_version", "seed", "sets", "policies", "conditions",
              "intent_model", "config_digest", "keep_steps", "foxglove", "plan_digest",
              "calibration", "config", "bolts", "home_tip")


@dataclass
class MergeResult:
    """What `merge_runs` did."""

    out: Path
    manifest: Path
    shards: list[Path] = field(default_factory=list)
    logs: int = 0
    bytes: int = 0
    linked: int = 0
    elapsed_s: float = 0.0

    @property
    def status(self) -> Status:
        """A merge that returned joined every log of every shard: nothing is left out."""
        return Status()

    def summary(self) -> dict[str, Any]:
        return {"out": str(self.out), "shards": [str(s) for s in self.shards],
                "logs": self.logs, "bytes": self.bytes, "linked": self.linked,
                "elapsed_s": round(self.elapsed_s, 3)}


def _shard(path: Path) -> Manifest:
    folder = Path(path)
    try:
        m = read_manifest(folder / MANIFEST_NAME)
    except ManifestError as e:
        raise ConfigError(f"{folder}: not a shard of a sweep ({e.problem})") from None
    shard = m.data.get("shard")
    if m.data.get("format") != MANIFEST_FORMAT or not isinstance(shard, dict):
        raise ConfigError(f"{folder}: not a shard (run it with `sbc simulate --shard I/N`)")
    check = verify_run(m)
    if check.problems:
        p, why = check.problems[0]
        raise ConfigError(f"{folder}: cannot be merged: {p}: {why} ({len(check.problems)} "
                          "problem(s))")
    if check.unwritten:
        raise ConfigError(f"{folder}: shard {shard.get('index')}/{shard.get('count')} is "
                          f"incomplete ({len(check.unwritten)} log(s) not written); "
                          f"`sbc simulate --resume --out {folder}` finishes it")
    return m


def _check_shards(shards: list[Manifest]) -> list[Manifest]:
    """The shards in index order, after checking they are exactly one plan's parts."""
    first = shards[0].data
    for m in shards[1:]:
        for key in _PLAN_KEYS:
            if m.data.get(key) != first.get(key):
                raise ConfigError(f"{m.folder}: {key} differs from {shards[0].folder}'s; "
                                  "not shards of the same plan")
    count = int(first["shard"]["count"])
    by_index: dict[int, Manifest] = {}
    for m in shards:
        i = int(m.data["shard"]["index"])
        if int(m.data["shard"]["count"]) != count:
            raise ConfigError(f"{m.folder}: shard of {m.data['shard']['count']}, the others "
                              f"of {count}")
        if i in by_index:
            raise ConfigError(f"{m.folder}: shard {i}/{count} is also {by_index[i].folder}")
        by_index[i] = m
    missing = [i for i in range(count) if i not in by_index]
    if missing:
        raise ConfigError(f"shard(s) {', '.join(f'{i}/{count}' for i in missing)} missing; "
                          f"give all {count} shard folders")
    return [by_index[i] for i in range(count)]


def _unsharded_plan(shards: list[Manifest]) -> list[dict[str, Any]]:
    """The planned logs in the order an unsharded run lists them (shard i holds units i::N)."""
    per_unit = len(shards[0].data["policies"])
    plans = [list(m.iter_planned()) for m in shards]
    groups = [[plan[k:k + per_unit] for k in range(0, len(plan), per_unit)] for plan in plans]
    out: list[dict[str, Any]] = []
    for k in range(sum(len(g) for g in groups)):
        out.extend(groups[k % len(shards)][k // len(shards)])
    return out


def _place(src: Path, dst: Path, sha: str) -> bool:
    """Link (or copy) one log into the merged run and check its bytes; True when linked."""
    def same(tmp: Path) -> None:
        if sha256_file(tmp) != sha:
            raise ConfigError(f"{src}: changed while it was merged (SHA-256 differs)")

    return place_file(src, dst, same)


def merge_runs(runs: Sequence[str | Path], out: str | Path, force: bool = False
               ) -> MergeResult:
    """Join the shard folders `runs` of one plan into the run folder `out`.

    Raises:
        ConfigError: a folder is not a complete, verified shard of the same plan, a shard is
            missing or given twice, or `out` is one of the shards.
        OutputExistsError: `out` holds a run and not force, or files sbc cannot tell are
            its own (`sbc_cli.files.lifecycle.prepare_output`).
    """
    t0 = time.perf_counter()
    out_dir = Path(out)
    if not runs:
        raise ConfigError("no shard folders given")
    shards = _check_shards([_shard(Path(r)) for r in runs])
    for m in shards:
        if out_dir.resolve() == m.folder.resolve():
            raise ConfigError(f"{out_dir}: --out is one of the shards")
    folder = prepare_output(out_dir, RUN, force=force)
    result = MergeResult(out=out_dir, manifest=folder.manifest_path,
                         shards=[m.folder for m in shards])
    placed: list[Path] = []
    try:
        folder.make()
        written = _copy_logs(shards, out_dir, result, placed)
        folder.write_record(_unsharded_plan(shards), written)
        folder.write_manifest(_manifest(shards, written))
    except BaseException:
        folder.discard(placed)
        raise
    result.elapsed_s = time.perf_counter() - t0
    return result


def _copy_logs(shards: list[Manifest], out_dir: Path, result: MergeResult,
               placed: list[Path]) -> list[dict[str, Any]]:
    written: list[dict[str, Any]] = []
    for m in shards:
        for rel, entry in m.written.items():
            linked = _place(m.folder / rel, out_dir / rel, entry["sha256"])
            placed.append(out_dir / rel)
            if linked:
                result.linked += 1
            written.append(entry)
            result.logs += 1
            result.bytes += int(entry["size"])
    return sorted(written, key=lambda e: e["path"])


def _manifest(shards: list[Manifest], written: list[dict[str, Any]]) -> dict[str, Any]:
    """The merged run's header (its record holds the plan and `written`)."""
    doc = {k: v for k, v in shards[0].data.items() if k not in ("planned", "written")}
    tracking = TrackingStats.combine(TrackingStats.from_dict(e["tracking"]) for e in written
                                     if e.get("tracking"))
    planned = sum(1 for m in shards for _ in m.iter_planned())
    doc.update(format_version=MANIFEST_VERSION, shard=None, complete=True,
               planned_logs=planned, written_logs=len(written),
               tracking={"mode": doc.get("config", {}).get("trial", {})
                         .get("mode"), **tracking.to_dict()},
               elapsed_s=round(sum(float(m.data.get("elapsed_s", 0)) for m in shards), 3),
               merged_from=[str(m.folder) for m in shards])
    doc.pop("error", None)
    return doc
