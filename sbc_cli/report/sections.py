"""The figures and sections step of the report: `ReportData` -> captioned content.

Each builder draws its figures through `sbc_cli.report.figures` (model and
simulation) or `sbc_cli.report.experiment_figures` (Figs. 11-14), writes
their captions from the numbers the data holds, and assembles the report's
sections: data, what is missing, the model, the scene, simulation results,
experiment results, the policy illustration, extra sections, the config. A
figure that fails to draw becomes an item under "What is missing"; the rest
of the report is still written. This module must not compute statistics,
read files or render HTML.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from sbc_cli.model.policies import BUILTIN_POLICIES, REFERENCE_POLICY
from sbc_cli.report import experiment_figures as xfigs
from sbc_cli.report import figures as figs
from sbc_cli.report.content import ReportFigure, ReportSection, ReportTable
from sbc_cli.report.data import ReportData, condition_label, policy_label

__all__ = ["build_sections", "config_section", "slug"]

MARKER_SYMBOLS = {"dot": "\u25cf", "circle": "\u25cb", "cross": "\u00d7", "none": "\u2013"}


def slug(text: str) -> str:
    """An anchor id made of lower-case letters, digits and dashes."""
    s = re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-")
    return s or "section"


def fmt(v: Any, spec: str = ".3g") -> str:
    """A table cell: numbers formatted, missing values as a dash."""
    if v is None or v is pd.NA:
        return "\u2013"
    if isinstance(v, (float, np.floating)):
        return "\u2013" if not math.isfinite(float(v)) else format(float(v), spec)
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    return str(v)


def summarise(values: list[str], limit: int = 12) -> str:
    """The values comma-separated, the tail counted when there are more than `limit`."""
    if len(values) <= limit:
        return ", ".join(values)
    return ", ".join(values[:limit]) + f", \u2026 ({len(values) - limit} more)"


def figure(fid: str, number: str, title: str, caption: str, provenance: str, alt: str,
           make: Callable[[], Figure], failures: list[str], dpi: int = 100
           ) -> ReportFigure | None:
    """Draw one figure; a failure is recorded in `failures` and gives None."""
    try:
        fig = make()
        png, w, h = figs.figure_png(fig, dpi=dpi)
    except Exception as e:  # one broken figure must not lose the rest of the report
        failures.append(f"{number} ({title}) could not be drawn: {type(e).__name__}: {e}")
        return None
    return ReportFigure(id=fid, number=number, title=title, caption=caption,
                        provenance=provenance, alt=alt, png=png, width=w, height=h)


# --------------------------------------------------------------------------- model figures


def _fig1(d: ReportData) -> ReportFigure | None:
    demo = d.demo
    if demo is None:
        return None
    settle = {"eye": demo.eye_settle, "hand": demo.hand_settle, "fused": demo.fused_settle}
    settle_txt = ", ".join(f"{k} {demo.t[v]:.2f} s" if v is not None else f"{k} never"
                           for k, v in settle.items())
    return figure(
        "fig1", "Fig. 1", "Eye-hand fusion for intent inference",
        "Three possible targets (circles with a cross), the measured gaze points (green dots) "
        "and the end-effector trajectory (blue: solid until the fused posterior's argmax "
        "settles on the true target T, dashed after). The eye alone is drawn to T_e, the "
        "hand alone to T_h; the fusion p(T|E) p(T|L) settles on T earlier than either: "
        f"argmax on T from {settle_txt}.",
        f"Computed by sbc_cli.model.intent.fusion_demo (IntentTracker, default gaze and hand "
        f"models, 20 Hz) with the gaze drawn from the report stream of seed {d.rng_seed}.",
        f"Plan view of three targets with gaze points and a trajectory that passes T_h, and "
        f"posteriors over time; argmax on the true target from {settle_txt}.",
        lambda: figs.fig1_fusion(demo), d.failures)


def _fig2_3(d: ReportData) -> list[ReportFigure | None]:
    c = d.config
    if d.sigma_n is not None:
        n_labels: list[str] | None = [f"L{k}" for k in range(len(d.sigma_n))]
        n_src = f"the sweep's calibrated sigma_n per intent level (seed {d.seed_text})"
    else:
        n_labels = None
        n_src = "five values from 0 to D; no calibration in the inputs"
    sig_a_src = (f"the sweep's calibrated sigma_a per autonomy level (seed {d.seed_text})"
                 if d.sigma_a_calibrated else
                 f"the config's autonomy offsets read as sigma_a ({c.estimate.reading} "
                 "reading); no calibration in the inputs")
    sig_n, sig_a = d.sigma_n, d.sigma_a
    return [figure(
        "fig2", "Fig. 2", "Intent confidence for several sigma_n",
        "conf_in(d) = erf((1 \u2212 d/D)/a), a = 1 \u2212 (sigma_n \u2212 D)\u00b2/E (CIIU6-7), "
        f"against the distance to the nominal target, for {n_src}. A smaller sigma_n rises "
        "faster; beyond D the robot does not contribute.",
        d.model_provenance,
        "Curves of intent confidence falling from near 1 at the target to 0 at D, steeper "
        "for smaller sigma_n.",
        lambda: figs.fig2_conf_in(c, sig_n, n_labels), d.failures), figure(
        "fig3", "Fig. 3", "Autonomy confidence for several sigma_a",
        "conf_au(d) = erf(d erfinv(\u0393)/sigma_a) (CAU11-12 in docs/model.md \u00a71's unit-safe "
        f"form) for {sig_a_src}, and an extremely large sigma_a (M). Within sigma_a of the "
        f"target the confidence is below \u0393 = {c.model.gamma:g} (dots mark "
        "conf_au(sigma_a) = \u0393).",
        d.model_provenance,
        f"Curves of autonomy confidence rising from 0 at the target, crossing Gamma = "
        f"{c.model.gamma:g} at d = sigma_a; the M curve stays at 0.",
        lambda: figs.fig3_conf_au(c, sig_a, [f"L{k}" for k in range(len(sig_a))]),
        d.failures)]


def _fig4_6(d: ReportData) -> list[ReportFigure | None]:
    c = d.config
    est = figs.fig4_estimates(c)
    lo_e, hi_e = est[("low", "low")], est[("high", "high")]
    out = [figure(
        "fig4", "Fig. 4", "Arbitration weight for low and high confidences",
        "alpha of the positive (conf_in, green), negative (conf_au, blue) and bell-shaped "
        "(conf_in \u00b7 conf_au, red) policies when both confidences are low "
        f"(sigma_n = {100 * lo_e.sigma_n:.3g} cm, sigma_a = {100 * lo_e.sigma_a:.3g} cm) and "
        f"when both are high (sigma_n = {100 * hi_e.sigma_n:.3g} cm, sigma_a = "
        f"{100 * hi_e.sigma_a:.3g} cm); (c) the bell-shaped alpha for the four combinations, "
        "both low green and both high blue as in the paper.",
        d.model_provenance,
        "Three panels of alpha against distance: the bell-shaped weight is a hump that is "
        "tall when both confidences are high and low when both are low.",
        lambda: figs.fig4_alpha(c), d.failures)]
    illus = d.illustration
    if illus is not None and REFERENCE_POLICY in illus.runs:
        st = figs.fig6_step(illus)
        out.append(figure(
            "fig6", "Fig. 6", "Helpfulness and friendliness of one step",
            "The vectors of one control step of the bell-shaped policy in the policy "
            f"illustration, {1000 * st['distance']:.0f} mm from the true target T: human input "
            "x_t, robot input y_t (toward the nominal target T_n), final command m_t and v_cT "
            "(end effector c to T), with proj_y v_cT. H_t = alpha cos(y_t, v_cT) = "
            f"{st['H']:.3f} and F_t = cos(x_t, m_t) = {st['F']:.3f} (alpha = "
            f"{st['alpha']:.3f}), computed by sbc_cli.metrics.measures.",
            f"Step {st['index']} (t = {st['t']:.2f} s) of run_illustration with config "
            f"{d.digest}; no run data.",
            f"Vector diagram at one step: H = {st['H']:.3f}, F = {st['F']:.3f}.",
            lambda: figs.fig6_vectors(illus), d.failures))
    return out


def _fig7a(d: ReportData) -> ReportFigure | None:
    image, c = d.scene_image, d.config
    if image is None:
        return None
    return figure(
        "fig7a", "Fig. 7a", "The simulated scene",
        "The Kinova MICO arm (primitive shapes) with its screwdriver at the home pose and the "
        "six bolts in two rows at two heights, rendered headless by PyBullet's TinyRenderer.",
        f"Scene of config {d.digest}: bolt centre {list(c.scene.bolt_center)} m, rows at "
        f"{c.scene.row_yaw_deg:g} deg, tool {c.scene.tool_length:g} m.",
        "Rendered image of a robot arm with a screwdriver above two rows of three bolts.",
        lambda: figs.fig7a_scene(image), d.failures)


# --------------------------------------------------------------------------- simulation results


def _marker_text(t0: float, t1: float, what: str = "", reference: str = "bell-shaped") -> str:
    return (f"Markers compare each policy with the {reference} one (two-sided Mann-Whitney "
            f"U{what}): solid dot p < {t0:g}, open circle p < {t1:g}, black cross not "
            "significant; no marker where no test is possible.")


def _simulation_figures(d: ReportData) -> list[ReportFigure | None]:
    placed, c = d.placed, d.config
    if not len(placed):
        return []
    tests = d.cmp.tests if d.cmp is not None else None
    t0, t1 = c.stats.sim_thresholds
    min_box = c.stats.min_success_for_box
    hidden = []
    for (i, a, p), g in placed.groupby(["intent_level", "autonomy_level", "policy"]):
        rate = float(g["success"].astype(bool).mean()) if len(g) else 0.0
        if rate < min_box:
            hidden.append(f"{policy_label(str(p))} in {condition_label(int(i), int(a))} "
                          f"({100 * rate:.0f} %)")
    ref = d.cmp.reference if d.cmp is not None else REFERENCE_POLICY
    marker_txt = _marker_text(t0, t1, reference=policy_label(ref))
    grid_txt = ("Rows: intent levels (wrong-target period), columns: autonomy levels "
                "(perceived-bolt offset); one box per policy: "
                f"{figs.policy_legend_text(d.policies)}; cells without data say so.")
    grid = (f"Grid of {d.n_i} by {d.n_a} conditions with {{}} boxplots of {len(d.policies)} "
            f"policies{{}}; {len(d.conds)} conditions have data.")
    out = [figure(
        "fig8", "Fig. 8", "Completion time and success rate",
        f"Completion time of the successful approaches (boxplots) and success rate "
        f"(percentages under the boxes, not shown at 100 %). {grid_txt} Boxes are hidden "
        f"where the success rate is below {100 * min_box:g} %"
        + (f": {summarise(hidden)}." if hidden else " (none here).") + f" {marker_txt}",
        d.data_provenance, grid.format("completion-time", " and success percentages"),
        lambda: figs.fig8_completion(placed, c, tests), d.failures)]
    for fid, number, measure, name, fn in (
            ("fig9", "Fig. 9", "helpfulness", "Helpfulness", figs.fig9_helpfulness),
            ("fig10", "Fig. 10", "friendliness", "Friendliness", figs.fig10_friendliness)):
        what = ("the mean of H_t = alpha cos(y_t, v_cT)" if measure == "helpfulness"
                else "the mean of F_t = cos(x_t, m_t)")
        out.append(figure(
            fid, number, name,
            f"{name} of the robotic agent per approach ({what} over all its steps, "
            f"successful or not). {grid_txt} {marker_txt}",
            d.data_provenance, grid.format(measure, ""),
            lambda fn=fn: fn(placed, c, tests), d.failures))  # type: ignore[misc]
    return out


def _success_table(d: ReportData) -> ReportTable:
    cols = ["intent", "autonomy", "policy", "approaches", "successes", "success rate",
            "95 % CI"]
    return ReportTable(id="table-success", title="Success rates",
                       caption="Success rate per condition and policy (recomputed from the "
                       "logs: the tip within the success radius of the true bolt), with the "
                       "95 % Wilson interval; intent and autonomy are level indices.",
                       columns=cols, rows=_success_rows(d.cmp, ("intent_level",
                                                                "autonomy_level")),
                       numeric=[True, True, False, True, True, True, True])


def _success_rows(cmp: Any, keys: Sequence[str]) -> list[list[str]]:
    rows: list[list[str]] = []
    if cmp is not None and len(cmp.success):
        for r in cmp.success.to_dict(orient="records"):
            ci = f"{fmt(100 * r['ci_low'], '.1f')}\u2013{fmt(100 * r['ci_high'], '.1f')} %" \
                if r["n"] else "\u2013"
            rows.append([*(fmt(r.get(k)) for k in keys), policy_label(str(r["policy"])),
                         fmt(r["n"]), fmt(r["successes"]),
                         f"{fmt(100 * r['rate'], '.1f')} %" if r["n"] else "\u2013", ci])
    return rows


def _tests_table(cmp: Any, keys: Sequence[str], key_names: Sequence[str], tid: str,
                 what: str, keys_note: str, numeric_keys: bool = True) -> ReportTable:
    adjusted = cmp is not None and cmp.correction is not None
    nested = cmp is not None and cmp.tests_used not in ([], ["mannwhitneyu"])
    cols = [*key_names, "measure", "policy", "n", "n ref", "median", "median ref",
            "U", "p", *(["p adj."] if adjusted else []), "r", "marker",
            *(["test", "statistic"] if nested else [])]
    rows: list[list[str]] = []
    if cmp is not None and len(cmp.tests):
        for r in cmp.tests.to_dict(orient="records"):
            rows.append([*(fmt(r.get(k)) for k in keys),
                         str(r["measure"]).replace("_", " "), policy_label(str(r["policy"])),
                         fmt(r["n_policy"]), fmt(r["n_reference"]),
                         fmt(r["median_policy"], ".4g"), fmt(r["median_reference"], ".4g"),
                         fmt(r["U"], ".6g"), fmt(r["p"], ".3g"),
                         *([fmt(r["p_adjusted"], ".3g")] if adjusted else []),
                         fmt(r["effect_size"], ".3f"),
                         f"{MARKER_SYMBOLS.get(str(r['marker']), '')} {r['marker']}",
                         *([str(r["test"]), fmt(r["statistic"], ".4g")] if nested else [])])
    t0, t1 = cmp.thresholds if cmp is not None else (math.nan, math.nan)
    reference = policy_label(cmp.reference) if cmp is not None else "bell-shaped"
    correction = (f"{cmp.correction} correction across the table, markers from p adj."
                  if adjusted else "no multiple-comparison correction")
    n_keys = len(key_names)
    return ReportTable(
        id=tid, title=f"Comparisons with the {reference} policy{what}",
        caption=f"{_tests_named(cmp)} of each policy against the {reference} one "
                f"(\"ref\") per condition and measure (completion time over successes only). "
                f"Marker: \u25cf p < {t0:g}, \u25cb p < {t1:g}, \u00d7 otherwise, \u2013 no "
                f"test possible; {correction}. r: rank-biserial effect size "
                f"1 \u2212 2U/(n n_ref), positive when the policy's values tend to be smaller. "
                f"{keys_note}",
        columns=cols, rows=rows,
        numeric=[*([numeric_keys] * n_keys), False, False,
                 *([True] * (len(cols) - n_keys - 3 - 2 * nested)), False,
                 *([False, True] if nested else [])])


def _lower_first(text: str) -> str:
    return text[:1].lower() + text[1:]


def _tests_named(cmp: Any) -> str:
    """"Two-sided Mann-Whitney U", or the nested tests the table's `test` column names."""
    from sbc_cli.stats.nested import NESTED_TESTS

    used = cmp.tests_used if cmp is not None else []
    if used in ([], ["mannwhitneyu"]):
        return "Two-sided Mann-Whitney U"
    return ("Two-sided tests with the participant as the unit (column test: "
            + "; ".join(f"{t}: {NESTED_TESTS[t]}" for t in used)
            + "; n is participants for wilcoxon, approaches otherwise)")


def _illustration_figure(d: ReportData) -> ReportFigure | None:
    illus = d.illustration
    if illus is None:
        return None
    outcome = "; ".join(f"{policy_label(p)}: "
                        + (f"success in {r.duration:.2f} s" if r.outcome == "success"
                           else f"{r.outcome} after {r.duration:.2f} s")
                        for p, r in illus.runs.items())
    means = "; ".join(f"{policy_label(p)} H {float(np.mean(r.H)):.3f}, F "
                      f"{float(np.mean(r.F)):.3f}" for p, r in illus.runs.items())
    return figure(
        "fig15", "Fig. 15", "Policy illustration (mini 2D simulation)",
        "(a) End-effector trajectories of the three policies from the origin to a target "
        f"{1000 * float(np.linalg.norm(illus.target)):.0f} mm away on +Y, with the nominal "
        f"target {1000 * illus.offset:.0f} mm off "
        f"(autonomy uncertainty only, sigma_a = {100 * illus.estimates.sigma_a:.3g} cm, "
        f"Theta = {illus.Theta_deg:g} deg). {outcome} (the paper: positive stuck at the "
        "nominal target, negative 8.1 s, bell-shaped 8.8 s). (b) Directions of x_t, y_t, "
        "m_t and v_cT at the start (diamonds), 110 mm (circles) and 50 mm (squares) from "
        "the target. (c) Helpfulness and (d) friendliness over time, means in the "
        f"legends ({means}).",
        f"Computed by sbc_cli.sim.illustration.run_illustration with config {d.digest} "
        "(the sweep's approach loop with an ideal point tip); no run data.",
        f"Trajectories, direction vectors and helpfulness/friendliness curves of three "
        f"policies; {outcome}.",
        lambda: figs.fig15_illustration(illus), d.failures)


# --------------------------------------------------------------------------- experiment results


def _synthetic_note(d: ReportData) -> str:
    ed = d.experiment
    if ed is None or "synthetic" not in ed.rows.columns:
        return ""
    flagged = ed.rows["synthetic"].astype(str).str.lower().isin(("true", "1", "yes"))
    if not flagged.any():
        return ""
    return (f" SYNTHETIC: {int(flagged.sum())} of {len(ed.rows)} approaches come from logs "
            "marked synthetic (a simulated participant, not people).")


def _panels_text(d: ReportData) -> str:
    """"One panel per condition: LABEL (its parameters), ..." from the data's own labels and,
    where every row of a label carries them, its wrong-target period and offset."""
    ed = d.experiment
    assert ed is not None
    meaning = d.condition_meanings
    named = [f"{c} ({meaning[c]})" if c in meaning else c for c in ed.conditions]
    if len(named) == 1:
        return f"One panel: condition {named[0]}"
    return f"One panel per condition: {', '.join(named)}"


def _test_text(cmp: Any, t0: float, t1: float) -> str:
    """What the markers say, naming the test(s) that ran (`CompareResult.tests_used`)."""
    from sbc_cli.stats.nested import NESTED_TESTS

    used = cmp.tests_used if cmp is not None else []
    if used in ([], ["mannwhitneyu"]):
        return _marker_text(t0, t1, ", per condition")
    tests = "; ".join(f"{NESTED_TESTS[t]} where the table says {t}" for t in used)
    return (f"Markers compare each policy with the bell-shaped one per condition with the "
            f"participant as the unit ({tests}): solid dot p < {t0:g}, open circle p < "
            f"{t1:g}, black cross not significant; no marker where no test is possible.")


def _experiment_figures(d: ReportData) -> list[ReportFigure | None]:
    ed, c = d.experiment, d.config
    if ed is None:
        return []
    t0, t1 = c.stats.exp_thresholds
    tests = ed.compare.tests if ed.compare is not None else None
    conds = ed.conditions
    ex = c.experiment
    panels = (f"{_panels_text(d)}; one box per policy: "
              f"{figs.policy_legend_text(ed.policies)}.")
    marker_txt = _test_text(ed.compare, t0, t1)
    prov = (f"Experiment data: {len(ed.rows)} approaches in {len(ed.trials)} trials of "
            f"{len(ed.participants)} participant(s); metrics recomputed from the logs."
            + _synthetic_note(d))
    out: list[ReportFigure | None] = []
    if len(ed.rows):
        out.append(figure(
            "fig11", "Fig. 11", "Experiments: completion time and success rate",
            "Completion time of the successful approaches (boxplots, the median printed "
            f"inside each box) and success rate (percentages under the boxes). {panels} "
            f"{marker_txt}", prov,
            f"{len(conds)} panels of completion-time boxplots with success percentages and "
            "medians.",
            lambda: xfigs.fig11_experiment_completion(ed.rows, c, conds, tests), d.failures))
        for fid, number, name, fn in (
                ("fig12", "Fig. 12", "helpfulness", xfigs.fig12_experiment_helpfulness),
                ("fig13", "Fig. 13", "friendliness", xfigs.fig13_experiment_friendliness)):
            out.append(figure(
                fid, number, f"Experiments: {name}",
                f"The robotic agent's {name} per approach in the experiments (the mean over "
                f"all its steps, successful or not). {panels} {marker_txt}", prov,
                f"{len(conds)} panels of {name} boxplots of each policy.",
                lambda fn=fn: fn(ed.rows, c, conds, tests), d.failures))  # type: ignore[misc]
    if len(ed.scores):
        qtests = ed.score_compare.tests if ed.score_compare is not None else None
        pos = list(ex.positive_statements)
        out.append(figure(
            "fig14", "Fig. 14", "Experiments: questionnaire scores",
            f"The participants' scores after each trial: top, the sum of their agreement "
            f"({ex.likert_min}\u2013{ex.likert_max}) with the positive statements {pos}; "
            f"bottom, the sum over the other {ex.statements - len(pos)} (negative) statements, "
            f"each reverse-scored ({ex.likert_min + ex.likert_max} \u2212 agreement), so that "
            f"higher is better in both. {panels} {marker_txt}",
            f"{len(ed.scores)} questionnaires of {len(ed.participants)} participant(s)."
            + _synthetic_note(d),
            f"Two rows of {len(conds)} panels of questionnaire-score boxplots.",
            lambda: xfigs.fig14_questionnaire(ed.scores, c, conds, qtests), d.failures))
    return out


def _trials_table(d: ReportData) -> ReportTable:
    ed = d.experiment
    cols = ["participant", "order", "condition", "policy", "trial", "approaches", "successes",
            "median time (s)", "mean H", "mean F", "positive score", "negative score"]
    rows: list[list[str]] = []
    if ed is not None and len(ed.trials):
        t = ed.trials.sort_values(["participant", "trial_order"], na_position="last")
        for r in t.to_dict(orient="records"):
            rows.append([str(r["participant"]), fmt(r["trial_order"]), str(r["condition"]),
                         policy_label(str(r["policy"])), fmt(r["trial"]),
                         fmt(r["approaches"]), fmt(r["successes"]),
                         fmt(r["median_completion_time"], ".3g"),
                         fmt(r["mean_helpfulness"], ".3f"), fmt(r["mean_friendliness"], ".3f"),
                         fmt(r["positive_score"], ".3g"), fmt(r["negative_score"], ".3g")])
    return ReportTable(
        id="table-trials", title="Experiment trials",
        caption="One row per recorded trial, in each participant's run order, with its "
                "questionnaire scores (empty where none was joined).",
        columns=cols, rows=rows, numeric=[False, True, False, False, *([True] * 8)])


def _experiment_section(d: ReportData) -> ReportSection | None:
    ed = d.experiment
    if ed is None:
        return None
    t0, t1 = d.config.stats.exp_thresholds
    tables = [ReportTable(
        id="table-exp-success", title="Experiment success rates",
        caption="Success rate per experiment condition and policy with the 95 % Wilson "
                "interval.", columns=["condition", "policy", "approaches", "successes",
                                      "success rate", "95 % CI"],
        rows=_success_rows(ed.compare, ("condition",)),
        numeric=[False, False, True, True, True, True])]
    note = "The condition is the experiment condition label."
    for cmp, tid, what in ((ed.compare, "table-exp-tests", " (experiments)"),
                           (ed.score_compare, "table-exp-scores", " (questionnaires)")):
        if cmp is not None:
            tables.append(_tests_table(cmp, ("condition",), ("condition",), tid, what, note,
                                       numeric_keys=False))
    tables.append(_trials_table(d))
    return ReportSection(
        id="experiments", title="Experiment results",
        paragraphs=[f"{len(ed.rows)} approaches in {len(ed.trials)} trials of "
                    f"{len(ed.participants)} participant(s) "
                    f"({', '.join(ed.participants) or 'none'}), {len(ed.scores)} "
                    f"questionnaires, conditions {', '.join(ed.conditions) or 'none'}; each "
                    "policy is compared with the bell-shaped one per condition at the "
                    f"experiment thresholds p < {t0:g} and p < {t1:g} by "
                    f"{_lower_first(_tests_named(ed.compare).removeprefix('Two-sided '))}."
                    + _synthetic_note(d)],
        figures=[f for f in _experiment_figures(d) if f is not None], tables=tables)


# --------------------------------------------------------------------------- what is missing


def _simulation_missing(d: ReportData) -> list[str]:
    if not len(d.placed):
        return ["No simulation data (approaches with intent and autonomy levels): Figs. "
                "8\u201310 and their tables are empty."]
    out = []
    all_conds = [(i, a) for i in range(d.n_i) for a in range(d.n_a)]
    empty = [condition_label(i, a) for i, a in all_conds if (i, a) not in set(d.conds)]
    if empty:
        out.append(f"{len(empty)} of {len(all_conds)} conditions have no data (\"no data\" "
                   f"in Figs. 8\u201310): {summarise(empty, 40)}")
    absent = [p for p in BUILTIN_POLICIES if p not in d.policies]
    if absent:
        out.append(f"No simulation data of the {', '.join(policy_label(p) for p in absent)} "
                   f"polic{'y' if len(absent) == 1 else 'ies'}"
                   + ("; without the bell-shaped reference no comparison is possible"
                      if REFERENCE_POLICY in absent else
                      "; the bell-shaped policy alone has nothing to be compared with"
                      if d.policies == [REFERENCE_POLICY] else ""))
    partial = []
    for i, a in d.conds:
        cell = d.placed[(d.placed["intent_level"] == i) & (d.placed["autonomy_level"] == a)]
        lack = [p for p in d.policies if p not in set(cell["policy"].astype(str))]
        if lack:
            partial.append(f"{condition_label(i, a)} lacks "
                           f"{', '.join(policy_label(p) for p in lack)}")
    if partial:
        out.append("Conditions with some policies only: " + summarise(partial, 20))
    return out


def _experiment_missing(d: ReportData) -> list[str]:
    ed = d.experiment
    if ed is None:
        return ["No experiment data (approaches with an experiment condition, or "
                "questionnaires): Figs. 11\u201314 are not drawn."]
    out = [f"Questionnaire skipped: {p}: {r}" for p, r in ed.skipped]
    out += [f"Questionnaire row dropped: {p}: {r}" for p, r in ed.dropped]
    paper = d.config.experiment.conditions
    lack = [c for c in paper if c not in ed.conditions]
    if lack and any(c in paper for c in ed.conditions):  # the data uses the paper's labels
        out.append(f"Experiment conditions without data: {', '.join(lack)}")
    absent = [p for p in BUILTIN_POLICIES if p not in ed.policies]
    if absent and any(p in BUILTIN_POLICIES for p in ed.policies):
        out.append(f"No experiment data of the "
                   f"{', '.join(policy_label(p) for p in absent)} policy")
    if len(ed.trials) and not len(ed.scores):
        out.append("No questionnaire (questionnaire.csv) beside the experiment logs: Fig. 14 "
                   "is not drawn")
    unscored = int(ed.trials["positive_score"].isna().sum()) if len(ed.scores) else 0
    if unscored:
        out.append(f"{unscored} trial(s) without a questionnaire score")
    return out


def missing_items(d: ReportData) -> list[str]:
    """Everything the report cannot show, one line each."""
    run = d.run
    out = [f"Input skipped: {p}: {reason}" for p, reason in run.skipped]
    out.extend(f"{p}: {r}" for p, r in run.incomplete)
    if run.missing_logs:
        out.append(f"{len(run.missing_logs)} planned log(s) are not on disk: "
                   f"{summarise(run.missing_logs, 6)}")
    sim, exp = _simulation_missing(d), _experiment_missing(d)
    if len(d.placed) or d.experiment is None:
        out.extend(sim)  # with experiment data only, "Not part of this report" says it
    if d.experiment is not None or not len(d.placed):
        out.extend(exp)
    if d.unplaced > 0:
        out.append(f"{d.unplaced} approach(es) have neither intent/autonomy levels nor an "
                   "experiment condition and are in no figure or table")
    return out + d.failures


# --------------------------------------------------------------------------- assembling


def _data_section(d: ReportData) -> ReportSection:
    ed = d.experiment
    text = [f"{len(d.table)} approaches in all."]
    if len(d.placed):
        text.append(f"Simulations: {len(d.placed)} approaches of {len(d.policies)} polic"
                    f"{'y' if len(d.policies) == 1 else 'ies'} "
                    f"({', '.join(policy_label(p) for p in d.policies)}) in {len(d.conds)} of "
                    f"{d.n_i * d.n_a} uncertainty conditions; {d.sets_text} set(s) per "
                    f"condition; seed {d.seed_text}.")
    if ed is not None:
        text.append(f"Experiments: {len(ed.rows)} approaches in {len(ed.trials)} trials of "
                    f"{len(ed.participants)} participant(s), {len(ed.scores)} questionnaires, "
                    f"conditions {', '.join(ed.conditions) or 'none'}." + _synthetic_note(d))
    text.append(f"Config {d.digest} from {d.config_source}.")
    return ReportSection(
        id="data", title="Data", paragraphs=[" ".join(text)],
        items=[f"Note: {w}" for w in d.warnings],
        tables=[ReportTable(id="table-inputs", title="Inputs", caption="The inputs used.",
                            columns=["input", "read as", "approaches"],
                            rows=[[label, how, str(n)] for label, how, n in d.run.used],
                            numeric=[False, False, True])])


def _extra(extra: Sequence[ReportSection], used: set[str]) -> list[ReportSection]:
    out = []
    for s in extra:
        sid = slug(s.id or s.title)
        base, k = sid, 2
        while sid in used:
            sid, k = f"{base}-{k}", k + 1
        used.add(sid)
        out.append(ReportSection(
            id=sid, title=s.title, paragraphs=list(s.paragraphs), items=list(s.items),
            figures=list(s.figures), tables=list(s.tables), pre=s.pre, notes=list(s.notes),
            kind=s.kind or "extra", counts=dict(s.counts)))
    return out


def config_section(d: ReportData, toml_text: str) -> ReportSection:
    """The full config as TOML (the last section)."""
    return ReportSection(
        id="config", title="Configuration", kind="config",
        paragraphs=[f"The config used for the model figures and for metrics computed from logs "
                    f"(digest {d.digest}, from {d.config_source}), in full, as TOML that "
                    "`sbc ... --config FILE` reads back."],
        pre=toml_text)


def _not_part(d: ReportData) -> str:
    """The note on the figures this report leaves out, and why."""
    out = ["Fig. 5 (the framework diagram, not data)"]
    if not len(d.placed) and d.experiment is not None:
        out.append("Figs. 8\u201310 (no simulated approaches: intent and autonomy levels)")
    if d.experiment is None:
        out.append("Figs. 11\u201314 (no experiment sessions or questionnaires in the inputs)")
    if not d.shows_world:
        out.append("Figs. 6, 7a and 15, the simulated MICO scene and the policy illustration "
                   "(no simulated data in the inputs)")
    if not d.shows_model:
        out.append("Figs. 1\u20134, the paper's model (the experiment data carries none of the "
                   "paper's condition parameters)")
    return "Not part of this report: " + "; ".join(out) + "."


def build_sections(d: ReportData, extra: Sequence[ReportSection], toml_text: str
                   ) -> tuple[list[ReportSection], list[str]]:
    """Every section in report order, and the "what is missing" items."""
    model = [f for f in (_fig1(d), *_fig2_3(d), *_fig4_6(d)) if f is not None] \
        if d.shows_model else []
    scene = [f for f in (_fig7a(d),) if f is not None]
    results = [f for f in _simulation_figures(d) if f is not None]
    experiment = _experiment_section(d)
    illus = [f for f in (_illustration_figure(d),) if f is not None]
    missing = missing_items(d)
    out = [_data_section(d), ReportSection(
        id="missing", title="What is missing", kind="missing",
        paragraphs=[] if missing else ["Nothing: every condition of the config has data of all "
                                       "three policies."],
        items=missing, notes=[_not_part(d)])]
    if d.shows_model:
        out.append(ReportSection(
            id="model", title="The arbitration model",
            paragraphs=["Figures computed from the model of docs/model.md \u00a71\u20133 "
                        "(no run data)."],
            figures=model))
    if scene:
        out.append(ReportSection(id="scene", title="The simulated scene", figures=scene))
    if len(d.placed) or experiment is None:
        note = "Simulation data: " + d.data_provenance if len(d.placed) else \
            "No approach has condition levels; nothing to draw per condition."
        sim_keys = ("intent_level", "autonomy_level")
        out.append(ReportSection(
            id="results", title="Simulation results", paragraphs=[] if len(d.placed) else
            [note], figures=results,
            tables=[_success_table(d), _tests_table(
                d.cmp, sim_keys, ("intent", "autonomy"), "table-tests", "",
                "Intent and autonomy are level indices.")]))
    if experiment is not None:
        out.append(experiment)
    if illus:
        out.append(ReportSection(id="illustration", title="Policy illustration",
                                 figures=illus))
    used = {s.id for s in out} | {f.id for s in out for f in s.figures}
    out += _extra(extra, used)
    out.append(config_section(d, toml_text))
    return out, missing
