"""scorecard.html: one page per evaluation, built from an `EvaluateResult`.

The page is the report's skeleton (templates/base.html, through
templates/scorecard.html) with the scorecard's own sections: the headline
table, the wins/ties/losses with their grid, the claims, the policies'
alpha and illustration trajectories, the gate, the per-condition tests and
the method. Every caption and legend names the policies of the run and the
values the scorecard used. This module builds content; it computes no
statistics and writes no file.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from sbc_cli import __version__
from sbc_cli.config import Config
from sbc_cli.report.content import ReportFigure, ReportSection, ReportTable
from sbc_cli.stats.paired import BETTER

if TYPE_CHECKING:
    from sbc_cli.evaluate.run import EvaluateResult

__all__ = ["render_scorecard", "scorecard_sections"]

_NAMES = {"success": "success rate", "completion_time": "completion time",
          "helpfulness": "helpfulness", "friendliness": "friendliness"}


def _label(p: str) -> str:
    from sbc_cli.report.figures import policy_label

    return policy_label(p)


def _fmt(v: float, spec: str = ".3f", signed: bool = False) -> str:
    if v is None or not math.isfinite(v):
        return "—"
    return format(v, ("+" if signed else "") + spec)


def _policy_list(policies: list[str]) -> str:
    from sbc_cli.report.figures import policy_legend_text

    return policy_legend_text(policies)


def _png(fig: Any, fid: str, number: str, title: str, caption: str, alt: str) -> ReportFigure:
    from sbc_cli.report.figures import figure_png

    png, w, h = figure_png(fig)
    return ReportFigure(fid, number, title, caption, "computed by sbc evaluate", alt, png, w, h)


def _headline_table(res: EvaluateResult) -> ReportTable:
    card = res.scorecard
    rows = []
    for h in card.headline:
        ref = h.policy == card.reference
        lo, hi = h.success_ci

        def delta(m: str, spec: str, scale: float = 1.0, h: Any = h, ref: bool = ref) -> str:
            return "" if ref else f" ({_fmt(h.delta.get(m, math.nan) * scale, spec, True)})"

        rows.append([_label(h.policy) + (" (reference)" if ref else ""), h.block,
                     str(h.approaches),
                     f"{_fmt(100 * h.success, '.1f')} % [{_fmt(100 * lo, '.1f')}, "
                     f"{_fmt(100 * hi, '.1f')}]" + delta("success", ".1f", 100.0),
                     _fmt(h.completion_time, ".2f") + delta("completion_time", ".2f"),
                     _fmt(h.helpfulness) + delta("helpfulness", ".3f"),
                     _fmt(h.friendliness) + delta("friendliness", ".3f")])
    blocks = "; ".join(f"{b.name} = {b.label}" for b in card.blocks[1:])
    return ReportTable(
        "headline", "Headline",
        f"Per policy and block of conditions ({blocks}): success rate with its Wilson 95 % "
        "interval, median completion time of the successful approaches (s), median "
        "helpfulness and friendliness; in brackets the difference to the reference "
        f"{_label(card.reference)} (percentage points for success).",
        ["policy", "block", "approaches", "success", "time (s)", "helpfulness",
         "friendliness"], rows, [False, False, True, True, True, True, True], full=True)


def _tally_table(res: EvaluateResult) -> ReportTable:
    card = res.scorecard
    rows = []
    for (p, m), t in card.tallies.items():
        better = BETTER.get(m, 0)
        names = ("wins", "ties", "losses") if better else ("above", "same", "below")
        rows.append([_label(p), _NAMES[m], {1: "higher", -1: "lower", 0: "none"}[better],
                     f"{len(t['wins'])} {names[0]}", f"{len(t['ties'])} {names[1]}",
                     f"{len(t['losses'])} {names[2]}",
                     ", ".join(t["losses"][:8]) + (" ..." if len(t["losses"]) > 8 else "")])
    return ReportTable(
        "tally", "Wins, ties and losses",
        f"Over the {len(card.conditions)} conditions, each policy against "
        f"{_label(card.reference)}: a win is a condition where the Wilcoxon signed-rank test "
        f"on the {card.sets} per-set differences gives an adjusted p < {card.alpha:g} "
        f"({card.correction_text}, per policy and measure) in the better direction. "
        "Helpfulness has no better direction and is counted above/below.",
        ["policy", "measure", "better", "wins", "ties", "losses", "lost in"], rows,
        full=True)


def _grids(res: EvaluateResult) -> tuple[dict[tuple[str, str], Any],
                                         dict[tuple[str, str], Any]]:
    """Per (policy, measure) the conditions' median per-set differences and where the
    paired test is significant (Holm-adjusted p below the level)."""
    card = res.scorecard
    n_i = max((int(c.split("_")[0][1:]) for c in card.conditions), default=-1) + 1
    n_a = max((int(c.split("_")[1][1:]) for c in card.conditions), default=-1) + 1
    diffs = {(p, m): np.full((n_i, n_a), np.nan) for p in card.policies for m in _NAMES}
    marks = {(p, m): np.zeros((n_i, n_a), dtype=bool) for p in card.policies for m in _NAMES}
    for t in card.paired:
        i, a = (int(x[1:]) for x in t.condition.split("_"))
        if (t.policy, t.measure) in diffs:
            diffs[(t.policy, t.measure)][i, a] = t.median_difference
            marks[(t.policy, t.measure)][i, a] = (math.isfinite(t.p_adjusted)
                                                  and t.p_adjusted < card.alpha
                                                  and t.direction != 0)
    return diffs, marks


def _block_table(res: EvaluateResult) -> ReportTable:
    card = res.scorecard
    rows = []
    for t in card.block_tests:
        scale, unit = (100.0, " points") if t.measure == "success" else (1.0, "")
        st = t.test
        needed = t.to_json()["sets_needed"]
        rows.append([_label(t.policy), t.block, _NAMES[t.measure], str(st.n_pairs),
                     f"{_fmt(scale * st.mean_difference, '.3g', True)}{unit} "
                     f"[{_fmt(scale * st.ci_low, '.3g', True)}, "
                     f"{_fmt(scale * st.ci_high, '.3g', True)}]",
                     _fmt(st.p, ".2g"), _fmt(t.p_adjusted, ".2g"), _fmt(st.min_p, ".2g"),
                     "—" if needed is None else str(needed), t.verdict])
    return ReportTable(
        "blocks", "Paired differences per block",
        f"Per policy, block of conditions and measure: the mean per-set difference (policy "
        f"minus {_label(card.reference)}) with its 95 % interval, and the Wilcoxon "
        "signed-rank test stratified by condition on those per-set differences (each "
        "condition's differences ranked within it; normal approximation, two-sided), "
        f"Holm-adjusted over the {len(card.blocks)} blocks of each policy and measure. The "
        "smallest p the test can reach with the run's sets, and the sets per condition it "
        f"needs to reach p < {card.alpha:g} after that correction; a test that cannot reach "
        "it says \"not enough sets\". These tests drive the gate.",
        ["policy", "block", "measure", "pairs", "mean difference [95 %]", "p",
         "adjusted p", "smallest p", "sets needed", "result"], rows,
        [False, False, False, True, True, True, True, True, True, False], full=True)


def _headline_text(res: EvaluateResult) -> list[str]:
    """Per evaluated policy, its difference to the reference over all conditions, with the
    interval and the stratified test's p, per measure."""
    card = res.scorecard
    out = []
    for p in card.policies:
        parts = [t.text() for m in _NAMES
                 if (t := card.block_test(p, "all", m)) is not None]
        out.append(f"{_label(p)} against {_label(card.reference)} over all "
                   f"{len(card.conditions)} conditions (mean per-set difference [95 %], "
                   "stratified paired p): " + "; ".join(parts) + ".")
    return out


def _claims_table(res: EvaluateResult) -> ReportTable:
    from sbc_cli.evaluate.claims import CLAIMS

    quote = {c.id: c for c in CLAIMS}
    rows = [[r.claim, f"\u201c{quote[r.claim].quote}\u201d ({quote[r.claim].section})",
             _label(r.policy), r.shown, r.cases_text, r.evidence]
            for r in res.claims]
    return ReportTable(
        "claims", "The paper's claims, re-asked",
        "Sentences the paper says of the bell-shaped policy, asked of every policy of the run "
        "with the accounting of sbc check: a case is evidence only when the run could have "
        "given the other answer; cases the run's world fixes (two policies that are one "
        "function, a rate no approach can lower) are certain, shown and never counted; a "
        "case whose test cannot reach the significance level with the run's sets is "
        "untestable (\"not enough sets\"). Verdicts on the evidence: yes in every case, "
        "partly in at least half, no otherwise, n/a without data. "
        + " ".join(f"{c.id}: {c.rule}" for c in CLAIMS),
        ["claim", "the paper", "policy", "verdict", "cases", "evidence"], rows,
        full=True, verdict_column=3)


def _tests_table(res: EvaluateResult) -> ReportTable:
    card = res.scorecard
    unpaired = {}
    for r in card.unpaired.to_dict(orient="records"):
        key = (f"i{int(r['intent_level'])}_a{int(r['autonomy_level'])}", r["policy"],
               r["measure"])
        unpaired[key] = r
    rows = []
    for t in card.paired:
        u = unpaired.get((t.condition, t.policy, t.measure), {})
        rows.append([t.condition, _label(t.policy), _NAMES[t.measure], str(t.n_pairs),
                     _fmt(t.median_difference, ".3g", True), _fmt(t.p, ".2g"),
                     _fmt(t.p_adjusted, ".2g"), _fmt(u.get("p", math.nan), ".2g"),
                     _fmt(u.get("p_adjusted", math.nan), ".2g")])
    return ReportTable(
        "tests", "Paired and unpaired tests per condition",
        f"Per condition and measure: the paired Wilcoxon signed-rank test on the per-set "
        f"differences (policy minus {_label(card.reference)}; median difference, p, adjusted "
        f"p) beside the paper's unpaired two-sided Mann-Whitney U on the approaches (p, "
        f"adjusted p; {card.correction_text}; "
        "success has no Mann-Whitney test: its rates are in the headline).",
        ["condition", "policy", "measure", "pairs", "median diff", "paired p",
         "paired adjusted p", "Mann-Whitney p", "Mann-Whitney adjusted p"], rows,
        [False, False, False, True, True, True, True, True, True])


def _figures(res: EvaluateResult, config: Config) -> list[ReportFigure]:
    from sbc_cli.report.figures import alpha_profiles, difference_grid, fig15a_trajectories
    from sbc_cli.sim.illustration import run_illustration

    card = res.scorecard
    names = card.all_policies
    diffs, marks = _grids(res)
    reach = ("a black dot marks a condition whose paired test gives an adjusted p < "
             f"{card.alpha:g} ({card.correction_text})" if card.conditions_reachable else
             f"no condition can be marked: with {card.sets} sets per condition no paired "
             f"test can reach p < {card.alpha:g} after {card.correction_text} (not enough "
             f"sets; {card.condition_sets_needed} needed)")
    out = [_png(difference_grid(diffs, marks, card.policies, list(_NAMES), BETTER,
                                card.reference, {"success": 100.0},
                                {"success": "points", "completion_time": "s"}),
                "grid", "Figure 1", "Where each policy is better and worse",
                f"Each condition (intent level i, autonomy level a) coloured by the median "
                f"of its per-set differences to {_label(card.reference)} (the value in the "
                "cell; success in percentage points): green on the better side, red on the "
                "worse (for helpfulness, which has no better side, orange above and purple "
                f"below); {reach}. Policies: " + _policy_list(card.policies) + ".",
                "grids of conditions coloured by the difference to the reference per policy "
                "and measure")]
    out.append(_png(alpha_profiles(config, names), "alpha", "Figure 2",
                    "alpha over distance",
                    "The robot's weight alpha against the distance to its target at low and "
                    "high confidences (the paper's Fig. 4a-b estimates), for "
                    + _policy_list(names) + ". The grey line marks alpha = 0.5, the dotted "
                    f"line D = {config.model.D:g} m.",
                    "alpha curves of every policy at low and high confidence"))
    illus = run_illustration(config, policies=tuple(names))
    out.append(_png(fig15a_trajectories(illus), "illustration", "Figure 3",
                    "The policy illustration",
                    f"The 2D illustration (the paper's Fig. 15a): a target "
                    f"{1000 * float(np.linalg.norm(illus.target)):.0f} mm away, the robot's "
                    f"target {1000 * illus.offset:.0f} mm off it, Theta = "
                    f"{illus.Theta_deg:g} deg; trajectories of " + _policy_list(names) +
                    ", each with its outcome in the legend.",
                    "end-effector trajectories of every policy in the 2D illustration"))
    return out


def scorecard_sections(res: EvaluateResult, config: Config) -> list[ReportSection]:
    """The page's sections, in order."""
    card = res.scorecard
    figs = _figures(res, config)
    summary = [f"{_label(p)}: " + "; ".join(
        f"{_NAMES[m]} {len(card.tallies[(p, m)]['wins'])}/"
        f"{len(card.tallies[(p, m)]['ties'])}/{len(card.tallies[(p, m)]['losses'])}"
        for m in _NAMES) for p in card.policies]
    sections = [ReportSection("headline", "Headline", paragraphs=[
        f"{', '.join(_label(p) for p in card.policies)} against the reference "
        f"{_label(card.reference)} on the paper's protocol: {len(card.conditions)} "
        f"conditions, {card.sets} paired set(s) each, seed {res.seed}; every policy of the "
        f"run ({', '.join(_label(p) for p in card.all_policies)}) started from the same "
        "initial conditions.", *_headline_text(res),
        "Wins/ties/losses per condition and measure: " + " | ".join(summary)
        + ("" if card.conditions_reachable else " (not enough sets: no condition can "
           "reach significance, so these ties say nothing)")],
        tables=[_headline_table(res), _block_table(res)], notes=list(card.notes))]
    sections.append(ReportSection("outcomes", "Where it wins and loses",
                                  figures=[figs[0]], tables=[_tally_table(res)]))
    sections.append(ReportSection("claims", "The paper's claims, re-asked",
                                  tables=[_claims_table(res)]))
    sections.append(ReportSection("policies", "The policies", figures=figs[1:]))
    if card.gate_measures:
        items = [g.text for g in card.gate] or ["every policy passes"]
        sections.append(ReportSection(
            "gate", "The gate (--fail-if-worse)", paragraphs=[
                f"Measures: {', '.join(card.gate_measures)}; a policy fails when it is worse "
                f"than {_label(card.reference)} with significance over the conditions of a "
                f"block (the stratified paired test, adjusted p < {card.alpha:g}, Holm over "
                f"the blocks) or in a condition (adjusted paired p < {card.alpha:g}, "
                f"{card.correction_text}), or worse overall by more than the margin ("
                + ", ".join(f"{k} {v:g}" for k, v in card.margins.items()) + ").",
                "What each part can test with this run's sets: "
                + "; ".join(card.gate_parts()) + "."],
            items=items, counts={"failed" if card.gate else "passed": max(1, len(card.gate))}))
    sections.append(ReportSection("tests", "Tests per condition", tables=[_tests_table(res)]))
    return sections


def render_scorecard(res: EvaluateResult, config: Config) -> str:
    """The scorecard page's HTML."""
    from sbc_cli.report.render import _environment

    card = res.scorecard
    facts = [("policies", ", ".join(_label(p) for p in card.policies)),
             ("reference", _label(card.reference)), ("conditions", str(len(card.conditions))),
             ("sets per condition", str(card.sets)), ("seed", str(res.seed)),
             ("approaches", str(len(res.table))), ("config digest", config.digest())]
    title = f"sbc evaluate: {', '.join(_label(p) for p in card.policies)} against " \
            f"{_label(card.reference)}"
    sections = scorecard_sections(res, config)
    return _environment().get_template("scorecard.html").render(
        title=title, version=__version__, sections=sections, facts=facts,
        badges=[s for s in sections if s.counts], partial=False)
