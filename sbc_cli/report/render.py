"""`render_report`: one self-contained HTML report of a run (docs/model.md §6).

It gathers the data with `sbc_cli.runs.gather` (a run folder's verified
logs or its current metrics table, or tables and logs named directly), runs `sbc_cli.stats.compare`,
draws every figure of `sbc_cli.report.figures` as an inline PNG, and renders
the jinja2 templates of the package `sbc_cli.templates` (the top-level
`templates/` folder, shipped in the wheel) with autoescape on, so text from
the inputs (file names, policy names, participant ids) is always escaped.
The output has no network reference at all: CSS is inlined, images are
`data:` URIs, and a Content-Security-Policy forbids loading anything else.
It is written atomically and never over an existing file without `force`.

Extension point: `render_report(..., sections=[ReportSection(...)])` adds
sections (a later `sbc check` adds its findings this way) after the
results and before the configuration; they go through the same escaping
templates. This module owns the HTML; it must
not compute statistics (compare does) or draw (figures does).
"""

from __future__ import annotations

import base64
import json
import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import jinja2
import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from sbc_cli import __version__
from sbc_cli.config import Config
from sbc_cli.errors import SbcError
from sbc_cli.model.policies import BUILTIN_POLICIES, POLICY_LABELS, REFERENCE_POLICY
from sbc_cli.report import figures as figs
from sbc_cli.runs.atomic import check_outputs, refuse_inputs, write_text
from sbc_cli.runs.formats import output_format
from sbc_cli.runs.gather import gather

__all__ = [
    "ReportError",
    "ReportFigure",
    "ReportTable",
    "ReportSection",
    "ReportResult",
    "render_report",
    "config_toml",
]

_REPORT_STREAM = 101
"""SeedSequence spawn key of the report's own random stream (Fig. 1's gaze)."""

_MARKER_SYMBOLS = {"dot": "\u25cf", "circle": "\u25cb", "cross": "\u00d7", "none": "\u2013"}


class ReportError(SbcError):
    """The inputs hold nothing a report can be made of."""


# --------------------------------------------------------------------------- content types


@dataclass
class ReportFigure:
    """One figure of the report: an inline PNG with its caption and alt text."""

    id: str
    number: str
    title: str
    caption: str
    provenance: str
    alt: str
    png: bytes
    width: int
    height: int

    @property
    def data_uri(self) -> str:
        """The PNG as a `data:` URI (the report never links to a file)."""
        return "data:image/png;base64," + base64.b64encode(self.png).decode("ascii")


@dataclass
class ReportTable:
    """A table of text cells; `title` names it in the contents, `numeric` right-aligns."""

    id: str
    title: str
    caption: str
    columns: list[str]
    rows: list[list[str]]
    numeric: list[bool] = field(default_factory=list)

    def __post_init__(self) -> None:
        if not self.numeric:
            self.numeric = [False] * len(self.columns)


@dataclass
class ReportSection:
    """A section of the report; also the extension point for extra sections.

    Every field is plain text (escaped by the templates) or one of the
    content types above, so an extra section cannot inject markup.

    Attributes:
        id: anchor id (made unique and safe by `render_report`).
        title: heading, also listed in the table of contents.
        paragraphs: text paragraphs.
        items: a bullet list.
        figures: figures, each with caption and alt text.
        tables: tables.
        pre: preformatted text (e.g. the config).
        notes: small print after everything else.
        kind: a CSS hook ("missing", "config", "extra", ...).
    """

    id: str
    title: str
    paragraphs: list[str] = field(default_factory=list)
    items: list[str] = field(default_factory=list)
    figures: list[ReportFigure] = field(default_factory=list)
    tables: list[ReportTable] = field(default_factory=list)
    pre: str | None = None
    notes: list[str] = field(default_factory=list)
    kind: str = ""


@dataclass
class ReportResult:
    """What `render_report` did.

    Attributes:
        out: the HTML file written.
        title: the report's title.
        sections: every section, in report order (figures inside).
        missing: the "what is missing" items.
        skipped: (input, reason) for every input that could not be used.
        warnings: notes on inputs that were ignored or data that does not fit.
        n_approaches: rows of the per-approach table the report shows.
        conditions: condition labels with data (e.g. "i0_a2").
        policies: policies with data, paper order first.
        seed, sets, config_digest: the data's provenance as the captions state it.
        compare: the `CompareResult` used, or None when there was nothing to compare.
        missing_logs: logs a manifest planned that are not on disk.
    """

    out: Path
    title: str
    sections: list[ReportSection]
    missing: list[str]
    skipped: list[tuple[Path, str]]
    warnings: list[str]
    n_approaches: int
    conditions: list[str]
    policies: list[str]
    seed: str
    sets: str
    config_digest: str
    compare: Any = None
    missing_logs: list[str] = field(default_factory=list)

    @property
    def figures(self) -> list[ReportFigure]:
        """Every figure of the report, in order."""
        return [f for s in self.sections for f in s.figures]

    @property
    def partial(self) -> bool:
        """True when inputs were skipped or planned logs are missing (the CLI's exit 3)."""
        return bool(self.skipped or self.missing_logs)


# --------------------------------------------------------------------------- helpers


def config_toml(config: Config) -> str:
    """The config as TOML that `load_config` reads back to the same config."""
    lines: list[str] = []

    def value(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (int, float)):
            return repr(v)
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(value(x) for x in v) + "]"
        raise TypeError(f"cannot write {type(v).__name__} as TOML")

    for section, values in config.to_dict().items():
        if lines:
            lines.append("")
        lines.append(f"[{section}]")
        for key, v in values.items():
            lines.append(f"{key} = {value(v)}")
    return "\n".join(lines) + "\n"


def _slug(text: str) -> str:
    s = re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-")
    return s or "section"


def _fmt(v: Any, spec: str = ".3g") -> str:
    if v is None or v is pd.NA:
        return "\u2013"
    if isinstance(v, (float, np.floating)):
        return "\u2013" if not math.isfinite(float(v)) else format(float(v), spec)
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    return str(v)


def _levels_series(table: pd.DataFrame, col: str) -> pd.Series:
    if col not in table.columns:
        return pd.Series(np.nan, index=table.index)
    return pd.to_numeric(table[col], errors="coerce")


def _condition_label(i: int, a: int) -> str:
    return f"i{i}_a{a}"


def _summarise(values: list[str], limit: int = 12) -> str:
    if len(values) <= limit:
        return ", ".join(values)
    return ", ".join(values[:limit]) + f", \u2026 ({len(values) - limit} more)"


def _policy_label(p: str) -> str:
    return POLICY_LABELS.get(p, p)


# --------------------------------------------------------------------------- render


def _environment() -> jinja2.Environment:
    root = resources.files("sbc_cli.templates")

    def load(name: str) -> str | None:
        res = root.joinpath(name)
        return res.read_text(encoding="utf-8") if res.is_file() else None

    return jinja2.Environment(loader=jinja2.FunctionLoader(load), autoescape=True,
                              undefined=jinja2.StrictUndefined, trim_blocks=True,
                              lstrip_blocks=True, keep_trailing_newline=True)


def _figure(fid: str, number: str, title: str, caption: str, provenance: str, alt: str,
            make: Callable[[], Figure], failures: list[str], dpi: int = 100
            ) -> ReportFigure | None:
    try:
        fig = make()
        png, w, h = figs.figure_png(fig, dpi=dpi)
    except Exception as e:  # one broken figure must not lose the rest of the report
        failures.append(f"{number} ({title}) could not be drawn: {type(e).__name__}: {e}")
        return None
    return ReportFigure(id=fid, number=number, title=title, caption=caption,
                        provenance=provenance, alt=alt, png=png, width=w, height=h)


def _success_table(cmp: Any, table: pd.DataFrame) -> ReportTable:
    cols = ["intent", "autonomy", "policy", "approaches", "successes", "success rate",
            "95 % CI"]
    rows: list[list[str]] = []
    if cmp is not None and len(cmp.success):
        for r in cmp.success.to_dict(orient="records"):
            ci = f"{_fmt(100 * r['ci_low'], '.1f')}\u2013{_fmt(100 * r['ci_high'], '.1f')} %" \
                if r["n"] else "\u2013"
            rows.append([_fmt(r.get("intent_level")), _fmt(r.get("autonomy_level")),
                         _policy_label(str(r["policy"])), _fmt(r["n"]), _fmt(r["successes"]),
                         f"{_fmt(100 * r['rate'], '.1f')} %" if r["n"] else "\u2013", ci])
    return ReportTable(id="table-success", title="Success rates",
                       caption="Success rate per condition and policy (recomputed from the "
                       "logs: the tip within the success radius of the true bolt), with the "
                       "95 % Wilson interval; intent and autonomy are level indices.",
                       columns=cols, rows=rows,
                       numeric=[True, True, False, True, True, True, True])


def _tests_table(cmp: Any) -> ReportTable:
    adjusted = cmp is not None and cmp.correction is not None
    cols = ["intent", "autonomy", "measure", "policy", "n", "n ref", "median", "median ref",
            "U", "p", *(["p adj."] if adjusted else []), "r", "marker"]
    rows: list[list[str]] = []
    if cmp is not None and len(cmp.tests):
        for r in cmp.tests.to_dict(orient="records"):
            rows.append([_fmt(r.get("intent_level")), _fmt(r.get("autonomy_level")),
                         str(r["measure"]).replace("_", " "), _policy_label(str(r["policy"])),
                         _fmt(r["n_policy"]), _fmt(r["n_reference"]),
                         _fmt(r["median_policy"], ".4g"), _fmt(r["median_reference"], ".4g"),
                         _fmt(r["U"], ".6g"), _fmt(r["p"], ".3g"),
                         *([_fmt(r["p_adjusted"], ".3g")] if adjusted else []),
                         _fmt(r["effect_size"], ".3f"),
                         f"{_MARKER_SYMBOLS.get(str(r['marker']), '')} {r['marker']}"])
    t0, t1 = cmp.thresholds if cmp is not None else (math.nan, math.nan)
    reference = _policy_label(cmp.reference) if cmp is not None else "bell-shaped"
    correction = (f"{cmp.correction} correction across the table, markers from p adj."
                  if adjusted else "no multiple-comparison correction")
    return ReportTable(
        id="table-tests", title=f"Comparisons with the {reference} policy",
        caption=f"Two-sided Mann-Whitney U of each policy against the {reference} one "
                f"(\"ref\") per condition and measure (completion time over successes only). "
                f"Marker: \u25cf p < {t0:g}, \u25cb p < {t1:g}, \u00d7 otherwise, \u2013 no "
                f"test possible; {correction}. r: rank-biserial effect size "
                f"1 \u2212 2U/(n n_ref), positive when the policy's values tend to be smaller. "
                f"Intent and autonomy are level indices.",
        columns=cols, rows=rows,
        numeric=[True, True, False, False, *([True] * (len(cols) - 5)), False])


def _unique_text(values: Any) -> list[str]:
    out = []
    for v in values:
        if v is None or v is pd.NA or (isinstance(v, float) and math.isnan(v)):
            continue
        s = str(v)
        if s and s not in out:
            out.append(s)
    return out


def render_report(inputs: list[Path], out: Path, config: Config | None = None,
                  force: bool = False, title: str | None = None, *,
                  sections: Sequence[ReportSection] = ()) -> ReportResult:
    """Render the HTML report of runs, logs or metrics tables.

    Args:
        inputs: run folders (manifest.json, logs and/or a metrics table), MCAP logs,
            metrics tables (.csv, .parquet, .json).
        out: the HTML file to write (atomically).
        config: the config for the model figures and for computing metrics from
            logs; default the first manifest's, else the documented defaults.
        force: overwrite an existing `out`.
        title: the report title; default names the inputs.
        sections: extra sections (the extension point, e.g. `sbc check` findings),
            placed after the results and before the configuration.

    Returns:
        A ReportResult; `skipped` lists the inputs that could not be used.

    Raises:
        OutputExistsError: `out` exists and not force, or it is one of the inputs.
        OutputError: `out` cannot be written.
        ReportError: no input gave any data.
        NoInputError: no input exists.
        ConfigError: a bad config, or an --out extension that is not .html.
    """
    out = Path(out)
    output_format(out, ("html",), default="html")
    check_outputs([out], force, inputs)
    if not inputs:
        raise ReportError("no inputs given")
    run = gather(inputs, config)
    refuse_inputs([out], run.files)
    config, config_source = run.config, run.config_source
    table = run.table
    if table.empty:
        reasons = "; ".join(f"{p}: {r}" for p, r in run.skipped[:5]) or "nothing found"
        raise ReportError(f"no approach could be read from the inputs ({reasons})")
    digest = config.digest()
    warnings = list(run.warnings)
    failures: list[str] = []

    # -- provenance -------------------------------------------------------------------------
    il, al = _levels_series(table, "intent_level"), _levels_series(table, "autonomy_level")
    placed = table.loc[il.notna() & al.notna()].copy()
    placed["intent_level"] = il[placed.index].astype(int)
    placed["autonomy_level"] = al[placed.index].astype(int)
    unplaced = len(table) - len(placed)
    policies = figs.policy_order(_unique_text(table["policy"])) if "policy" in table else []
    conds = sorted({(int(i), int(a)) for i, a in
                    zip(placed["intent_level"], placed["autonomy_level"], strict=True)})
    n_i = max(len(config.trial.intent_levels_s), max((c[0] for c in conds), default=-1) + 1)
    n_a = max(len(config.trial.autonomy_levels_m), max((c[1] for c in conds), default=-1) + 1)
    manifest = run.manifests[0][1] if run.manifests else {}
    seeds = [str(manifest["seed"])] if "seed" in manifest else \
        _unique_text(table["seed"]) if "seed" in table else []
    seed_text = ", ".join(seeds) if seeds else "unknown"
    if "sets" in manifest:
        sets_text = str(manifest["sets"])
    elif "set" in placed and len(placed):
        per = placed.groupby(["intent_level", "autonomy_level", "policy"])["set"].nunique()
        lo, hi = int(per.min()), int(per.max())
        sets_text = str(hi) if lo == hi else f"{lo}\u2013{hi}"
    else:
        sets_text = "unknown"
    data_digests = _unique_text(table["config_digest"]) if "config_digest" in table else []
    if len(data_digests) > 1:
        warnings.append(f"the data mixes {len(data_digests)} configs (digests "
                        f"{', '.join(data_digests)})")
    if data_digests and digest not in data_digests:
        warnings.append(f"the data was produced with config {', '.join(data_digests)}, the "
                        f"model figures use config {digest} ({config_source})")
    try:
        rng_seed = int(seeds[0]) if seeds else 0
    except ValueError:
        rng_seed = 0
    data_prov = (f"Data: {len(table)} approaches of {len(policies)} "
                 f"polic{'y' if len(policies) == 1 else 'ies'} "
                 f"({', '.join(_policy_label(p) for p in policies)}) in {len(conds)} of "
                 f"{n_i * n_a} conditions; {sets_text} set(s) per condition; seed {seed_text}; "
                 f"data config {', '.join(data_digests) or 'unknown'}.")
    model_prov = (f"Computed from the model with config {digest} (D = {config.model.D:g} m, "
                  f"E = {config.model.E:g}, \u0393 = {config.model.gamma:g}); no run data.")

    # -- statistics --------------------------------------------------------------------------
    cmp = None
    if len(placed) and "policy" in placed:
        from sbc_cli.stats.compare import compare

        try:
            cmp = compare(placed, thresholds=config.stats.sim_thresholds)
            warnings.extend(cmp.warnings)
        except SbcError as e:
            failures.append(f"the comparisons could not be computed: {e}")
    tests = cmp.tests if cmp is not None else None

    # -- figures -----------------------------------------------------------------------------
    t0, t1 = config.stats.sim_thresholds
    min_box = config.stats.min_success_for_box
    model: list[ReportFigure | None] = []
    cal = manifest.get("calibration") if isinstance(manifest.get("calibration"), dict) else None
    sig_n = list(cal["sigma_n"]) if cal and isinstance(cal.get("sigma_n"), list) else None
    sig_a = list(cal["sigma_a"]) if cal and isinstance(cal.get("sigma_a"), list) else None
    if sig_a is None:
        root3 = math.sqrt(3.0) if config.estimate.reading == "per-axis" else 1.0
        sig_a = [v / root3 for v in config.trial.autonomy_levels_m]
        sig_a_src = (f"the config's autonomy offsets read as sigma_a ({config.estimate.reading}"
                     f" reading); no calibration in the inputs")
    else:
        sig_a_src = f"the sweep's calibrated sigma_a per autonomy level (seed {seed_text})"

    from sbc_cli.model.intent import fusion_demo
    from sbc_cli.sim.design import stream

    demo = fusion_demo(stream(rng_seed, _REPORT_STREAM))
    settle = {"eye": demo.eye_settle, "hand": demo.hand_settle, "fused": demo.fused_settle}
    settle_txt = ", ".join(f"{k} {demo.t[v]:.2f} s" if v is not None else f"{k} never"
                           for k, v in settle.items())
    model.append(_figure(
        "fig1", "Fig. 1", "Eye-hand fusion for intent inference",
        "Three possible targets (circles with a cross), the measured gaze points (green dots) "
        "and the end-effector trajectory (blue: solid until the fused posterior's argmax "
        "settles on the true target T, dashed after). The eye alone is drawn to T_e, the "
        "hand alone to T_h; the fusion p(T|E) p(T|L) settles on T earlier than either: "
        f"argmax on T from {settle_txt}.",
        f"Computed by sbc_cli.model.intent.fusion_demo (IntentTracker, default gaze and hand "
        f"models, 20 Hz) with the gaze drawn from the report stream of seed {rng_seed}.",
        f"Plan view of three targets with gaze points and a trajectory that passes T_h, and "
        f"posteriors over time; argmax on the true target from {settle_txt}.",
        lambda: figs.fig1_fusion(demo), failures))

    if sig_n is not None:
        n_labels = [f"L{k}" for k in range(len(sig_n))]
        n_src = f"the sweep's calibrated sigma_n per intent level (seed {seed_text})"
    else:
        n_labels = None
        n_src = "five values from 0 to D; no calibration in the inputs"
    model.append(_figure(
        "fig2", "Fig. 2", "Intent confidence for several sigma_n",
        "conf_in(d) = erf((1 \u2212 d/D)/a), a = 1 \u2212 (sigma_n \u2212 D)\u00b2/E (CIIU6-7), "
        f"against the distance to the nominal target, for {n_src}. A smaller sigma_n rises "
        "faster; beyond D the robot does not contribute.",
        model_prov,
        "Curves of intent confidence falling from near 1 at the target to 0 at D, steeper "
        "for smaller sigma_n.",
        lambda: figs.fig2_conf_in(config, sig_n, n_labels), failures))
    model.append(_figure(
        "fig3", "Fig. 3", "Autonomy confidence for several sigma_a",
        "conf_au(d) = erf(d erfinv(\u0393)/sigma_a) (CAU11-12 in docs/model.md \u00a71's unit-safe "
        f"form) for {sig_a_src}, and an extremely large sigma_a (M). Within sigma_a of the "
        f"target the confidence is below \u0393 = {config.model.gamma:g} (dots mark "
        "conf_au(sigma_a) = \u0393).",
        model_prov,
        f"Curves of autonomy confidence rising from 0 at the target, crossing Gamma = "
        f"{config.model.gamma:g} at d = sigma_a; the M curve stays at 0.",
        lambda: figs.fig3_conf_au(config, sig_a, [f"L{k}" for k in range(len(sig_a))]),
        failures))
    est = figs.fig4_estimates(config)
    lo_e, hi_e = est[("low", "low")], est[("high", "high")]
    model.append(_figure(
        "fig4", "Fig. 4", "Arbitration weight for low and high confidences",
        "alpha of the positive (conf_in, green), negative (conf_au, blue) and bell-shaped "
        "(conf_in \u00b7 conf_au, red) policies when both confidences are low "
        f"(sigma_n = {100 * lo_e.sigma_n:.3g} cm, sigma_a = {100 * lo_e.sigma_a:.3g} cm) and "
        f"when both are high (sigma_n = {100 * hi_e.sigma_n:.3g} cm, sigma_a = "
        f"{100 * hi_e.sigma_a:.3g} cm); (c) the bell-shaped alpha for the four combinations, "
        "both low green and both high blue as in the paper.",
        model_prov,
        "Three panels of alpha against distance: the bell-shaped weight is a hump that is "
        "tall when both confidences are high and low when both are low.",
        lambda: figs.fig4_alpha(config), failures))

    from sbc_cli.sim.illustration import run_illustration

    illus = None
    try:
        illus = run_illustration(config)
    except Exception as e:
        failures.append(f"the policy illustration (Figs. 6, 15) could not be run: {e}")
    if illus is not None and REFERENCE_POLICY in illus.runs:
        st = figs.fig6_step(illus)
        model.append(_figure(
            "fig6", "Fig. 6", "Helpfulness and friendliness of one step",
            "The vectors of one control step of the bell-shaped policy in the policy "
            f"illustration, {1000 * st['distance']:.0f} mm from the true target T: human input "
            "x_t, robot input y_t (toward the nominal target T_n), final command m_t and v_cT "
            "(end effector c to T), with proj_y v_cT. H_t = alpha cos(y_t, v_cT) = "
            f"{st['H']:.3f} and F_t = cos(x_t, m_t) = {st['F']:.3f} (alpha = "
            f"{st['alpha']:.3f}), computed by sbc_cli.metrics.measures.",
            f"Step {st['index']} (t = {st['t']:.2f} s) of run_illustration with config "
            f"{digest}; no run data.",
            f"Vector diagram at one step: H = {st['H']:.3f}, F = {st['F']:.3f}.",
            lambda: figs.fig6_vectors(illus), failures))

    def scene_image() -> Figure:
        from sbc_cli.scene.mico import MicoScene

        scene = MicoScene(config.scene, mode=config.trial.mode, dt=config.dt,
                          substeps=config.trial.dynamic_substeps)
        try:
            scene.reset_home()
            image = scene.render(720, 540)
        finally:
            scene.close()
        return figs.fig7a_scene(image)

    model.append(_figure(
        "fig7a", "Fig. 7a", "The simulated scene",
        "The Kinova MICO arm (primitive shapes) with its screwdriver at the home pose and the "
        "six bolts in two rows at two heights, rendered headless by PyBullet's TinyRenderer.",
        f"Scene of config {digest}: bolt centre {list(config.scene.bolt_center)} m, rows at "
        f"{config.scene.row_yaw_deg:g} deg, tool {config.scene.tool_length:g} m.",
        "Rendered image of a robot arm with a screwdriver above two rows of three bolts.",
        scene_image, failures))

    hidden: list[str] = []
    if len(placed):
        for (i, a, p), g in placed.groupby(["intent_level", "autonomy_level", "policy"]):
            rate = float(g["success"].astype(bool).mean()) if len(g) else 0.0
            if rate < min_box:
                hidden.append(f"{_policy_label(str(p))} in {_condition_label(int(i), int(a))} "
                              f"({100 * rate:.0f} %)")
    marker_txt = (f"Markers compare each policy with the bell-shaped one (two-sided "
                  f"Mann-Whitney U): solid dot p < {t0:g}, open circle p < {t1:g}, black cross "
                  "not significant; no marker where no test is possible.")
    grid_txt = ("Rows: intent levels (wrong-target period), columns: autonomy levels "
                "(perceived-bolt offset); one box per policy: positive (green), negative "
                "(blue), bell-shaped (red); cells without data say so.")
    results: list[ReportFigure | None] = []
    if len(placed):
        results.append(_figure(
            "fig8", "Fig. 8", "Completion time and success rate",
            f"Completion time of the successful approaches (boxplots) and success rate "
            f"(percentages under the boxes, not shown at 100 %). {grid_txt} Boxes are hidden "
            f"where the success rate is below {100 * min_box:g} %"
            + (f": {_summarise(hidden)}." if hidden else " (none here).") + f" {marker_txt}",
            data_prov,
            f"Grid of {n_i} by {n_a} conditions with completion-time boxplots of "
            f"{len(policies)} policies and success percentages; {len(conds)} conditions "
            "have data.",
            lambda: figs.fig8_completion(placed, config, tests), failures))
        for fid, number, measure, name, fn in (
                ("fig9", "Fig. 9", "helpfulness", "Helpfulness", figs.fig9_helpfulness),
                ("fig10", "Fig. 10", "friendliness", "Friendliness", figs.fig10_friendliness)):
            what = ("the mean of H_t = alpha cos(y_t, v_cT)" if measure == "helpfulness"
                    else "the mean of F_t = cos(x_t, m_t)")
            results.append(_figure(
                fid, number, name,
                f"{name} of the robotic agent per approach ({what} over all its steps, "
                f"successful or not). {grid_txt} {marker_txt}",
                data_prov,
                f"Grid of {n_i} by {n_a} conditions with {measure} boxplots of "
                f"{len(policies)} policies; {len(conds)} conditions have data.",
                lambda fn=fn: fn(placed, config, tests), failures))  # type: ignore[misc]

    illustration_figs: list[ReportFigure | None] = []
    if illus is not None:
        outcome = "; ".join(f"{_policy_label(p)}: "
                            + (f"success in {r.duration:.2f} s" if r.outcome == "success"
                               else f"{r.outcome} after {r.duration:.2f} s")
                            for p, r in illus.runs.items())
        means = "; ".join(f"{_policy_label(p)} H {float(np.mean(r.H)):.3f}, F "
                          f"{float(np.mean(r.F)):.3f}" for p, r in illus.runs.items())
        illustration_figs.append(_figure(
            "fig15", "Fig. 15", "Policy illustration (mini 2D simulation)",
            "(a) End-effector trajectories of the three policies from the origin to a target "
            f"200 mm away on +Y, with the nominal target {1000 * illus.offset:.0f} mm off "
            f"(autonomy uncertainty only, sigma_a = {100 * illus.estimates.sigma_a:.3g} cm, "
            f"Theta = {illus.Theta_deg:g} deg). {outcome} (the paper: positive stuck at the "
            "nominal target, negative 8.1 s, bell-shaped 8.8 s). (b) Directions of x_t, y_t, "
            "m_t and v_cT at the start (diamonds), 110 mm (circles) and 50 mm (squares) from "
            "the target. (c) Helpfulness and (d) friendliness over time, means in the "
            f"legends ({means}).",
            f"Computed by sbc_cli.sim.illustration.run_illustration with config {digest} "
            "(the sweep's approach loop with an ideal point tip); no run data.",
            f"Trajectories, direction vectors and helpfulness/friendliness curves of three "
            f"policies; {outcome}.",
            lambda: figs.fig15_illustration(illus), failures))

    # -- what is missing ---------------------------------------------------------------------
    missing: list[str] = []
    for p, reason in run.skipped:
        missing.append(f"Input skipped: {p}: {reason}")
    missing.extend(f"{p}: {r}" for p, r in run.incomplete)
    if run.missing_logs:
        missing.append(f"{len(run.missing_logs)} planned log(s) are not on disk: "
                       f"{_summarise(run.missing_logs, 6)}")
    all_conds = [(i, a) for i in range(n_i) for a in range(n_a)]
    empty = [_condition_label(i, a) for i, a in all_conds if (i, a) not in set(conds)]
    if empty:
        missing.append(f"{len(empty)} of {len(all_conds)} conditions have no data (\"no data\" "
                       f"in Figs. 8\u201310): {_summarise(empty, 40)}")
    absent = [p for p in BUILTIN_POLICIES if p not in policies]
    if absent:
        missing.append(f"No data of the {', '.join(_policy_label(p) for p in absent)} "
                       f"polic{'y' if len(absent) == 1 else 'ies'}"
                       + ("; without the bell-shaped reference no comparison is possible"
                          if REFERENCE_POLICY in absent else
                          "; the bell-shaped policy alone has nothing to be compared with"
                          if policies == [REFERENCE_POLICY] else ""))
    if len(placed):
        partial = []
        for i, a in conds:
            have = set(placed.loc[(placed["intent_level"] == i) & (placed["autonomy_level"] == a),
                                  "policy"].astype(str))
            lack = [p for p in policies if p not in have]
            if lack:
                partial.append(f"{_condition_label(i, a)} lacks "
                               f"{', '.join(_policy_label(p) for p in lack)}")
        if partial:
            missing.append("Conditions with some policies only: " + _summarise(partial, 20))
    if unplaced:
        missing.append(f"{unplaced} approach(es) have no intent/autonomy level (e.g. experiment "
                       "sessions) and are not in Figs. 8\u201310 or the tables")
    missing.extend(failures)
    scope = ("Not part of this report: Figs. 11\u201314 (experiment sessions and "
             "questionnaires) and Fig. 5 (the framework diagram, not data).")

    # -- sections ----------------------------------------------------------------------------
    all_sections: list[ReportSection] = []
    inputs_rows = [[label, how, str(n)] for label, how, n in run.used]
    summary = ReportSection(
        id="data", title="Data",
        paragraphs=[
            f"{len(table)} approaches of {len(policies)} polic"
            f"{'y' if len(policies) == 1 else 'ies'} "
            f"({', '.join(_policy_label(p) for p in policies) or 'none'}) in {len(conds)} of "
            f"{n_i * n_a} uncertainty conditions; {sets_text} set(s) per condition; seed "
            f"{seed_text}. Config {digest} from {config_source}.",
        ],
        items=[f"Note: {w}" for w in warnings],
        tables=[ReportTable(id="table-inputs", title="Inputs", caption="The inputs used.",
                            columns=["input", "read as", "approaches"], rows=inputs_rows,
                            numeric=[False, False, True])],
    )
    all_sections.append(summary)
    all_sections.append(ReportSection(
        id="missing", title="What is missing", kind="missing",
        paragraphs=[] if missing else ["Nothing: every condition of the config has data "
                                       "of all three policies."],
        items=missing, notes=[scope]))
    all_sections.append(ReportSection(
        id="model", title="The arbitration model",
        paragraphs=["Figures computed from the model of docs/model.md \u00a71\u20133 "
                    "(no run data)."],
        figures=[f for f in model if f is not None and f.id != "fig7a"]))
    scene_figs = [f for f in model if f is not None and f.id == "fig7a"]
    if scene_figs:
        all_sections.append(ReportSection(id="scene", title="The simulated scene",
                                          figures=scene_figs))
    all_sections.append(ReportSection(
        id="results", title="Simulation results",
        paragraphs=[] if len(placed) else ["No approach has condition levels; nothing to "
                                           "draw per condition."],
        figures=[f for f in results if f is not None],
        tables=[_success_table(cmp, placed), _tests_table(cmp)]))
    if illustration_figs and illustration_figs[0] is not None:
        all_sections.append(ReportSection(
            id="illustration", title="Policy illustration",
            figures=[f for f in illustration_figs if f is not None]))
    used_ids = {s.id for s in all_sections} | {f.id for s in all_sections for f in s.figures}
    for extra in sections:
        sid = _slug(extra.id or extra.title)
        base, k = sid, 2
        while sid in used_ids:
            sid, k = f"{base}-{k}", k + 1
        used_ids.add(sid)
        all_sections.append(ReportSection(
            id=sid, title=extra.title, paragraphs=list(extra.paragraphs),
            items=list(extra.items), figures=list(extra.figures), tables=list(extra.tables),
            pre=extra.pre, notes=list(extra.notes), kind=extra.kind or "extra"))
    all_sections.append(ReportSection(
        id="config", title="Configuration", kind="config",
        paragraphs=[f"The config used for the model figures and for metrics computed from logs "
                    f"(digest {digest}, from {config_source}), in full, as TOML that "
                    "`sbc ... --config FILE` reads back."],
        pre=config_toml(config)))

    report_title = title or ("sbc report: " + ", ".join(str(p) for p in inputs))
    env = _environment()
    html = env.get_template("report.html").render(
        title=report_title, version=__version__, sections=all_sections,
        facts=[("approaches", str(len(table))),
               ("policies", ", ".join(_policy_label(p) for p in policies) or "none"),
               ("conditions with data", f"{len(conds)} of {n_i * n_a}"),
               ("sets per condition", sets_text), ("seed", seed_text),
               ("config digest", digest),
               ("data config digest", ", ".join(data_digests) or "unknown")],
        partial=bool(missing),
    )
    write_text(out, html)
    return ReportResult(out=out, title=report_title, sections=all_sections, missing=missing,
                        skipped=list(run.skipped), warnings=warnings, n_approaches=len(table),
                        conditions=[_condition_label(i, a) for i, a in conds],
                        policies=policies, seed=seed_text, sets=sets_text,
                        config_digest=digest, compare=cmp,
                        missing_logs=list(run.missing_logs))
