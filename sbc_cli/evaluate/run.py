"""`evaluate()`: a researcher's policies against the paper's three, in one run folder.

The pipeline: `simulate` the paper's protocol (every condition, the given
sets) with the evaluated policies beside the paper's three on the same
paired sets, the metrics computed while simulating (as `reproduce` does),
then the scorecard (`sbc_cli.evaluate.scorecard`), the claims
(`sbc_cli.evaluate.claims`), the figures, and `scorecard.json` and
`scorecard.html`. Every file is written atomically; an existing run folder is
refused without `force`, and `resume` finishes an interrupted one. This
module orders the stages and computes nothing itself.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from sbc_cli import __version__
from sbc_cli.config import Config
from sbc_cli.errors import ConfigError, Status
from sbc_cli.evaluate.claims import CLAIMS, ClaimResult, ask_claims
from sbc_cli.evaluate.scorecard import Scorecard, score
from sbc_cli.files.atomic import write_text
from sbc_cli.model.policies import BUILTIN_POLICIES, canonical_policy_name
from sbc_cli.sim.defaults import PAPER_SETS, QUICK_SETS, resolve_jobs, resolve_sets
from sbc_cli.stats.paired import CORRECTIONS

__all__ = ["QUICK_SETS", "OUTPUT_FILES", "EvaluateResult", "evaluate"]

OUTPUT_FILES: tuple[str, ...] = ("manifest.json", "metrics.csv", "scorecard.json",
                                 "scorecard.html")
JSON_SCHEMA = "sbc.scorecard/1"

Log = Callable[[str], None]


@dataclass
class EvaluateResult:
    """What `evaluate` did and found."""

    out: Path
    sets: int
    seed: int
    quick: bool
    policies: list[str]
    reference: str
    table: pd.DataFrame
    scorecard: Scorecard
    claims: list[ClaimResult]
    files: dict[str, Path] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def gate_failed(self) -> bool:
        return self.scorecard.gate_failed

    @property
    def status(self) -> Status:
        """Each failure of the gate (`--fail-if-worse`) is a failure of the run."""
        return Status(failed=[f"gate failed: {g.text}" for g in self.scorecard.gate])

    def to_json(self) -> dict[str, Any]:
        """The scorecard.json document (docs/evaluate.md)."""
        claims = {c.id: {"quote": c.quote, "section": c.section, "rule": c.rule}
                  for c in CLAIMS}
        return {"schema": JSON_SCHEMA, "tool_version": __version__, "out": str(self.out),
                "sets": self.sets, "seed": self.seed, "quick": self.quick,
                "approaches": int(len(self.table)), **self.scorecard.to_json(),
                "claims": [{**claims[r.claim], **r.to_json()} for r in self.claims],
                "timings_s": {k: round(v, 2) for k, v in self.timings.items()}}


def _world(config: Config, manifest: Path, table: pd.DataFrame) -> Any:
    """The run's world (`sbc_cli.check.construction`): what its construction fixes, for the
    claims' certain cases."""
    from sbc_cli.check.construction import world_for

    try:
        doc = json.loads(manifest.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        doc = {}
    return world_for(config, doc if isinstance(doc, dict) else {}, table)


def _run_policies(policies: Sequence[str], reference: str) -> list[str]:
    """The paper's three, the reference and the evaluated policies, each once."""
    if not policies:
        raise ConfigError("no policy to evaluate: give at least one POLICY")
    seen: dict[str, str] = {}
    for name in (*BUILTIN_POLICIES, reference, *policies):
        seen.setdefault(canonical_policy_name(name), name)
    return list(seen.values())


def evaluate(policies: Sequence[str], out: str | Path, config: Config | None = None,
             sets: int | None = None, quick: bool = False, seed: int = 0,
             jobs: int | None = None, reference: str = "bell", force: bool = False,
             resume: bool = False, gate: Sequence[str] = (),
             margins: dict[str, float] | None = None, keep_steps: str = "none",
             correction: str = "holm",
             progress: Callable[[int, int], None] | None = None,
             log: Log | None = None,
             conditions: Sequence[Any] | None = None) -> EvaluateResult:
    """Run the paper's protocol with `policies` beside the paper's three and score them.

    Args:
        policies: the policies to evaluate (names as `sbc simulate --policy`).
        out: the run folder.
        config: the config (default the documented defaults).
        sets: sets per condition (default 100, or QUICK_SETS with quick).
        quick: QUICK_SETS sets per condition, every condition.
        seed: the sweep seed.
        jobs: worker processes (default one per CPU, `resolve_jobs`).
        reference: the policy every other is scored against (default bell).
        force: replace an existing run; resume: finish an interrupted one.
        gate: measures of `--fail-if-worse`; margins: its overall margins.
        correction: "holm" (default) or "none", over the conditions of each
            (policy, measure).
        keep_steps: which approaches keep step records in the logs (the scorecard
            does not depend on it; "none" is the fast default).
        conditions: a subset of the conditions (`sbc_cli.sim.design.Condition`;
            default all; for tests and partial looks).

    Returns:
        An EvaluateResult; `gate_failed` says whether the gate failed.
    """
    from sbc_cli.pipelines.reproduce import sweep_metrics
    from sbc_cli.sim.sweep import simulate

    config, sets = resolve_sets(config, sets, quick, QUICK_SETS, PAPER_SETS)
    if correction not in CORRECTIONS:
        raise ConfigError(f"--correction must be one of {', '.join(CORRECTIONS)}, "
                          f"got {correction!r}")
    jobs = resolve_jobs(jobs)
    run_policies = _run_policies(policies, reference)
    by_canon = {canonical_policy_name(p): p for p in run_policies}
    ref_canon = canonical_policy_name(reference)
    evaluated = list(dict.fromkeys(by_canon[c] for c in map(canonical_policy_name, policies)
                                   if c != ref_canon))
    if not evaluated:
        raise ConfigError(f"nothing to evaluate: every POLICY is the reference {reference!r}")
    out = Path(out)  # an existing run is refused, replaced or resumed by `simulate`
    say = log or (lambda _m: None)
    timings: dict[str, float] = {}
    t = time.perf_counter()
    say(f"simulate: {', '.join(run_policies)}; {sets} set(s) per condition, seed {seed}")
    sweep = simulate(out, config, sets=sets, seed=seed, policies=tuple(run_policies), jobs=jobs,
                     force=force, resume=resume, progress=progress, metrics=True,
                     keep_steps=keep_steps,
                     conditions=list(conditions) if conditions else None)
    table = sweep_metrics(sweep, config)
    files = {"manifest": sweep.manifest, "metrics": out / "metrics.csv"}
    write_text(files["metrics"], table.to_csv(index=False))
    timings["simulate"] = time.perf_counter() - t

    t = time.perf_counter()
    say(f"score: {', '.join(evaluated)} against {reference}")
    card = score(table, config, reference, evaluated, gate, margins, correction)
    claims = ask_claims(table, run_policies, card.alpha, _world(config, sweep.manifest, table))
    timings["score"] = time.perf_counter() - t

    res = EvaluateResult(out, sets, seed, quick, evaluated, reference, table, card, claims,
                         files, timings)
    t = time.perf_counter()
    say("page: scorecard.html")
    from sbc_cli.evaluate.page import render_scorecard

    files["html"] = out / "scorecard.html"
    write_text(files["html"], render_scorecard(res, config))
    timings["page"] = time.perf_counter() - t
    files["json"] = out / "scorecard.json"
    write_text(files["json"], json.dumps(res.to_json(), indent=2, allow_nan=False) + "\n")
    return res
