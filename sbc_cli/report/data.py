"""The compute step of the report: everything the figures and tables are drawn from.

`compute_report` turns the gathered inputs (`Gathered` of
`sbc_cli.metrics.gather.gather`) into a `ReportData`: the simulation
rows placed on the condition grid and their comparisons at the simulation
thresholds, the provenance the captions state (sets, seed, config digests),
the model inputs of Figs. 1-4 (calibrated sigmas when a manifest has them),
the runs the model figures need (the eye-hand fusion demo, the 2D policy
illustration, the rendered scene) and the experiment part (labels, trials,
questionnaires, comparisons at the experiment thresholds). A failure of one
of those runs is recorded, never raised, so the rest of the report survives.
This module computes; it must not draw, write files or build HTML.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from sbc_cli.config import Config
from sbc_cli.errors import SbcError
from sbc_cli.files.questionnaire import find_questionnaires
from sbc_cli.model.policies import POLICY_LABELS
from sbc_cli.report import figures as figs
from sbc_cli.stats.comparisons import comparisons, simulated_rows
from sbc_cli.stats.experiment import ExperimentData, experiment_analysis

if TYPE_CHECKING:
    from sbc_cli.metrics.gather import Gathered
    from sbc_cli.model.intent import FusionDemo
    from sbc_cli.sim.illustration import Illustration
    from sbc_cli.stats.compare import CompareResult

__all__ = ["REPORT_STREAM", "ReportData", "compute_report", "condition_label", "policy_label",
           "unique_text"]

REPORT_STREAM = 101
"""SeedSequence spawn key of the report's own random stream (Fig. 1's gaze)."""


def condition_label(i: int, a: int) -> str:
    """The label of a simulation condition, e.g. "i2_a3"."""
    return f"i{i}_a{a}"


def policy_label(p: str) -> str:
    """The paper's name of a policy (the name itself for a plug-in)."""
    return POLICY_LABELS.get(p, p)


def unique_text(values: Any) -> list[str]:
    """The distinct non-empty values as text, in order of first appearance."""
    out = []
    for v in values:
        if v is None or v is pd.NA or (isinstance(v, float) and math.isnan(v)):
            continue
        s = str(v)
        if s and s not in out:
            out.append(s)
    return out


@dataclass
class ReportData:
    """What the figures, tables and sections are made from (see the module docstring)."""

    run: Gathered
    config: Config
    config_source: str
    table: pd.DataFrame
    placed: pd.DataFrame
    policies: list[str]
    conds: list[tuple[int, int]]
    n_i: int
    n_a: int
    manifest: dict[str, Any]
    seed_text: str
    sets_text: str
    rng_seed: int
    data_digests: list[str]
    warnings: list[str] = field(default_factory=list)
    failures: list[str] = field(default_factory=list)
    cmp: CompareResult | None = None
    sigma_n: list[float] | None = None
    sigma_a: list[float] = field(default_factory=list)
    sigma_a_calibrated: bool = False
    demo: FusionDemo | None = None
    illustration: Illustration | None = None
    scene_image: np.ndarray | None = None
    experiment: ExperimentData | None = None

    @property
    def shows_world(self) -> bool:
        """The simulated world (scene, policy illustration) belongs in the report: there is
        simulated data, or no experiment data either."""
        return bool(len(self.placed)) or self.experiment is None

    @property
    def condition_meanings(self) -> dict[str, str]:
        """Experiment label -> "5 s wrong target, 1 cm offset" where every row of the label
        carries one wrong-target period and one offset (the data's, never assumed)."""
        ed = self.experiment
        if ed is None or not len(ed.rows) or not {"intent_tau_s", "autonomy_offset_m"} <= set(
                ed.rows.columns):
            return {}
        out = {}
        for label, g in ed.rows.groupby("condition", sort=False):
            tau = pd.to_numeric(g["intent_tau_s"], errors="coerce")
            off = pd.to_numeric(g["autonomy_offset_m"], errors="coerce")
            if tau.notna().all() and off.notna().all() and tau.nunique() == off.nunique() == 1:
                out[str(label)] = (f"{float(tau.iloc[0]):g} s wrong target, "
                                   f"{100 * float(off.iloc[0]):g} cm offset")
        return out

    @property
    def shows_model(self) -> bool:
        """The paper's model figures belong in the report: with the simulated world, or when
        experiment data carries the paper's condition parameters."""
        ex = self.config.experiment
        paper = {f"{t:g} s wrong target, {100 * o:g} cm offset"
                 for t, o in zip(ex.condition_intent_s, ex.condition_autonomy_m, strict=True)}
        return self.shows_world or bool(set(self.condition_meanings.values()) & paper)

    @property
    def digest(self) -> str:
        """The digest of the config the model figures use."""
        return self.config.digest()

    @property
    def unplaced(self) -> int:
        """Rows neither on the simulation grid nor in the experiment part."""
        n_exp = len(self.experiment.rows) if self.experiment is not None else 0
        return len(self.table) - len(self.placed) - n_exp

    @property
    def data_provenance(self) -> str:
        """The caption line saying which simulation data a figure shows."""
        pols = ", ".join(policy_label(p) for p in self.policies)
        return (f"Data: {len(self.placed)} simulated approaches of {len(self.policies)} "
                f"polic{'y' if len(self.policies) == 1 else 'ies'} ({pols}) in "
                f"{len(self.conds)} of {self.n_i * self.n_a} conditions; {self.sets_text} "
                f"set(s) per condition; seed {self.seed_text}; data config "
                f"{', '.join(self.data_digests) or 'unknown'}.")

    @property
    def model_provenance(self) -> str:
        """The caption line of the figures computed from the model alone."""
        m = self.config.model
        return (f"Computed from the model with config {self.digest} (D = {m.D:g} m, "
                f"E = {m.E:g}, \u0393 = {m.gamma:g}); no run data.")


def _provenance(table: pd.DataFrame, placed: pd.DataFrame, manifest: dict[str, Any]
                ) -> tuple[str, str, int]:
    """(seed text, sets-per-condition text, seed of the report's own stream)."""
    seeds = [str(manifest["seed"])] if "seed" in manifest else \
        unique_text(table["seed"]) if "seed" in table else []
    if "sets" in manifest:
        sets_text = str(manifest["sets"])
    elif "set" in placed and len(placed):
        per = placed.groupby(["intent_level", "autonomy_level", "policy"])["set"].nunique()
        lo, hi = int(per.min()), int(per.max())
        sets_text = str(hi) if lo == hi else f"{lo}\u2013{hi}"
    else:
        sets_text = "unknown"
    try:
        rng_seed = int(seeds[0]) if seeds else 0
    except ValueError:
        rng_seed = 0
    return (", ".join(seeds) if seeds else "unknown"), sets_text, rng_seed


def _digests(table: pd.DataFrame, config: Config, source: str, warnings: list[str]
             ) -> list[str]:
    data_digests = unique_text(table["config_digest"]) if "config_digest" in table else []
    if len(data_digests) > 1:
        warnings.append(f"the data mixes {len(data_digests)} configs (digests "
                        f"{', '.join(data_digests)})")
    if data_digests and config.digest() not in data_digests:
        warnings.append(f"the data was produced with config {', '.join(data_digests)}, the "
                        f"model figures use config {config.digest()} ({source})")
    return data_digests


def _statistics(d: ReportData, questionnaires: Sequence[Path],
                simulation: CompareResult | None = None) -> None:
    """The comparisons of both parts (`comparisons`, as sbc compare and check make them;
    `simulation`: the simulation part, made already)."""
    try:
        found = comparisons(d.table, d.config, questionnaires, simulation=simulation)
        d.cmp, exp = found.simulation, found.experiment
        d.warnings.extend(found.warnings)
    except SbcError as e:  # a bad column must not lose the rest of the report
        d.failures.append(f"the comparisons could not be computed: {e}")
        exp = experiment_analysis(d.table, d.config, questionnaires)
    d.warnings.extend(exp.warnings)
    d.experiment = exp if not exp.empty else None


def _sigmas(d: ReportData) -> None:
    """Figs. 2-3: the sweep's calibrated sigmas when its manifest has them."""
    cal = d.manifest.get("calibration") if isinstance(d.manifest.get("calibration"), dict) \
        else None
    if cal and isinstance(cal.get("sigma_n"), list):
        d.sigma_n = [float(v) for v in cal["sigma_n"]]
    if cal and isinstance(cal.get("sigma_a"), list):
        d.sigma_a = [float(v) for v in cal["sigma_a"]]
        d.sigma_a_calibrated = True
    else:
        root3 = math.sqrt(3.0) if d.config.estimate.reading == "per-axis" else 1.0
        d.sigma_a = [v / root3 for v in d.config.trial.autonomy_levels_m]


def _runs(d: ReportData) -> None:
    """The model figures' own runs: fusion demo, policy illustration, scene image (only
    those the report shows, `shows_model` and `shows_world`)."""
    from sbc_cli.model.intent import fusion_demo
    from sbc_cli.sim.design import stream
    from sbc_cli.sim.illustration import run_illustration

    c = d.config
    if d.shows_model:
        try:
            d.demo = fusion_demo(stream(d.rng_seed, REPORT_STREAM))
        except Exception as e:  # one failed run must not lose the rest of the report
            d.failures.append(f"the eye-hand fusion demo (Fig. 1) could not be run: {e}")
    if not d.shows_world:
        return
    try:
        d.illustration = run_illustration(c)
    except Exception as e:
        d.failures.append(f"the policy illustration (Figs. 6, 15) could not be run: {e}")
    try:
        from sbc_cli.scene.mico import MicoScene

        scene = MicoScene(c.scene, mode=c.trial.mode, dt=c.dt,
                          substeps=c.trial.dynamic_substeps)
        try:
            scene.reset_home()
            d.scene_image = scene.render(720, 540)
        finally:
            scene.close()
    except Exception as e:
        d.failures.append(f"Fig. 7a (The simulated scene) could not be drawn: "
                          f"{type(e).__name__}: {e}")


def compute_report(run: Gathered, config: Config, config_source: str,
                   inputs: Sequence[Path], compare: CompareResult | None = None) -> ReportData:
    """Everything the report shows, from the gathered inputs and the config (and the
    simulation comparison of exactly `run.table`'s simulated rows, when made already)."""
    table = run.table
    placed = simulated_rows(table)
    conds = sorted({(int(i), int(a)) for i, a in
                    zip(placed["intent_level"], placed["autonomy_level"], strict=True)}) \
        if len(placed) else []  # a lab's own table may have no level columns at all
    n_i = max(len(config.trial.intent_levels_s), max((c[0] for c in conds), default=-1) + 1)
    n_a = max(len(config.trial.autonomy_levels_m), max((c[1] for c in conds), default=-1) + 1)
    manifest = run.manifests[0][1] if run.manifests else {}
    seed_text, sets_text, rng_seed = _provenance(table, placed, manifest)
    warnings = list(run.warnings)
    policies = figs.policy_order(unique_text(placed["policy"])) if "policy" in placed else []
    d = ReportData(run=run, config=config, config_source=config_source, table=table,
                   placed=placed, policies=policies, conds=conds, n_i=n_i, n_a=n_a,
                   manifest=manifest, seed_text=seed_text, sets_text=sets_text,
                   rng_seed=rng_seed, data_digests=_digests(table, config, config_source,
                                                            warnings),
                   warnings=warnings)
    _statistics(d, find_questionnaires(inputs), compare)
    _sigmas(d)
    _runs(d)
    return d
