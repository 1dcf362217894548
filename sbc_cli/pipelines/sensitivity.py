"""`sensitivity()`: which findings survive when the world's rules and key parameters move.

This module owns the sensitivity study of docs/calibration.md: its variants
(`default_variants`), its grid, the worker that runs one variant and the
study's outputs. Each variant changes config values only (it never changes
the simulator, the model or the finding rules): D, E, Gamma, A', mu_theta,
the success radius and the time limit moved by a stated amount; the outcome
rule's pre-registered grid of docs/world.md (the stuck window W over
`STUCK_WINDOWS` under the baseline's stuck rule and under the other one, the
nominal-target radius over `NOMINAL_RADII`, the wrong bolt any vs nearest);
the other sigma-estimate reading. Every run uses the baseline's seed and grid
(by default all six intent levels x all six autonomy levels, `STUDY_SETS`
sets), computes its metrics while simulating, and re-evaluates every finding
on its own run folder exactly as `sbc check` does. A finding survives a
variant when its verdict equals the baseline's on the same grid. Beside the
verdicts each run reports its success rates (and stuck and timeout counts)
per policy, intent and autonomy level, and the outcome rule it ran under,
written from its config. Variants run in parallel in the sweep's worker
processes (`sbc_cli.sim.executors.ProcessExecutor`), each writing its own
run folder under OUT/variants/; what an existing study folder means is
`sbc_cli.files.lifecycle`'s.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from sbc_cli import __version__
from sbc_cli.config import STUCK_RULES, WRONG_BOLTS, Config, TrialConfig, config_from_dict
from sbc_cli.errors import ConfigError, SbcError, Status
from sbc_cli.files.atomic import write_text
from sbc_cli.files.lifecycle import STUDY, prepare_output
from sbc_cli.sim.defaults import STUDY_QUICK_SETS, STUDY_SETS, resolve_jobs, resolve_sets

__all__ = ["DEFAULT_INTENT_LEVELS", "DEFAULT_AUTONOMY_LEVELS",
           "DEFAULT_KEEP_STEPS", "STUCK_WINDOWS", "NOMINAL_RADII", "ANYWHERE_RADIUS",
           "Variant", "VariantResult", "SensitivityResult", "default_variants",
           "outcome_rule", "success_rows", "sensitivity"]

DEFAULT_INTENT_LEVELS: tuple[int, ...] = (0, 1, 2, 3, 4, 5)
"""All six intent levels: the success findings read L0-L4 against L5 (docs/world.md)."""
DEFAULT_AUTONOMY_LEVELS: tuple[int, ...] = (0, 1, 2, 3, 4, 5)
"""All six autonomy levels: the grid of `sbc check`, so no finding is n/a for a level."""
DEFAULT_KEEP_STEPS = "none"
"""Step records kept in the variants' logs: none (the end events carry the measures)."""
BASELINE = "baseline"
STUCK_WINDOWS: tuple[float, ...] = (1.0, 2.0, 3.0, 5.0, 7.0, 10.0)
"""Stuck windows W (s) of the study: the paper's was "longer than necessary" (docs/world.md)."""
ANYWHERE_RADIUS = 1.0
"""m: `stuck_nominal_radius` for the reading "a stall anywhere" (inf), as docs/world.md runs it.

The config takes finite numbers only (and the manifest is strict JSON), so
inf is run as 1 m, beyond any distance between the tip and a target in this
world: while theta_t < 90 degrees the tip never gets farther from the true
bolt than the farther of the home and the robot's target (beyond that both
inputs point back toward the bolt), i.e. 0.28 m (bolts 8-18 cm apart, the
perceived ones within 10 cm), so it is never more than 0.57 m from any target
(a test checks the bound from the scene).
"""
NOMINAL_RADII: tuple[float, ...] = (0.01, 0.04, math.inf)
"""`stuck_nominal_radius` values (m): the success radius, half the bolt spacing, anywhere."""
_POLICY_ORDER = ("positive", "negative", "bell")


@dataclass(frozen=True)
class Variant:
    """One moved parameter (or one point of the outcome rule's grid).

    Attributes:
        name: short id, e.g. "D-25%" (also the variant's folder name).
        parameter: the parameter moved, as in docs/calibration.md (e.g. "D").
        change: what was done, with the values (e.g. "D = 0.15 m (-25 %), E = D^2/0.8").
        values: config changes, {section: {key: value}}.
    """

    name: str
    parameter: str
    change: str
    values: dict[str, dict[str, Any]] = field(default_factory=dict)

    def apply(self, config: Config) -> Config:
        """The config with this variant's values (validated)."""
        data = config.to_dict()
        for section, kv in self.values.items():
            if section not in data:
                raise ConfigError(f"variant {self.name}: unknown section [{section}]")
            data[section].update(kv)
        return config_from_dict(data, where=f"variant {self.name}")


def _pct(base: float, factor: float) -> str:
    return f"{100 * (factor - 1):+.0f} %"


def _tag(base: float, factor: float) -> str:
    return _pct(base, factor).replace(" ", "")


def default_variants(config: Config) -> list[Variant]:
    """The study's variants, relative to `config` (the baseline).

    ±25 % for the continuous parameters; D moves with E = D^2 / 0.8 (the
    documented rule that keeps a = 0.2 at sigma_n = 0; E = 0.05 is invalid for
    D = 0.25 m, where E must exceed D^2). E, an open choice, moves -15 %,
    +25 % and +100 %: -25 % (0.0375) would be below D^2 = 0.04 and break CIIU7
    (a <= 0). The outcome rule's grid is `_rule_variants`. The other
    sigma-estimate reading last.
    """
    return [*_model_variants(config), *_human_variants(config), *_rule_variants(config),
            *_trial_variants(config), *_estimate_variants(config)]


def _model_variants(config: Config) -> list[Variant]:
    m = config.model
    out: list[Variant] = []
    for f in (0.75, 1.25):
        D = round(m.D * f, 6)
        E = round(D * D / 0.8, 6)
        out.append(Variant(f"D{_tag(m.D, f)}", "D",
                           f"D = {D:g} m ({_pct(m.D, f)}), E = D^2/0.8 = {E:g}",
                           {"model": {"D": D, "E": E}}))
    for f in (0.85, 1.25, 2.0):
        E = round(m.E * f, 6)
        out.append(Variant(f"E{_tag(m.E, f)}", "E", f"E = {E:g} ({_pct(m.E, f)})",
                           {"model": {"E": E}}))
    for f in (0.75, 1.25):
        g = round(m.gamma * f, 6)
        out.append(Variant(f"Gamma{_tag(m.gamma, f)}", "Gamma",
                           f"Gamma = {g:g} ({_pct(m.gamma, f)})", {"model": {"gamma": g}}))
    return out


def _human_variants(config: Config) -> list[Variant]:
    h = config.human
    out: list[Variant] = []
    for f in (0.75, 1.25):
        v = round(h.speed * f, 6)
        out.append(Variant(f"A'{_tag(h.speed, f)}", "A' (human.speed)",
                           f"A' = {1000 * v:g} mm/s ({_pct(h.speed, f)})",
                           {"human": {"speed": v}}))
    for f in (0.75, 1.25):
        v = round(h.mu_theta_deg * f, 6)
        out.append(Variant(f"mu_theta{_tag(h.mu_theta_deg, f)}", "mu_theta",
                           f"mu_theta = {v:g} deg ({_pct(h.mu_theta_deg, f)})",
                           {"human": {"mu_theta_deg": v}}))
    return out


def _anywhere(radius: float) -> bool:
    return radius >= ANYWHERE_RADIUS


def _radius_key(radius: float) -> float:
    """The config value that runs a `NOMINAL_RADII` entry (inf as `ANYWHERE_RADIUS`)."""
    return ANYWHERE_RADIUS if math.isinf(radius) else radius


def _rule_variants(config: Config) -> list[Variant]:
    """The outcome rule's pre-registered grid (docs/world.md), one point per variant.

    W over `STUCK_WINDOWS` under the baseline's stuck rule; the other stuck
    rule at the baseline's W and at every other W (so the old rule's W sweep
    is there to compare with the earlier study); `stuck_nominal_radius` over
    `NOMINAL_RADII` (a stall-rule key: the variant runs the stall rule); the
    other wrong-bolt choice.
    """
    t = config.trial
    other_rule = next(r for r in STUCK_RULES if r != t.stuck_rule)
    others = [w for w in STUCK_WINDOWS if w != t.stuck_window]
    out = [_trial_variant(t, f"stuck_window={w:g}s", "stuck window", stuck_window=w)
           for w in others]
    out.append(_trial_variant(t, f"stuck_rule={other_rule}", "stuck rule",
                              stuck_rule=other_rule))
    out += [_trial_variant(t, f"{other_rule}+stuck_window={w:g}s", "stuck rule, stuck window",
                           stuck_rule=other_rule, stuck_window=w) for w in others]
    for r in NOMINAL_RADII:
        value = _radius_key(r)
        if value == t.stuck_nominal_radius:  # the baseline, or the other rule's variant
            continue
        label = "inf" if math.isinf(r) else f"{100 * r:g}cm"
        extra = {} if t.stuck_rule == "stall" else {"stuck_rule": "stall"}
        out.append(_trial_variant(t, f"stuck_nominal_radius={label}", "nominal-target radius",
                                  **extra, stuck_nominal_radius=value))
    other_bolt = next(w for w in WRONG_BOLTS if w != t.wrong_bolt)
    out.append(_trial_variant(t, f"wrong_bolt={other_bolt}", "wrong bolt", wrong_bolt=other_bolt))
    return out


def _trial_variant(trial: TrialConfig, name: str, parameter: str, **values: Any) -> Variant:
    """A variant of `[trial]` keys whose change text is written from the values."""
    new = ", ".join(f"trial.{k} = {_trial_value(k, v)}" for k, v in values.items())
    old = ", ".join(_trial_value(k, getattr(trial, k)) for k in values)
    return Variant(name, parameter, f"{new} (baseline {old})", {"trial": dict(values)})


def _trial_value(key: str, value: Any) -> str:
    if key == "stuck_nominal_radius":
        if _anywhere(float(value)):
            return f"inf, a stall anywhere, run as {float(value):g} m"
        return f"{100 * float(value):g} cm"
    if key in ("stuck_window", "time_limit"):
        return f"{float(value):g} s"
    return str(value)


def _trial_variants(config: Config) -> list[Variant]:
    t = config.trial
    out: list[Variant] = []
    for key, label, unit, scale in (("success_radius", "success radius", "cm", 100.0),
                                    ("time_limit", "time limit", "s", 1.0)):
        base = float(getattr(t, key))
        for f in (0.75, 1.25):
            v = round(base * f, 6)
            out.append(Variant(f"{key}{_tag(base, f)}", label,
                               f"{label} = {scale * v:g} {unit} ({_pct(base, f)})",
                               {"trial": {key: v}}))
    return out


def _estimate_variants(config: Config) -> list[Variant]:
    other = "per-axis" if config.estimate.reading == "distance" else "distance"
    return [Variant(f"reading-{other}", "sigma-estimate reading",
                    f"estimate.reading = {other} (instead of {config.estimate.reading})",
                    {"estimate": {"reading": other}})]


def outcome_rule(config: Config) -> str:
    """The trial's outcome rule in words, written from the config's values."""
    t = config.trial
    if t.stuck_rule == "progress":
        stuck = (f"the distance to the true bolt has not improved by "
                 f"{1000 * t.stuck_progress:g} mm for {t.stuck_window:g} s")
    else:
        where = ("anywhere" if _anywhere(t.stuck_nominal_radius) else
                 f"within {100 * t.stuck_nominal_radius:g} cm of the robot's nominal target")
        stuck = (f"the tip has stayed within {1000 * t.stuck_radius:g} mm of one point for "
                 f"{t.stuck_window:g} s while the human pushes (|x_t| above "
                 f"{1000 * config.metrics.zero_speed:g} mm/s), {where}")
    wrong = ("any other bolt" if t.wrong_bolt == "any" else
             "one of the nearest other bolts")
    return (f"success: the tip within {100 * t.success_radius:g} cm of the true bolt; "
            f"stuck ({t.stuck_rule} rule): {stuck}; timeout: {t.time_limit:g} s; "
            f"the wrong target: {wrong}")


def success_rows(table: pd.DataFrame) -> list[dict[str, Any]]:
    """Per (policy, intent level, autonomy level): approaches, successes, stuck, timeouts."""
    if table.empty:
        return []
    outcome = table["sim_outcome"].astype(str)
    frame = pd.DataFrame({
        "policy": table["policy"].astype(str),
        "intent_level": table["intent_level"].astype(int),
        "autonomy_level": table["autonomy_level"].astype(int),
        "ok": table["success"].fillna(False).astype(bool),
        "stuck": outcome == "stuck", "timeout": outcome == "timeout"})
    agg = frame.groupby(["policy", "intent_level", "autonomy_level"], sort=True).agg(
        n=("ok", "size"), successes=("ok", "sum"), stuck=("stuck", "sum"),
        timeout=("timeout", "sum"))
    return [{"policy": str(p), "intent_level": int(i), "autonomy_level": int(a),
             "n": int(r.n), "successes": int(r.successes), "stuck": int(r.stuck),
             "timeout": int(r.timeout), "rate": round(int(r.successes) / int(r.n), 6)}
            for (p, i, a), r in agg.iterrows()]


@dataclass
class VariantResult:
    """One variant's run: its verdicts, success rates and key numbers."""

    variant: Variant
    folder: Path
    verdicts: dict[str, str]
    evidence: dict[str, str]
    calibration: dict[str, Any]
    elapsed_s: float
    error: str = ""
    rule: str = ""
    success: list[dict[str, Any]] = field(default_factory=list)

    def rates(self) -> dict[tuple[str, int, int], tuple[int, int]]:
        """(policy, intent level, autonomy level) -> (successes, approaches)."""
        return {(r["policy"], r["intent_level"], r["autonomy_level"]): (r["successes"], r["n"])
                for r in self.success}


@dataclass
class SensitivityResult:
    """The study: the baseline and every variant, and which findings survive."""

    out: Path
    sets: int
    seed: int
    conditions: list[str]
    baseline: VariantResult
    variants: list[VariantResult]
    elapsed_s: float = 0.0
    intent_levels: list[int] = field(default_factory=list)
    autonomy_levels: list[int] = field(default_factory=list)
    keep_steps: str = DEFAULT_KEEP_STEPS
    jobs: int = 1

    @property
    def status(self) -> Status:
        """A variant whose run failed is a failure of the study (the one rule of
        `Status.exit_code`, as a failed stage of `sbc reproduce`: exit 1); the study is
        still written, the variant marked "error" in every table."""
        return Status(failed=[f"variant {v.variant.name} failed: {v.error}"
                              for v in self.variants if v.error])

    @property
    def finding_ids(self) -> list[str]:
        return list(self.baseline.verdicts)

    def survives(self, finding_id: str) -> tuple[int, int]:
        """(variants with the baseline's verdict, variants run without error)."""
        base = self.baseline.verdicts.get(finding_id)
        ok = [v for v in self.variants if not v.error]
        return sum(1 for v in ok if v.verdicts.get(finding_id) == base), len(ok)

    def table(self) -> pd.DataFrame:
        """One row per finding: the baseline verdict, each variant's, and survivals."""
        rows = []
        for fid in self.finding_ids:
            row: dict[str, Any] = {"finding": fid, BASELINE: self.baseline.verdicts[fid]}
            for v in self.variants:
                row[v.variant.name] = "error" if v.error else v.verdicts.get(fid, "")
            k, n = self.survives(fid)
            row["survives"] = f"{k}/{n}"
            rows.append(row)
        return pd.DataFrame(rows)

    def changes(self) -> pd.DataFrame:
        """One row per finding: the baseline verdict, survivals, the variants that change it."""
        rows = []
        for fid in self.finding_ids:
            base = self.baseline.verdicts[fid]
            moved = [f"{v.variant.name}: {v.verdicts.get(fid, '')}" for v in self.variants
                     if not v.error and v.verdicts.get(fid) != base]
            k, n = self.survives(fid)
            rows.append({"finding": fid, BASELINE: base, "survives": f"{k}/{n}",
                         "changed by (variant: verdict)": "; ".join(moved) or "-"})
        return pd.DataFrame(rows)

    def success_table(self) -> pd.DataFrame:
        """Success rates (%) per run, policy and intent level; a cell lists the autonomy levels.

        A cell is "r0/r1/..." in the order of `autonomy_levels`, with a * when
        any rate differs from the baseline's for the same policy and intent level.
        """
        base = self.baseline.rates()
        runs = [self.baseline, *[v for v in self.variants if not v.error]]
        policies = sorted({r["policy"] for r in self.baseline.success},
                          key=lambda p: (_POLICY_ORDER.index(p) if p in _POLICY_ORDER else 9, p))
        rows = []
        for run in runs:
            rates = run.rates()
            for p in policies:
                row: dict[str, Any] = {"variant": run.variant.name, "policy": p}
                for i in self.intent_levels:
                    keys = [(p, i, a) for a in self.autonomy_levels]
                    cell = "/".join(_percent(rates.get(k)) for k in keys)
                    moved = any(rates.get(k) != base.get(k) for k in keys)
                    row[f"L{i}"] = cell + ("*" if moved else "")
                rows.append(row)
        return pd.DataFrame(rows)

    def _head(self) -> str:
        return (f"sbc sensitivity: {len(self.variants)} variants and the baseline, {self.sets} "
                f"set(s) per condition, intent {_levels(self.intent_levels)} x autonomy "
                f"{_levels(self.autonomy_levels)} ({len(self.conditions)} conditions), "
                f"seed {self.seed}, {self.jobs} worker(s), {self.elapsed_s:.0f} s wall")

    def _success_note(self) -> str:
        return ("Success rates (%) per policy and intent level; each cell lists autonomy "
                + "/".join(f"L{a}" for a in self.autonomy_levels)
                + "; * = differs from the baseline (the counts, with stuck and timeout, "
                  "are in sensitivity.json)")

    def markdown(self) -> str:
        """The verdict table (a changed verdict marked *), the study, success rates, variants."""
        names = [v.variant.name for v in self.variants]
        head = ["finding", BASELINE, *names, "survives"]
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for fid in self.finding_ids:
            base = self.baseline.verdicts[fid]
            cells = [fid, base]
            for v in self.variants:
                verdict = "error" if v.error else v.verdicts.get(fid, "")
                cells.append(verdict if verdict == base else f"{verdict}*")
            k, n = self.survives(fid)
            cells.append(f"{k}/{n}")
            lines.append("| " + " | ".join(cells) + " |")
        lines += ["", self._head() + ".", "", self._success_note() + ":", "",
                  _markdown_table(self.success_table()),
                  "", "Variants (and the outcome rule each ran under):", ""]
        lines.append(f"- `{BASELINE}`: {self.baseline.variant.change}; {self.baseline.rule}")
        for v in self.variants:
            lines.append(f"- `{v.variant.name}`: {v.variant.change}"
                         + (f" (failed: {v.error})" if v.error else f"; {v.rule}"))
        return "\n".join(lines) + "\n"

    def to_text(self) -> str:
        """The verdicts (changed ones named), the success rates, the variants' rules."""
        lines = [self._head(), "",
                 "Verdicts: the baseline's, how many variants keep it, and every variant "
                 "that gives another (all others give the baseline's):", "",
                 _text_table(self.changes()), "", self._success_note() + ":", "",
                 _text_table(self.success_table()), "",
                 "Variants (with the outcome rule where it is not the baseline's):", "",
                 f"  {BASELINE}: {self.baseline.rule}"]
        for v in self.variants:
            lines.append(f"  {v.variant.name}: {v.variant.change}"
                         + (f" -- failed: {v.error}" if v.error else ""))
            if not v.error and v.rule != self.baseline.rule:
                lines.append(f"      rule: {v.rule}")
        return "\n".join(lines) + "\n"

    def to_json(self) -> dict[str, Any]:
        def one(v: VariantResult) -> dict[str, Any]:
            return {"name": v.variant.name, "parameter": v.variant.parameter,
                    "change": v.variant.change, "values": v.variant.values, "rule": v.rule,
                    "folder": str(v.folder), "calibration": v.calibration,
                    "elapsed_s": round(v.elapsed_s, 2), "error": v.error,
                    "verdicts": v.verdicts, "evidence": v.evidence, "success": v.success}

        return {"schema": "sbc.sensitivity/2", "tool_version": __version__,
                "out": str(self.out), "sets": self.sets, "seed": self.seed,
                "intent_levels": self.intent_levels, "autonomy_levels": self.autonomy_levels,
                "conditions": self.conditions, "keep_steps": self.keep_steps,
                "jobs": self.jobs, "elapsed_s": round(self.elapsed_s, 2),
                "baseline": one(self.baseline), "variants": [one(v) for v in self.variants],
                "survives": {f: "{}/{}".format(*self.survives(f)) for f in self.finding_ids}}


def _percent(rate: tuple[int, int] | None) -> str:
    return "-" if rate is None or rate[1] == 0 else f"{100 * rate[0] / rate[1]:.0f}"


def _levels(levels: Sequence[int]) -> str:
    return ",".join(f"L{i}" for i in levels)


def _text_table(df: pd.DataFrame) -> str:
    """Left-aligned columns, two spaces apart (the last column unpadded)."""
    rows = [[str(c) for c in df.columns], *[[str(x) for x in r] for r in
                                            df.itertuples(index=False)]]
    widths = [max(len(r[j]) for r in rows) for j in range(len(rows[0]))]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip()
                     for r in rows)


def _markdown_table(df: pd.DataFrame) -> str:
    cols = [str(c) for c in df.columns]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(str(x) for x in row) + " |"
              for row in df.itertuples(index=False)]
    return "\n".join(lines)


def _run_variant(args: tuple[str, str, str, int, int, list[tuple[int, int]], str]
                 ) -> dict[str, Any]:
    """Worker: run one variant's sweep, then evaluate the findings on its run folder."""
    variant_json, config_json, folder, sets, seed, conds, keep_steps = args
    t0 = time.perf_counter()
    from sbc_cli.check.run import check
    from sbc_cli.pipelines.reproduce import sweep_metrics
    from sbc_cli.sim.design import Condition
    from sbc_cli.sim.sweep import simulate

    variant = Variant(**json.loads(variant_json))
    out = Path(folder)
    try:
        config = variant.apply(config_from_dict(json.loads(config_json)))
        sweep = simulate(out, config, sets=sets, seed=seed,  # the study's folder was prepared
                         conditions=[Condition(i, a) for i, a in conds], jobs=1,
                         metrics=True, keep_steps=keep_steps)
        table = sweep_metrics(sweep, config)
        write_text(out / "metrics.csv", table.to_csv(index=False))
        result = check([out / "manifest.json", out / "metrics.csv"], config=config)
        write_text(out / "findings.json", result.json_text())
        return {"verdicts": {f.id: f.verdict for f in result.findings},
                "evidence": {f.id: f.evidence for f in result.findings},
                "calibration": sweep.calibration.to_dict(), "rule": outcome_rule(config),
                "success": success_rows(table),
                "elapsed_s": time.perf_counter() - t0, "error": ""}
    except Exception as e:  # one broken variant must not lose the study
        return {"verdicts": {}, "evidence": {}, "calibration": {}, "rule": "", "success": [],
                "elapsed_s": time.perf_counter() - t0, "error": f"{type(e).__name__}: {e}"}


def _run_all(args: list[tuple[Any, ...]], everything: list[Variant], jobs: int,
             done: Callable[[Variant, dict[str, Any]], None]) -> None:
    """Run every variant in `jobs` worker processes; `done` gets each result as it finishes.

    The workers are the sweep's `ProcessExecutor`: they ignore SIGINT and exit
    when the parent is gone; on Ctrl-C or any error here the variants not yet
    started are cancelled and the running workers terminated, so no worker
    outlives the study.
    """
    from sbc_cli.sim.executors import ProcessExecutor, enumerate_unordered

    for k, result in enumerate_unordered(ProcessExecutor(max(1, jobs)), _run_variant, args):
        done(everything[k], result)


def _keep_steps(text: str) -> None:
    from sbc_cli.sim.unit import KeepSteps

    KeepSteps.parse(text)


def _grid(config: Config, intent_levels: Sequence[int],
          autonomy_levels: Sequence[int]) -> tuple[list[int], list[int]]:
    n_i, n_a = len(config.trial.intent_levels_s), len(config.trial.autonomy_levels_m)
    bad = [f"intent {i}" for i in intent_levels if not 0 <= i < n_i] + \
        [f"autonomy {a}" for a in autonomy_levels if not 0 <= a < n_a]
    if bad:
        raise ConfigError(f"levels outside the config: {', '.join(bad)}")
    il, al = sorted({int(i) for i in intent_levels}), sorted({int(a) for a in autonomy_levels})
    if not il or not al:
        raise ConfigError("the grid needs at least one intent and one autonomy level")
    return il, al


def sensitivity(out: str | Path, config: Config | None = None, sets: int | None = None,
                quick: bool = False, jobs: int | None = None, seed: int = 0,
                intent_levels: Sequence[int] = DEFAULT_INTENT_LEVELS,
                autonomy_levels: Sequence[int] = DEFAULT_AUTONOMY_LEVELS,
                variants: Sequence[Variant] | None = None, force: bool = False,
                keep_steps: str = DEFAULT_KEEP_STEPS,
                log: Callable[[str], None] | None = None) -> SensitivityResult:
    """Run the baseline and every variant on the grid; tabulate verdicts and success rates.

    Args:
        out: the study folder (variants/<name>/ for each run, sensitivity.* at the top).
        config: the baseline config (default: the documented defaults).
        sets: sets per condition (default `STUDY_SETS`; `STUDY_QUICK_SETS` with quick).
        quick: `STUDY_QUICK_SETS` sets per condition.
        jobs: variants run in parallel (default one per CPU, `resolve_jobs`).
        seed: the sweep seed, the same for every variant.
        intent_levels, autonomy_levels: the grid (default all six of each).
        variants: the variants (default `default_variants(config)`).
        force: replace an existing study (its tables and variant runs; nothing else in
            the folder: `sbc_cli.files.lifecycle.STUDY`).
        keep_steps: which approaches keep their step records in the variants' logs
            (`simulate`'s option; the metrics and verdicts do not depend on it).
        log: called with one line per finished variant.

    Raises:
        ConfigError: a bad option, level or variant (before any run).
        OutputExistsError: the study exists and not force.
        SbcError: the baseline run failed.
    """
    t_start = time.perf_counter()
    config, sets = resolve_sets(config, sets, quick, STUDY_QUICK_SETS, STUDY_SETS)
    _keep_steps(keep_steps)
    il, al = _grid(config, intent_levels, autonomy_levels)
    conds = [(i, a) for i in il for a in al]
    chosen = list(variants) if variants is not None else default_variants(config)
    _check_variants(chosen, config)
    folder = prepare_output(out, STUDY, force=force)  # after every usage error
    folder.make()
    everything = [Variant(BASELINE, "-", "the documented defaults (or --config)"), *chosen]
    jobs = min(resolve_jobs(jobs), len(everything))
    args = [(json.dumps(dataclasses.asdict(v)), config.to_json(),
             str(folder.path / "variants" / _folder_name(v.name)), sets, seed, conds,
             keep_steps) for v in everything]
    results = _run_variants(folder.path, args, everything, jobs, log)
    study = SensitivityResult(out=folder.path, sets=sets, seed=seed,
                              conditions=[f"i{i}_a{a}" for i, a in conds],
                              baseline=results[BASELINE],
                              variants=[results[v.name] for v in chosen],
                              elapsed_s=time.perf_counter() - t_start, intent_levels=il,
                              autonomy_levels=al, keep_steps=keep_steps, jobs=jobs)
    _write(study)
    return study


def _run_variants(out: Path, args: list[tuple[Any, ...]], everything: list[Variant], jobs: int,
                  log: Callable[[str], None] | None) -> dict[str, VariantResult]:
    """Every variant's result by name (a line per finished one); raises if the baseline
    failed."""
    results: dict[str, VariantResult] = {}

    def done(v: Variant, r: dict[str, Any]) -> None:
        results[v.name] = VariantResult(
            variant=v, folder=out / "variants" / _folder_name(v.name), verdicts=r["verdicts"],
            evidence=r["evidence"], calibration=r["calibration"], elapsed_s=r["elapsed_s"],
            error=r["error"], rule=r["rule"], success=r["success"])
        if log is not None:
            log(f"{v.name}: " + (f"failed: {r['error']}" if r["error"]
                                 else f"done in {r['elapsed_s']:.0f} s"))

    _run_all(args, everything, jobs, done)
    if results[BASELINE].error:
        raise SbcError(f"the baseline run failed: {results[BASELINE].error}")
    return results


def _check_variants(chosen: Sequence[Variant], config: Config) -> None:
    """Usage errors before any run: a name twice (one folder) or a config the variant breaks."""
    folders = [_folder_name(v.name) for v in chosen]
    twice = sorted({f for f in folders if folders.count(f) > 1} | (
        {_folder_name(BASELINE)} & set(folders)))
    if twice:
        raise ConfigError(f"variant folders named twice (or 'baseline'): {', '.join(twice)}")
    for v in chosen:
        v.apply(config)


def _write(study: SensitivityResult) -> None:
    out = study.out
    write_text(out / "sensitivity.json",
               json.dumps(study.to_json(), indent=2, allow_nan=False) + "\n")
    write_text(out / "sensitivity.csv", study.table().to_csv(index=False))
    write_text(out / "sensitivity.md", study.markdown())
    write_text(out / "sensitivity.txt", study.to_text())


def _folder_name(name: str) -> str:
    name = name.replace("%", "pct")
    return "".join(c if c.isalnum() or c in "-_+." else "_" for c in name)
