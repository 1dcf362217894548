"""`sensitivity()`: which findings survive when each key parameter moves.

For each parameter of `default_variants` (D, E, Gamma, A', mu_theta, the
success radius, the time limit and the sigma-estimate reading moved by a
stated amount; the stuck window set to each of `STUCK_WINDOWS`) the config is
changed, a reduced sweep is run
(by default intent L0/L2/L5 x autonomy L0/L2/L5, `DEFAULT_SETS` sets) with
the same seed as the baseline, and every finding is re-evaluated exactly as
`sbc check` does. A finding survives a variant when its verdict equals the
baseline's on the same reduced sweep. Variants run in parallel worker
processes, each writing its own run folder under OUT/variants/. This module
moves config values only; it never changes the simulator or the model.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import json
import multiprocessing as mp
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from sbc_cli import __version__
from sbc_cli.config import Config, config_from_dict
from sbc_cli.errors import ConfigError, OutputExistsError
from sbc_cli.runs.atomic import write_text

__all__ = ["DEFAULT_SETS", "QUICK_SETS", "DEFAULT_INTENT_LEVELS", "DEFAULT_AUTONOMY_LEVELS",
           "Variant", "VariantResult", "SensitivityResult", "default_variants", "sensitivity"]

DEFAULT_SETS = 6
"""Sets per condition of the default study (36 approaches per policy and condition)."""
QUICK_SETS = 1
"""Sets per condition of `--quick`."""
DEFAULT_INTENT_LEVELS: tuple[int, ...] = (0, 2, 5)
DEFAULT_AUTONOMY_LEVELS: tuple[int, ...] = (0, 2, 5)
BASELINE = "baseline"
STUCK_WINDOWS: tuple[float, ...] = (1.0, 2.0, 3.0, 5.0, 7.0, 10.0)
"""Stuck windows (s) of the study: the paper's was "longer than necessary" (docs/world.md)."""


@dataclass(frozen=True)
class Variant:
    """One moved parameter.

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
            data[section].update(kv)
        return config_from_dict(data, where=f"variant {self.name}")


def _pct(base: float, factor: float) -> str:
    return f"{100 * (factor - 1):+.0f} %"


def default_variants(config: Config) -> list[Variant]:
    """The study's variants: ±25 % for the continuous parameters, the alternative reading.

    D moves with E = D^2 / 0.8 (the documented rule that keeps a = 0.2 at sigma_n = 0;
    E = 0.05 is invalid for D = 0.25 m, where E must exceed D^2). E, an open choice,
    moves -15 %, +25 % and +100 %: -25 % (0.0375) would be below D^2 = 0.04 and break
    CIIU7 (a <= 0). The stuck window takes each value of `STUCK_WINDOWS` other than
    the baseline's.
    """
    m, h, t = config.model, config.human, config.trial
    out: list[Variant] = []
    for f in (0.75, 1.25):
        D = round(m.D * f, 6)
        E = round(D * D / 0.8, 6)
        out.append(Variant(f"D{_pct(m.D, f).replace(' ', '')}", "D",
                           f"D = {D:g} m ({_pct(m.D, f)}), E = D^2/0.8 = {E:g}",
                           {"model": {"D": D, "E": E}}))
    for f in (0.85, 1.25, 2.0):
        E = round(m.E * f, 6)
        out.append(Variant(f"E{_pct(m.E, f).replace(' ', '')}", "E",
                           f"E = {E:g} ({_pct(m.E, f)})", {"model": {"E": E}}))
    for f in (0.75, 1.25):
        g = round(m.gamma * f, 6)
        out.append(Variant(f"Gamma{_pct(m.gamma, f).replace(' ', '')}", "Gamma",
                           f"Gamma = {g:g} ({_pct(m.gamma, f)})", {"model": {"gamma": g}}))
    for f in (0.75, 1.25):
        v = round(h.speed * f, 6)
        out.append(Variant(f"A'{_pct(h.speed, f).replace(' ', '')}", "A' (human.speed)",
                           f"A' = {1000 * v:g} mm/s ({_pct(h.speed, f)})",
                           {"human": {"speed": v}}))
    for f in (0.75, 1.25):
        v = round(h.mu_theta_deg * f, 6)
        out.append(Variant(f"mu_theta{_pct(h.mu_theta_deg, f).replace(' ', '')}", "mu_theta",
                           f"mu_theta = {v:g} deg ({_pct(h.mu_theta_deg, f)})",
                           {"human": {"mu_theta_deg": v}}))
    for w in STUCK_WINDOWS:
        if w != t.stuck_window:
            out.append(Variant(f"stuck_window={w:g}s", "stuck window",
                               f"stuck window = {w:g} s (baseline {t.stuck_window:g} s)",
                               {"trial": {"stuck_window": w}}))
    for key, label, unit, scale in (("success_radius", "success radius", "cm", 100.0),
                                    ("time_limit", "time limit", "s", 1.0)):
        base = float(getattr(t, key))
        for f in (0.75, 1.25):
            v = round(base * f, 6)
            out.append(Variant(f"{key}{_pct(base, f).replace(' ', '')}", label,
                               f"{label} = {scale * v:g} {unit} ({_pct(base, f)})",
                               {"trial": {key: v}}))
    other = "per-axis" if config.estimate.reading == "distance" else "distance"
    out.append(Variant(f"reading-{other}", "sigma-estimate reading",
                       f"estimate.reading = {other} (instead of {config.estimate.reading})",
                       {"estimate": {"reading": other}}))
    return out


@dataclass
class VariantResult:
    """One variant's run: its verdicts and key numbers."""

    variant: Variant
    folder: Path
    verdicts: dict[str, str]
    evidence: dict[str, str]
    calibration: dict[str, Any]
    elapsed_s: float
    error: str = ""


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

    def markdown(self) -> str:
        """The table as Markdown; a changed verdict is marked with *."""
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
        lines.append("")
        lines.append("Variants:")
        lines.append("")
        for v in self.variants:
            lines.append(f"- `{v.variant.name}`: {v.variant.change}"
                         + (f" (failed: {v.error})" if v.error else ""))
        return "\n".join(lines) + "\n"

    def to_json(self) -> dict[str, Any]:
        def one(v: VariantResult) -> dict[str, Any]:
            return {"name": v.variant.name, "parameter": v.variant.parameter,
                    "change": v.variant.change, "values": v.variant.values,
                    "folder": str(v.folder), "calibration": v.calibration,
                    "elapsed_s": round(v.elapsed_s, 2), "error": v.error,
                    "verdicts": v.verdicts, "evidence": v.evidence}

        return {"schema": "sbc.sensitivity/1", "tool_version": __version__,
                "out": str(self.out), "sets": self.sets, "seed": self.seed,
                "conditions": self.conditions, "elapsed_s": round(self.elapsed_s, 2),
                "baseline": one(self.baseline), "variants": [one(v) for v in self.variants],
                "survives": {f: "{}/{}".format(*self.survives(f)) for f in self.finding_ids}}

    def to_text(self) -> str:
        t = self.table()
        return (f"sbc sensitivity: {len(self.variants)} variants, {self.sets} set(s) per "
                f"condition, conditions {', '.join(self.conditions)}, seed {self.seed}, "
                f"{self.elapsed_s:.0f} s\n\n" + t.to_string(index=False) + "\n")


def _run_variant(args: tuple[str, str, str, int, int, list[tuple[int, int]]]
                 ) -> dict[str, Any]:
    """Worker: run one variant's reduced sweep and evaluate the findings."""
    variant_json, config_json, folder, sets, seed, conds = args
    t0 = time.perf_counter()
    from sbc_cli.check.evaluate import check
    from sbc_cli.metrics.compute import compute_metrics
    from sbc_cli.sim.design import Condition
    from sbc_cli.sim.sweep import simulate

    spec = json.loads(variant_json)
    variant = Variant(**spec)
    out = Path(folder)
    try:
        config = variant.apply(config_from_dict(json.loads(config_json)))
        sweep = simulate(out, config, sets=sets, seed=seed,
                         conditions=[Condition(i, a) for i, a in conds], jobs=1, force=True)
        res = compute_metrics([out / "logs"], config)
        write_text(out / "metrics.csv", res.approaches.to_csv(index=False))
        result = check(table=res.approaches, config=config)
        write_text(out / "findings.json", result.json_text())
        return {"verdicts": {f.id: f.verdict for f in result.findings},
                "evidence": {f.id: f.evidence for f in result.findings},
                "calibration": sweep.calibration.to_dict(),
                "elapsed_s": time.perf_counter() - t0, "error": ""}
    except Exception as e:  # one broken variant must not lose the study
        return {"verdicts": {}, "evidence": {}, "calibration": {},
                "elapsed_s": time.perf_counter() - t0, "error": f"{type(e).__name__}: {e}"}


def sensitivity(out: str | Path, config: Config | None = None, sets: int | None = None,
                quick: bool = False, jobs: int | None = None, seed: int = 0,
                intent_levels: Sequence[int] = DEFAULT_INTENT_LEVELS,
                autonomy_levels: Sequence[int] = DEFAULT_AUTONOMY_LEVELS,
                variants: Sequence[Variant] | None = None, force: bool = False,
                log: Callable[[str], None] | None = None) -> SensitivityResult:
    """Run the baseline and every variant on a reduced sweep; tabulate the verdicts.

    Args:
        out: the study folder (variants/<name>/ for each run, sensitivity.* at the top).
        config: the baseline config (default: the documented defaults).
        sets: sets per condition (default DEFAULT_SETS; QUICK_SETS with quick).
        quick: QUICK_SETS sets per condition.
        jobs: variants run in parallel (default os.cpu_count()).
        seed: the sweep seed, the same for every variant.
        intent_levels, autonomy_levels: the reduced grid.
        variants: the variants (default `default_variants(config)`).
        force: overwrite an existing study.
        log: called with one line per finished variant.
    """
    t_start = time.perf_counter()
    config = config if config is not None else Config()
    config.validate()
    if sets is None:
        sets = QUICK_SETS if quick else DEFAULT_SETS
    if sets < 1:
        raise ConfigError(f"--sets must be >= 1, got {sets}")
    jobs = jobs if jobs is not None else (os.cpu_count() or 1)
    n_i, n_a = len(config.trial.intent_levels_s), len(config.trial.autonomy_levels_m)
    bad = [f"intent {i}" for i in intent_levels if not 0 <= i < n_i] + \
        [f"autonomy {a}" for a in autonomy_levels if not 0 <= a < n_a]
    if bad:
        raise ConfigError(f"levels outside the config: {', '.join(bad)}")
    conds = [(int(i), int(a)) for i in sorted(set(intent_levels))
             for a in sorted(set(autonomy_levels))]
    out = Path(out)
    if (out / "sensitivity.json").exists() and not force:
        raise OutputExistsError(f"{out / 'sensitivity.json'}: exists; use --force")
    chosen = list(variants) if variants is not None else default_variants(config)
    for v in chosen:
        v.apply(config)  # a variant the config rejects is a usage error, before any run
    everything = [Variant(BASELINE, "-", "the documented defaults (or --config)"), *chosen]
    out.mkdir(parents=True, exist_ok=True)
    args = [(json.dumps(dataclasses.asdict(v)), config.to_json(),
             str(out / "variants" / _folder_name(v.name)), sets, seed, conds)
            for v in everything]
    results: dict[str, VariantResult] = {}
    ctx = mp.get_context("spawn")
    with cf.ProcessPoolExecutor(max_workers=max(1, jobs), mp_context=ctx) as pool:
        futures = {pool.submit(_run_variant, a): v for a, v in zip(args, everything,
                                                                    strict=True)}
        for fut in cf.as_completed(futures):
            v = futures[fut]
            r = fut.result()
            results[v.name] = VariantResult(
                variant=v, folder=out / "variants" / _folder_name(v.name),
                verdicts=r["verdicts"], evidence=r["evidence"], calibration=r["calibration"],
                elapsed_s=r["elapsed_s"], error=r["error"])
            if log is not None:
                log(f"{v.name}: " + (f"failed: {r['error']}" if r["error"]
                                     else f"done in {r['elapsed_s']:.0f} s"))
    base = results[BASELINE]
    if base.error:
        raise ConfigError(f"the baseline run failed: {base.error}")
    study = SensitivityResult(out=out, sets=sets, seed=seed,
                              conditions=[f"i{i}_a{a}" for i, a in conds], baseline=base,
                              variants=[results[v.name] for v in chosen],
                              elapsed_s=time.perf_counter() - t_start)
    write_text(out / "sensitivity.json", json.dumps(study.to_json(), indent=2) + "\n")
    write_text(out / "sensitivity.csv", study.table().to_csv(index=False))
    write_text(out / "sensitivity.md", study.markdown())
    write_text(out / "sensitivity.txt", study.to_text())
    return study


def _folder_name(name: str) -> str:
    name = name.replace("%", "pct")
    return "".join(c if c.isalnum() or c in "-_+." else "_" for c in name)
