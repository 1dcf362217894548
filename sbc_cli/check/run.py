"""`check()`: evaluate the paper's findings on a run folder or metrics tables.

`check` gathers the per-approach table with `sbc_cli.metrics.gather` (a run
folder's current metrics table, else its verified logs; or tables and logs
named directly) and the config (the one given, else the run's manifest,
else the defaults), runs
`sbc_cli.stats.compare.compare` at the config's simulation thresholds and the
2D policy illustration with that config, builds the run's `World` (its
calibration, from the manifest or the table; `sbc_cli.check.construction`),
and evaluates every `Finding` of `sbc_cli.check.simulation`; with experiment
data and no simulation at the experiment's own levels in the inputs, it
runs that small simulation (`sbc_cli.check.levels`). The `CheckResult`
renders itself as a text table, as the JSON of docs/findings.md and as a
section of the HTML report, with the by-construction labels. This module
owns the gathering and the rendering of findings; it must not print or
change what a finding's rule says.
"""

from __future__ import annotations

import dataclasses
import json
import textwrap
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from sbc_cli import __version__
from sbc_cli.check.construction import World, world_for
from sbc_cli.check.experiment import evaluate_experiment_findings
from sbc_cli.check.levels import levels_rows, levels_simulation
from sbc_cli.check.resample import FRAGILE_BELOW, resample_verdicts
from sbc_cli.check.rules import NOT_REPRODUCED, VERDICTS, Finding, FindingResult, Stability
from sbc_cli.check.simulation import FINDINGS, evaluate_findings
from sbc_cli.config import Config
from sbc_cli.errors import SbcError, Status
from sbc_cli.files.questionnaire import find_questionnaires, is_questionnaire
from sbc_cli.metrics.gather import gather
from sbc_cli.sim.illustration import Illustration, run_illustration
from sbc_cli.stats.compare import CompareResult
from sbc_cli.stats.comparisons import comparisons, describe
from sbc_cli.stats.comparisons import simulated_rows as placed_rows
from sbc_cli.stats.experiment import ExperimentData

__all__ = ["JSON_SCHEMA", "CheckError", "CheckResult", "check", "placed_rows"]

JSON_SCHEMA = "sbc.findings/2"
"""The `schema` value of `CheckResult.to_json`; bumped on incompatible changes."""


class CheckError(SbcError):
    """The inputs hold no approach to evaluate the findings on."""


@dataclass
class CheckResult:
    """What `check` returns: one `FindingResult` per finding, with the data's provenance.

    Attributes:
        findings: the results, in the order of `FINDINGS`.
        inputs: the inputs as given.
        skipped: (input, reason) for every input that could not be used.
        incomplete: (run folder, reason) for runs whose manifest plans logs not written.
        files: every file read (logs and tables), so an output never replaces one.
        warnings: notes on the inputs (mixed configs, ignored files, ...).
        n_approaches: rows of the per-approach table with condition levels.
        conditions: condition labels with data ("i0_a2", ...).
        sets: sets per condition as the manifest or the table says ("2", "1-3", "unknown").
        seed: the sweep seed(s), or "unknown".
        config_digest: the config used for the thresholds and the illustration.
        config_source: where that config came from.
        thresholds: the significance thresholds of the compare result.
        correction: the compare result's multiple-testing correction.
        compare: the CompareResult the simulation findings were evaluated on (None
            without simulation data).
        illustration: the Illustration, or None when it was not run.
        experiment: the experiment data the experiment findings were evaluated on, or
            None without any.
        exp_thresholds: the experiment thresholds (stats.exp_thresholds).
        strict: a finding not reproduced is a failure (`sbc check --strict`, `status`).
    """

    findings: list[FindingResult]
    inputs: list[str] = field(default_factory=list)
    skipped: list[tuple[Path, str]] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    incomplete: list[tuple[Path, str]] = field(default_factory=list)
    files: list[Path] = field(default_factory=list)
    n_approaches: int = 0
    conditions: list[str] = field(default_factory=list)
    sets: str = "unknown"
    seed: str = "unknown"
    config_digest: str = ""
    config_source: str = ""
    thresholds: tuple[float, float] = (0.001, 0.01)
    correction: str | None = None
    compare: CompareResult | None = None
    illustration: Illustration | None = None
    experiment: ExperimentData | None = None
    exp_thresholds: tuple[float, float] = (0.01, 0.05)
    resampling: dict[str, Any] = field(default_factory=dict)
    resample_s: float = 0.0
    """Wall seconds the resampling took (not in the JSON, which stays the same run to run)."""
    strict: bool = False

    @property
    def counts(self) -> dict[str, int]:
        """Findings per verdict with "yes" split into `yes_with_evidence` and
        `yes_by_construction` (a yes with no case of evidence); those and the other verdicts
        add up to the findings, `yes` is the two yes together, `fragile` counts the
        verdicts the resampling marks fragile."""
        out = {v: sum(1 for f in self.findings if f.verdict == v) for v in VERDICTS}
        built = sum(1 for f in self.findings if f.verdict == "yes" and f.by_construction)
        out = {"yes": out["yes"], "yes_with_evidence": out["yes"] - built,
               "yes_by_construction": built, **{v: out[v] for v in VERDICTS[1:]}}
        out["fragile"] = len(self.fragile)
        return out

    @property
    def fragile(self) -> list[FindingResult]:
        """The findings whose verdict the resampling of the sets marks fragile."""
        return [f for f in self.findings if f.stability is not None and f.stability.fragile]

    @property
    def by_construction(self) -> list[FindingResult]:
        """The findings whose verdict holds by construction of the model under the config."""
        return [f for f in self.findings if f.by_construction]

    @property
    def not_reproduced(self) -> list[FindingResult]:
        """The findings with verdict "no", "partly" or "untestable" (what --strict fails on)."""
        return [f for f in self.findings if f.verdict in NOT_REPRODUCED]

    @property
    def partial(self) -> bool:
        """True when some inputs were skipped or a run is incomplete (exit code 3)."""
        return bool(self.skipped or self.incomplete)

    @property
    def status(self) -> Status:
        """The inputs skipped, the runs incomplete, the notes, and with `strict` the findings
        not reproduced as one failure."""
        bad = self.not_reproduced if self.strict else []
        failed = [f"--strict: {len(bad)} finding(s) not reproduced: "
                  + ", ".join(f.id for f in bad)] if bad else []
        return Status(list(self.skipped), list(self.incomplete), failed, list(self.warnings))

    def exit_code(self, strict: bool | None = None) -> int:
        """`status`'s exit code (`strict` given: as if checked with or without it): 1 if
        strict and a finding is not reproduced, else 3 if data is missing, else 0."""
        on = self.strict if strict is None else strict
        return dataclasses.replace(self, strict=on).status.exit_code()

    def get(self, finding_id: str) -> FindingResult:
        """The result of one finding by id (KeyError if unknown)."""
        for f in self.findings:
            if f.id == finding_id:
                return f
        raise KeyError(finding_id)

    # -- renderings --------------------------------------------------------------------------

    def to_json(self) -> dict[str, Any]:
        """JSON-ready dict, the schema of docs/findings.md."""
        return {
            "schema": JSON_SCHEMA,
            "tool_version": __version__,
            "inputs": list(self.inputs),
            "skipped_files": [{"file": str(p), "reason": r} for p, r in self.skipped],
            "incomplete": [{"run": str(p), "reason": r} for p, r in self.incomplete],
            "warnings": list(self.warnings),
            "data": {"approaches": int(self.n_approaches), "conditions": list(self.conditions),
                     "sets": self.sets, "seed": self.seed},
            "config_digest": self.config_digest,
            "config_source": self.config_source,
            "significance": {"thresholds": [float(t) for t in self.thresholds],
                             "significant_below": float(self.thresholds[1]),
                             "test": "two-sided Mann-Whitney U",
                             "correction": self.correction},
            "illustration": self.illustration is not None,
            "experiment": self._experiment_json(),
            "counts": self.counts,
            "resampling": self.resampling,
            "strict_fails_on": sorted(NOT_REPRODUCED),
            "reproduced_all": not self.not_reproduced,
            "findings": [f.to_dict() for f in self.findings],
        }

    def _experiment_json(self) -> dict[str, Any] | None:
        ed = self.experiment
        if ed is None:
            return None
        return {"approaches": int(len(ed.rows)), "trials": int(len(ed.trials)),
                "questionnaires": int(len(ed.scores)), "participants": ed.participants,
                "conditions": list(ed.conditions), "policies": list(ed.policies),
                "thresholds": [float(t) for t in self.exp_thresholds]}

    @property
    def experiment_only(self) -> bool:
        """Experiment data and no simulated approach: the header describes the experiment."""
        return self.experiment is not None and not self.n_approaches

    def _experiment_data(self) -> str:
        ed = self.experiment
        assert ed is not None
        return (f"{len(ed.rows)} approaches in {len(ed.trials)} trials of "
                f"{len(ed.participants)} participant(s), {len(ed.scores)} questionnaires, "
                f"conditions {', '.join(ed.conditions) or 'none'}")

    def _experiment_significance(self) -> str:
        t0, t1 = self.exp_thresholds
        return f"significant: p < {t1:g}, highly: p < {t0:g}"

    def experiment_line(self) -> str | None:
        """One line saying what experiment data the experiment findings used."""
        if self.experiment is None:
            return None
        return f"experiment: {self._experiment_data()}; {self._experiment_significance()}"

    def data_text(self) -> str:
        """The data read: the simulated approaches, or the experiment's when there are none."""
        if self.experiment_only:
            # the line every command prints about the experiment data it read
            return f"{describe(pd.DataFrame(), self.experiment)}; no simulated approach"
        return (f"{self.n_approaches} approaches in {len(self.conditions)} conditions, "
                f"{self.sets} set(s) per condition, seed {self.seed}")

    def json_text(self) -> str:
        """`to_json` as indented JSON text with a final newline."""
        return json.dumps(self.to_json(), indent=2, allow_nan=False) + "\n"

    def counts_text(self) -> str:
        """"19 yes with evidence, 2 yes by construction, 9 partly, ..." in report order,
        then what the resampling says (or that it was not run)."""
        c = self.counts
        text = (f"{c['yes_with_evidence']} yes with evidence, {c['yes_by_construction']} yes "
                "by construction, " + ", ".join(f"{c[v]} {v}" for v in VERDICTS[1:]))
        return f"{text}; {self.resampling_text()}"

    def resampling_text(self) -> str:
        """"2 fragile (same verdict in under 90 % of 100 resamples of the sets)", or why
        the verdicts were not resampled."""
        r = self.resampling
        if not r.get("resamples"):
            return f"verdicts not resampled ({r.get('note') or 'opt-in: --resamples N'})"
        return (f"{len(self.fragile)} fragile (the same verdict in under "
                f"{100 * r['threshold']:g} % of {r['resamples']} resamples of the sets)")

    def construction_line(self) -> str:
        """What the by-construction label means here, and which findings carry it."""
        whole = [f.id for f in self.by_construction]
        parts = [f.id for f in self.findings if f.construction and not f.by_construction]
        if not whole and not parts:
            return "by construction: no finding or part of one holds by construction here"
        certain = sum(f.cases.certain for f in self.findings)
        evidence = sum(f.cases.evidence for f in self.findings)
        return (f"by construction: {len(whole)} verdict(s) hold by construction of the model "
                f"under this config and carry no evidence ({', '.join(whole) or 'none'}); "
                f"{len(parts)} more finding(s) have certain cases or parts, shown and left "
                f"out of their verdicts ({', '.join(parts) or 'none'}); over all findings "
                f"{evidence} cases of evidence, {certain} certain")

    def header_lines(self) -> list[str]:
        """The counts, the data read, the significance levels, what holds by construction."""
        strict = ", ".join(v for v in VERDICTS if v in NOT_REPRODUCED)
        if self.experiment_only:
            significance = (f"{self._experiment_significance()} (the experiment thresholds; "
                            "two-sided Mann-Whitney U per condition)")
        else:
            significance = (f"significant: p < {self.thresholds[1]:g} (two-sided Mann-Whitney "
                            f"U, correction {self.correction or 'none'})")
        return [
            f"sbc check: {len(self.findings)} findings: {self.counts_text()}",
            f"data: {self.data_text()}; config {self.config_digest} ({self.config_source})",
            f"{significance}; --strict fails on: {strict}",
            self.construction_line(),
        ]

    def to_text(self, width: int = 100) -> str:
        """The human table: a summary line per finding, then each finding in full."""
        lines = self.header_lines()
        exp_line = self.experiment_line()
        if exp_line and not self.experiment_only:  # else the header's data line says it
            lines.append(exp_line)
        lines += [f"note: {w}" for w in self.warnings]
        lines += [f"skipped: {p}: {r}" for p, r in self.skipped]
        lines += [f"incomplete: {p}: {r}" for p, r in self.incomplete]
        lines.append("")
        idw = max((len(f.id) for f in self.findings), default=2)
        vw = max(len(v) for v in VERDICTS)
        lines.append(f"{'verdict':<{vw}} {'finding':<{idw}}  section")
        for f in self.findings:
            lines.append(f"{f.verdict:<{vw}} {f.id:<{idw}}  {_summary_marks(f)}  "
                         f"{f.section.split('/')[-1]}")
        for f in self.findings:
            lines.append("")
            head = f"{f.verdict}, by construction" if f.by_construction else f.verdict
            lines.append(f"[{head}] {f.id} ({f.section})")
            for label, text in (("paper", f.statement), ("rule", f.rule),
                                ("cases", f.cases_text), ("resampled", _stability_text(f)),
                                ("ours", f.evidence), ("why", f.explanation),
                                *(("construction", c) for c in f.construction)):
                if text:
                    lines.extend(textwrap.wrap(text, width=width, initial_indent=f"  {label}: ",
                                               subsequent_indent=" " * (len(label) + 4)))
        return "\n".join(lines) + "\n"

    def _findings_of(self) -> str:
        if self.experiment_only:
            return "experiment results"
        if self.experiment is not None:
            return "simulation results, policy illustration and experiment results"
        return "simulation results and policy illustration"

    def _data_paragraph(self) -> str:
        if self.experiment_only:
            return f"Data: {self.data_text()}, config {self.config_digest}."
        return (f"Data: {self.n_approaches} approaches, {len(self.conditions)} conditions, "
                f"{self.sets} set(s) per condition, seed {self.seed}, config "
                f"{self.config_digest}.")

    def report_section(self) -> Any:
        """The findings as a `ReportSection` for `render_report(..., sections=[...])`."""
        from sbc_cli.report.render import ReportSection, ReportTable

        rows = [[f.id, f"{f.statement} ({f.section})", f.rule, f.verdict, f.cases_text,
                 _stability_text(f), _construction_cell(f), f.evidence, f.explanation]
                for f in self.findings]
        c = self.counts
        counts = {"yes": c["yes_with_evidence"], "yes by construction": c["yes_by_construction"],
                  **{v: c[v] for v in VERDICTS[1:]}, "fragile": c["fragile"]}
        counts = {k: n for k, n in counts.items() if n}
        return ReportSection(
            id="findings", title="Findings of the paper: reproduced?",
            paragraphs=[
                f"{len(self.findings)} qualitative findings of the paper's "
                f"{self._findings_of()}, each evaluated on this run by sbc check "
                f"({self.counts_text()}).",
                "Verdicts: a claim over a set of cases is \"yes\" when it holds in every case, "
                "\"partly\" when in at least half, \"no\" otherwise; \"most\" claims are "
                "\"yes\" above one half and \"partly\" from one quarter; \"untestable\" "
                "when the run lacks a physical precondition of the finding (the reason "
                "gives the run's numbers; counted as not reproduced); \"n/a\" when the "
                "data needed is absent. \"Significant\" is p < "
                f"{self.thresholds[1]:g} (two-sided Mann-Whitney U), \"the same\" is not "
                "significant. Each row states its rule; docs/findings.md lists them all.",
                "Evidence and certainty: a case is evidence only when the run could have "
                "given the other answer; a case the world's construction fixes (two policies "
                "that are one function, a rate no approach can lower, alpha = 0 at the edge "
                "of shared control; docs/world.md derives which) is certain: shown in its "
                "own column, never counted. A verdict rests on its cases of evidence (the "
                "cases column); a finding with none is yes by construction, counted apart. "
                "The resampled column is the share of resamples of the run's sets that give "
                "the same verdict. " + self.construction_line() + ".",
                self._data_paragraph(),
                *([self.experiment_line() or ""] if self.experiment is not None else []),
            ],
            counts=counts,
            tables=[ReportTable(
                id="table-findings", title="Findings and verdicts",
                caption="Each finding: the paper's statement, our verdict, what holds by "
                        "construction (no evidence), the measured evidence and, where it "
                        "does not reproduce, what did not hold or why it could not be tested.",
                columns=["finding", "the paper (section)", "rule", "verdict", "cases",
                         "resampled", "by construction", "our evidence",
                         "what did not hold"],
                rows=rows, full=True, verdict_column=3)],
            kind="findings")


def _summary_marks(f: FindingResult) -> str:
    """The summary line's "[1 evidence, 35 certain] 97 %" (the resampled share)."""
    c = f.cases
    marks = f"[{c.evidence} evidence, {c.certain} certain]"
    st = f.stability
    if st is not None and st.resamples:
        marks += f" {100 * st.share:3.0f} %" + (" fragile" if st.fragile else "")
    return marks


def _stability_text(f: FindingResult) -> str:
    return "" if f.stability is None else f.stability.text(f.verdict)


def _construction_cell(f: FindingResult) -> str:
    """The report's by-construction cell: the label, then each part with its reason."""
    if not f.construction_label:
        return ""
    return f"{f.construction_label}: " + " | ".join(f.construction)


# --------------------------------------------------------------------------- gathering


def check(inputs: Sequence[str | Path] = (), *, table: pd.DataFrame | None = None,
          config: Config | None = None, compare_result: CompareResult | None = None,
          illustration: Illustration | None = None, run_illus: bool = True,
          findings: Sequence[Finding] = FINDINGS, run_levels: bool = True,
          resamples: int = 0, jobs: int = 1, strict: bool = False) -> CheckResult:
    """Evaluate the paper's findings on run folders, metrics tables or logs.

    Args:
        inputs: run folders (their manifest gives the config; a current metrics.csv
            is read instead of the logs), metrics tables (.csv, .parquet, .json),
            MCAP logs or folders of logs.
        table: a per-approach table to use instead of (or added to) the inputs.
        config: the config (thresholds, illustration); default the first manifest's,
            else the documented defaults.
        compare_result: a compare result of exactly this table, to skip recomputing it.
        illustration: an Illustration to use instead of running it.
        run_illus: run the policy illustration with the config when none is given.
        findings: the findings to evaluate (default: all).
        run_levels: with experiment approaches and no simulated rows at the experiment's
            levels in the inputs, run the small simulation at those levels
            (`sbc_cli.check.levels`, a few seconds) for the comparison with simulations.
        resamples: resamples of the run's sets for each simulation finding's stability
            (`sbc_cli.check.resample`); 0 (the default) makes none.
        jobs: worker processes for the resamples.
        strict: a finding not reproduced is a failure of the result (`CheckResult.status`).

    Returns:
        A CheckResult.

    Raises:
        CheckError: no input gave a simulated approach (condition levels), an experiment
            approach (an experiment condition) or a questionnaire.
        ConfigError: a bad config.
    """
    paths = [Path(p) for p in inputs]
    g = _gather(paths, table, config)
    config, data, skipped, warnings = g.config, g.table, g.skipped, g.warnings
    found = comparisons(data, config, find_questionnaires(paths), simulation=compare_result)
    placed, exp, compare_result = found.simulated, found.experiment, found.simulation
    warnings.extend(exp.warnings)
    skipped.extend(exp.skipped + exp.dropped)
    if placed.empty and exp.empty:
        why = "; ".join(f"{p}: {r}" for p, r in skipped[:5]) or "no rows with intent and " \
            "autonomy levels or an experiment condition, and no questionnaire"
        raise CheckError(f"no simulated or experiment approach to evaluate ({why})")
    other = len(data) - len(placed) - len(exp.rows)
    if other > 0:
        warnings.append(f"{other} row(s) with neither condition levels nor an experiment "
                        "condition ignored")

    results: list[FindingResult] = []
    manifest = g.manifests[0][1] if g.manifests else {}
    resampling: dict[str, Any] = {"resamples": 0, "note": "no simulated approach"}
    resample_s = 0.0
    if not placed.empty and compare_result is not None:
        warnings.extend(compare_result.warnings)
        if illustration is None and run_illus:
            illustration = run_illustration(config)
        results, resampling, resample_s = _simulation_results(
            placed, compare_result, illustration, findings, config, manifest, resamples, jobs)
    if not exp.empty:
        results += [dataclasses.replace(r, stability=Stability(
            0, 0, FRAGILE_BELOW, "experiment findings: not resampled"))
            for r in _experiment_results(exp, config, placed, run_levels, warnings)]
    sets, seeds, conds = _provenance(placed, manifest, config, warnings)
    thresholds = compare_result.thresholds if compare_result is not None else \
        config.stats.sim_thresholds
    return CheckResult(
        findings=results, inputs=[str(p) for p in inputs], skipped=skipped,
        incomplete=g.incomplete, files=g.files,
        warnings=_unique(warnings), n_approaches=len(placed),
        conditions=conds, sets=sets, seed=", ".join(seeds) if seeds else "unknown",
        config_digest=config.digest(), config_source=g.source,
        thresholds=(float(thresholds[0]), float(thresholds[1])),
        correction=compare_result.correction if compare_result is not None else None,
        compare=compare_result, illustration=illustration,
        experiment=exp if not exp.empty else None,
        exp_thresholds=(float(config.stats.exp_thresholds[0]),
                        float(config.stats.exp_thresholds[1])),
        resampling=resampling, resample_s=resample_s, strict=strict)


def _simulation_results(placed: pd.DataFrame, compare_result: CompareResult,
                        illustration: Illustration | None, findings: Sequence[Finding],
                        config: Config, manifest: dict[str, Any], resamples: int, jobs: int
                        ) -> tuple[list[FindingResult], dict[str, Any], float]:
    """The simulation findings on the run's world, with their stability over resamples of
    the sets, the resampling's record and its wall seconds."""
    world = world_for(config, manifest, placed)
    results = evaluate_findings(placed, compare_result, illustration, findings, config, world)
    started = time.perf_counter()
    results, resampling = _resampled(results, placed, findings, config, world, resamples,
                                     int(manifest.get("seed", 0) or 0), jobs)
    return results, resampling, time.perf_counter() - started


def _resampled(results: list[FindingResult], placed: pd.DataFrame, findings: Sequence[Finding],
               config: Config, world: World, resamples: int, seed: int, jobs: int
               ) -> tuple[list[FindingResult], dict[str, Any]]:
    """The results with each simulation finding's stability over resamples of the sets
    (the illustration's findings have none to resample)."""
    shares, run = resample_verdicts(placed, results, findings, config, world, resamples,
                                    seed, jobs)
    needs = {f.id: f.needs for f in findings}
    out = []
    for r in results:
        st = shares.get(r.id)
        if st is None:
            note = ("the illustration is one deterministic run: no sets to resample"
                    if needs.get(r.id) == "illustration" else run.note or "n/a: no data")
            st = Stability(0, 0, run.threshold, note)
        out.append(dataclasses.replace(r, stability=st))
    return out, run.to_dict()


def _experiment_results(exp: ExperimentData, config: Config, placed: pd.DataFrame,
                        run_levels: bool, warnings: list[str]) -> list[FindingResult]:
    """The experiment findings, with a simulation at the experiment's levels when the
    inputs hold none (and there are experiment approaches to compare)."""
    levels = None
    if run_levels and not exp.rows.empty and not levels_rows(placed, config):
        levels = levels_simulation(config)
        if levels.error:
            warnings.append(f"the simulation at the experiment's levels failed: {levels.error}")
    return evaluate_experiment_findings(exp, config, placed, levels=levels)


@dataclass
class _Inputs:
    config: Config
    source: str
    table: pd.DataFrame
    skipped: list[tuple[Path, str]] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    incomplete: list[tuple[Path, str]] = field(default_factory=list)
    manifests: list[tuple[Path, dict[str, Any]]] = field(default_factory=list)
    files: list[Path] = field(default_factory=list)


def _gather(paths: list[Path], table: pd.DataFrame | None, config: Config | None) -> _Inputs:
    """The inputs' rows (questionnaires are left to the experiment part) and the config."""
    frames: list[pd.DataFrame] = []
    out = _Inputs(config=config or Config(), table=pd.DataFrame(),
                  source="the caller" if config is not None else "the documented defaults")
    logs_and_tables = [p for p in paths if not is_questionnaire(p)]
    if logs_and_tables:
        run = gather(logs_and_tables, config)
        out.config, out.source = run.config, run.config_source
        out.skipped.extend(run.skipped)
        out.warnings.extend(run.warnings)
        out.incomplete = list(run.incomplete)
        out.manifests = run.manifests
        out.files = list(run.files)
        if len(run.table):
            frames.append(run.table)
    out.config.validate()
    if table is not None and len(table):
        frames.append(table)
    out.table = pd.concat(frames, ignore_index=True, sort=False) if frames else pd.DataFrame()
    return out


def _provenance(placed: pd.DataFrame, manifest: dict[str, Any], config: Config,
                warnings: list[str]) -> tuple[str, list[str], list[str]]:
    """Sets per condition, seeds and condition labels of the simulation rows."""
    if placed.empty:
        return "unknown", [], []
    conds = sorted({(int(i), int(a)) for i, a in
                    zip(placed["intent_level"], placed["autonomy_level"], strict=True)})
    if "sets" in manifest:
        sets = str(manifest["sets"])
    elif "set" in placed.columns:
        per = placed.groupby(["intent_level", "autonomy_level", "policy"])["set"].nunique()
        lo, hi = int(per.min()), int(per.max())
        sets = str(hi) if lo == hi else f"{lo}-{hi}"
    else:
        sets = "unknown"
    seeds: list[str] = []
    if "seed" in manifest:
        seeds = [str(manifest["seed"])]
    elif "seed" in placed.columns:
        seeds = sorted({str(int(s)) if isinstance(s, float) and s.is_integer() else str(s)
                        for s in placed["seed"].dropna().tolist()})
    n_all = len(config.trial.intent_levels_s) * len(config.trial.autonomy_levels_m)
    if len(conds) < n_all:
        warnings.append(f"only {len(conds)} of {n_all} conditions have data; each finding is "
                        "evaluated on the conditions it needs that are present")
    digests = sorted({str(d) for d in placed.get("config_digest", pd.Series(dtype=str))
                      .dropna().tolist() if str(d)})
    if digests and config.digest() not in digests:
        warnings.append(f"the data's config digest ({', '.join(digests)}) differs from the "
                        f"config used for the illustration ({config.digest()})")
    return sets, seeds, [f"i{i}_a{a}" for i, a in conds]


def _unique(items: list[str]) -> list[str]:
    out: list[str] = []
    for s in items:
        if s not in out:
            out.append(s)
    return out
