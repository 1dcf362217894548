"""The paper's experiment findings as data, evaluated on experiment sessions.

Each `Finding` here is one statement of the paper's "Results of the
Experiments" (and of the Discussion where it speaks of the experiments):
an id, the statement, a rule generated from the parameters it uses (the
experiment thresholds `stats.exp_thresholds`, the condition table of
`[experiment]`, and the tolerances of `sbc_cli.check.tolerances`), and a
check over the `ExpView` (`sbc_cli.check.exp_view`) of the `ExperimentData`
of `sbc_cli.stats.experiment`. The findings that compare policies per
condition are `PerCondition` data (`sbc_cli.check.predicates`), those along
one uncertainty `Trend`s, the others hand-written in
`sbc_cli.check.exp_checks`. Results are the simulation findings'
`FindingResult`s, so `sbc check`, its JSON and the report list both kinds
alike.

The verdict rules are those of the simulation findings (docs/findings.md,
`sbc_cli.check.rules`): a claim over a set of cases is "yes" when it holds
in all of them, "partly" in at least half, "no" otherwise; "most" is more
than half. "Significant" is p < exp_thresholds[1] (the paper's circle,
0.05) and "highly significant" p < exp_thresholds[0] (its dot, 0.01),
two-sided Mann-Whitney U against the bell-shaped policy per condition.
Medians compare the policies. "Low" and "high" uncertainty are the smaller
and larger wrong-target period and autonomy offset among the configured
conditions. A claim whose test cannot reach its threshold with the sample
sizes present (the smallest possible Mann-Whitney p is not below it) is
"untestable". The comparison with simulations uses rows at the
experiment's own levels: the inputs' when they hold them, else the small
simulation `sbc check` runs (`sbc_cli.check.levels`) and hands in. This
module evaluates; it must not read files, run anything or print.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import pandas as pd

from sbc_cli.check import exp_checks as chk
from sbc_cli.check.exp_checks import Trend, falls, portion, rises
from sbc_cli.check.exp_view import ExpView
from sbc_cli.check.levels import LEVELS_SEED, LEVELS_SETS, LevelsRun
from sbc_cli.check.predicates import (
    Case,
    Holds,
    PerCondition,
    Tally,
    Versus,
    above,
    at_least,
    at_most,
)
from sbc_cli.check.rules import Finding, FindingResult, Outcome, num, pct_whole, pval, verdict_most
from sbc_cli.check.tolerances import (
    CLOSE,
    GREATLY,
    LOW_MARGIN,
    PAPER_BELL_OVER_NEGATIVE,
    PAPER_NEGATIVE_HIGHEST,
    PAPER_POLICIES,
    PAPER_POSITIVE_LOW,
    SMALL,
)
from sbc_cli.config import Config
from sbc_cli.stats.experiment import SCORE_MEASURES, ExperimentData
from sbc_cli.stats.ranks import min_mann_whitney_p as min_mannwhitney_p

__all__ = [
    "EXPERIMENT_FINDINGS",
    "evaluate_experiment_findings",
    "experiment_finding_ids",
    "min_mannwhitney_p",
]

SECTION_SUCCESS = "Results of the Experiments/Success Rate and Completion Time"
SECTION_HELPFULNESS = "Results of the Experiments/Helpfulness"
SECTION_FRIENDLINESS = "Results of the Experiments/Friendliness"
SECTION_QUESTIONNAIRE = "Results of the Experiments/Questionnaires"
SECTION_DISCUSSION = "Discussion/Simulations and Experiments"


# --------------------------------------------------------------------------- comparisons


def _among_all(v: ExpView) -> list[str]:
    """The conditions with approaches of all three policies."""
    return list(v.conditions)


def _others(k: Case) -> str:
    """The other policies' values, "a/b" (a `Case` compared with the others' extreme)."""
    return "/".join(num(x) for x in k.values.values())


def _three_of_four(k: int, n: int) -> str:
    """"In three uncertainty conditions": yes for exactly three of four (scaled), partly one
    off (two or four), else no."""
    want, of = PAPER_NEGATIVE_HIGHEST
    off = abs(k - want * n / of)
    return "yes" if off <= 0.5 else "partly" if off <= 1.0 else "no"


def _negative_highest_what(t: Tally) -> str:
    k, n = sum(t.parts.holds), len(t.parts.holds)
    want, of = PAPER_NEGATIVE_HIGHEST
    return (f"negative's median helpfulness the highest (ties count) in {k} of {n} conditions "
            f"(paper: {want} of {of}, {want * n / of:g} here)")


def _lowest_score(m: str) -> Versus:
    return Versus("positive", m, ("negative", "bell"), holds=at_most, against="min",
                  name=lambda k: f"{k.label} {portion(m)}: positive {k.mine:g}, others "
                  f"{k.values['negative']:g}/{k.values['bell']:g}")


def _not_significant(policy: str) -> Versus:
    return Versus(policy, "help", ("bell",), test="same",
                  name=lambda k: f"{k.label}: {pval(k.p)}")


_BELL_MOST_SUCCESSFUL = PerCondition(
    _among_all, missing="conditions with all three policies",
    versus=(Versus("bell", "rate", ("positive", "negative"), holds=at_least, against="max",
                   name=lambda k: f"{k.label}: bell {pct_whole(k.mine)}, best other "
                   f"{pct_whole(k.theirs)}"),),
    report=Holds("bell's success rate >= both others'"))

_POSITIVE_FAST = PerCondition(
    lambda v: [c for c in v.conditions if all(v.cell(c, p).n_time for p in PAPER_POLICIES)],
    missing="conditions where every policy has a success",
    versus=(Versus("positive", "time", ("negative", "bell"), holds=at_most, against="min",
                   name=lambda k: f"{k.label}: positive {num(k.mine, '.1f')} s, negative "
                   f"{num(k.values['negative'], '.1f')} s, bell "
                   f"{num(k.values['bell'], '.1f')} s"),),
    report=Holds("positive's median completion time the lowest"))

_HELP_NEGATIVE_HIGHEST = PerCondition(
    _among_all, missing="conditions with all three policies",
    versus=(Versus("negative", "help", ("positive", "bell"), holds=at_least, against="max",
                   name=lambda k: f"{k.label}: negative {num(k.mine)}, others {_others(k)}"),),
    report=Holds(_negative_highest_what, claim=_three_of_four))

_HELP_NEGATIVE_MOSTLY_SAME = PerCondition(
    _among_all, missing="conditions with all three policies",
    versus=(_not_significant("negative"),),
    report=Holds("negative vs bell helpfulness not significant", claim=verdict_most))

_HELP_POSITIVE_SAME = PerCondition(
    _among_all, missing="conditions with all three policies",
    versus=(_not_significant("positive"),),
    report=Holds("positive vs bell helpfulness not significant"))

_FRIEND_NEGATIVE_LEAST = PerCondition(
    _among_all, missing="conditions with all three policies",
    versus=(Versus("negative", "friend", ("positive", "bell"), holds=at_most, against="min",
                   name=lambda k: f"{k.label}: negative {num(k.mine)}, others {_others(k)}"),),
    report=Holds("negative's median friendliness the lowest"))

_QUEST_POSITIVE_LOWEST = PerCondition(
    lambda v: list(v.score_conditions),
    missing="questionnaires of all three policies in one condition",
    versus=tuple(_lowest_score(m) for m in SCORE_MEASURES),
    report=Holds("positive's median score the lowest"))

_POSITIVE_MORE_STANDSTILL = PerCondition(
    lambda v: [c for c in v.conditions if all(len(v.samples.get((c, p, "standstill_s"), []))
                                              for p in PAPER_POLICIES)],
    missing="the standstill time (standstill_s) of every policy's approaches",
    versus=(Versus("positive", "standstill_s", ("negative", "bell"), holds=above,
                   against="max",
                   name=lambda k: f"{k.label}: positive {k.mine:.2f} s, negative "
                   f"{k.values['negative']:.2f} s, bell {k.values['bell']:.2f} s"),),
    report=Holds("positive's median standstill time per approach above both others'",
                 claim=verdict_most))


_POSITIVE_RATE_AUTONOMY = Trend("positive", "autonomy", "rate", falls,
                                 "positive's success rate falls with autonomy uncertainty",
                                 pct_whole)
_NEGATIVE_RATE_INTENT = Trend("negative", "intent", "rate", falls,
                               "negative's success rate falls with intent uncertainty", pct_whole)
_POSITIVE_HELP_AUTONOMY = Trend("positive", "autonomy", "help", falls,
                                 "positive's median helpfulness falls with autonomy "
                                 "uncertainty", num)
_POSITIVE_FRIEND_AUTONOMY = Trend("positive", "autonomy", "friend", falls,
                                   "positive's median friendliness falls with autonomy "
                                   "uncertainty", num)
_POSITIVE_FRIEND_INTENT = Trend("positive", "intent", "friend", rises,
                                 "positive's median friendliness rises with intent "
                                 "uncertainty", num)
_NEGATIVE_FRIEND_AUTONOMY = Trend(
    "negative", "autonomy", "friend", lambda low, high: 0 < high - low < SMALL,
    f"negative's median friendliness rises a little (by less than {SMALL:g}) with autonomy "
    "uncertainty", num)


# --------------------------------------------------------------------------- the findings


_ALL = "cases: {}; yes if it holds in every case, partly if in at least half, else no"
_MOST = "cases: {}; yes in more than half, partly in at least a quarter, else no"


def _sig(c: Config) -> str:
    return f"p < {c.stats.exp_thresholds[1]:g}"


def _strong(c: Config) -> str:
    return f"p < {c.stats.exp_thresholds[0]:g}"


def _conds(c: Config) -> str:
    return ", ".join(c.experiment.conditions)


def _f_(fid: str, section: str, statement: str, rule: Callable[[Config], str],
        check: Callable[[ExpView], Outcome]) -> Finding:
    return Finding(fid, section, statement, rule, "experiment", check)


EXPERIMENT_FINDINGS: tuple[Finding, ...] = (
    _f_("exp-bell-most-successful", SECTION_SUCCESS,
        "\"It is evident that the bell-shaped policy is the most effective arbitration policy "
        "among all uncertainty conditions. Overall, the bell-shaped policy had the highest "
        "success rate.\"",
        lambda c: "In each condition the bell-shaped policy's success rate is >= both others' "
                  "(ties count); " + _ALL.format("conditions"),
        _BELL_MOST_SUCCESSFUL),
    _f_("exp-bell-above-negative", SECTION_SUCCESS,
        "\"[The bell-shaped policy's success rate] was higher by 6% than the negative policy "
        "on average ... The success rate of the negative policy was close to the bell-shaped "
        "policy.\"",
        lambda c: "Mean over conditions of bell minus negative success rate: yes when above 0 "
                  f"and at most {100 * CLOSE * PAPER_BELL_OVER_NEGATIVE:g} points ({CLOSE:g} "
                  f"times the paper's {100 * PAPER_BELL_OVER_NEGATIVE:g}), partly when larger, "
                  "no when <= 0.",
        chk.bell_over_negative),
    _f_("exp-bell-greatly-above-positive", SECTION_SUCCESS,
        "\"[The bell-shaped policy's success rate] was greatly higher than the positive "
        "policy.\"",
        lambda c: f"Mean over conditions of bell minus positive success rate: yes at >= "
                  f"{100 * GREATLY:g} points, partly when above 0, else no.",
        chk.bell_greatly_over_positive),
    _f_("exp-positive-as-low-as-37", SECTION_SUCCESS,
        "\"The positive policy failed a lot during the experiment, and in two settings, it had "
        "a success rate that was low as 37%.\"",
        lambda c: "Yes when the positive policy's success rate is the lowest of the three in "
                  f"every condition and at most {100 * (PAPER_POSITIVE_LOW + LOW_MARGIN):g} % "
                  f"(the paper's {100 * PAPER_POSITIVE_LOW:g} % plus {100 * LOW_MARGIN:g} "
                  "points) in at least two; partly when one of the two holds; else no.",
        chk.positive_as_low),
    _f_("exp-positive-fast-when-successful", SECTION_SUCCESS,
        "\"The successful trials of using the positive policy had a very low completion "
        "time.\"",
        lambda c: "In each condition the positive policy's median completion time (successes "
                  "only) is <= both others'; " + _ALL.format("conditions with successes of "
                                                             "every policy"),
        _POSITIVE_FAST),
    _f_("exp-negative-slower-significant", SECTION_SUCCESS,
        "\"[The negative policy's] completion time was much longer than the bell-shaped "
        "policy, and their difference was statistically significant.\"",
        lambda c: "In each condition the negative policy's median completion time is above "
                  f"the bell-shaped one's with {_sig(c)} (two-sided Mann-Whitney U, successes "
                  "only); untestable where the sample sizes cannot reach it; "
                  + _ALL.format("conditions"),
        chk.negative_slower),
    _f_("exp-bell-stable", SECTION_SUCCESS,
        "\"The bell-shaped policy stably functioned well in four uncertainty conditions, as "
        "its accuracy and completion time had small variances.\"",
        lambda c: "The range over the conditions of the bell-shaped policy's success rate and "
                  "of its median completion time are each <= the positive's and the "
                  "negative's; " + _ALL.format("2 measures x 2 policies"),
        chk.bell_stable),
    _f_("exp-positive-lower-with-high-autonomy", SECTION_SUCCESS,
        "\"The positive policy had a lower success rate when the autonomy uncertainty was "
        "high.\"",
        lambda c: "The positive policy's success rate is lower at the high autonomy offset "
                  "than at the low one, at each wrong-target period (conditions "
                  f"{_conds(c)}); " + _ALL.format("pairs of conditions"),
        _POSITIVE_RATE_AUTONOMY),
    _f_("exp-negative-lower-with-high-intent", SECTION_SUCCESS,
        "\"The negative policy was sensitive to the increase of intent uncertainty.\"",
        lambda c: "The negative policy's success rate is lower at the long wrong-target period "
                  "than at the short one, at each autonomy offset; "
                  + _ALL.format("pairs of conditions"),
        _NEGATIVE_RATE_INTENT),
    _f_("exp-help-negative-highest", SECTION_HELPFULNESS,
        "\"The negative policy had the highest helpfulness in three uncertainty "
        "conditions.\"",
        lambda c: "Count the conditions where the negative policy's median helpfulness is >= "
                  f"both others' (ties count): yes for exactly {PAPER_NEGATIVE_HIGHEST[0]} of "
                  f"{PAPER_NEGATIVE_HIGHEST[1]} (scaled to the conditions present), partly one "
                  "off, else no.",
        _HELP_NEGATIVE_HIGHEST),
    _f_("exp-help-negative-mostly-not-significant", SECTION_HELPFULNESS,
        "\"However, their differences were not statistically significant in most uncertainty "
        "conditions.\"",
        lambda c: f"Negative vs bell-shaped helpfulness is not significant ({_sig(c)} fails) in "
                  "most conditions: yes above one half, partly from one quarter, else no.",
        _HELP_NEGATIVE_MOSTLY_SAME),
    _f_("exp-help-positive-same-as-bell", SECTION_HELPFULNESS,
        "\"The helpfulness of the positive and bell-shaped policies was close and not "
        "statistically different.\"",
        lambda c: f"Positive vs bell-shaped helpfulness not significant ({_sig(c)} fails) in "
                  "each condition; " + _ALL.format("conditions"),
        _HELP_POSITIVE_SAME),
    _f_("exp-help-bell-stable-negative-varies", SECTION_HELPFULNESS,
        "\"The bell-shaped policy's helpfulness was relatively stable, while the negative "
        "policy varied the most.\"",
        lambda c: "Range over the conditions of each policy's median helpfulness: the "
                  "bell-shaped one's the smallest and the negative one's the largest; "
                  + _ALL.format("the two claims"),
        chk.help_spread),
    _f_("exp-help-negative-falls", SECTION_HELPFULNESS,
        "\"The negative policy's helpfulness was decreasing when increasing either type of "
        "uncertainty, and reached its lowest when both types of uncertainty were high.\"",
        lambda c: "The negative policy's median helpfulness falls from each condition to the "
                  "one with one uncertainty raised, and is lowest where both are high; "
                  + _ALL.format("pairs of conditions, and the lowest"),
        chk.help_negative_falls),
    _f_("exp-help-positive-higher-low-autonomy", SECTION_HELPFULNESS,
        "\"The positive policy's helpfulness was higher when the autonomy uncertainty was "
        "low.\"",
        lambda c: "The positive policy's median helpfulness is higher at the low autonomy "
                  "offset than at the high one, at each wrong-target period; "
                  + _ALL.format("pairs of conditions"),
        _POSITIVE_HELP_AUTONOMY),
    _f_("exp-friend-bell-most-friendly", SECTION_FRIENDLINESS,
        "\"The bell-shaped policy was the most friendly across all uncertainty conditions, and "
        "its friendliness advantage is apparent and statistically significant.\"",
        lambda c: "In each condition the bell-shaped policy's median friendliness is >= both "
                  f"others' and both differences have {_sig(c)}; untestable where the sample "
                  "sizes cannot reach it; " + _ALL.format("conditions"),
        chk.friend_bell_best),
    _f_("exp-friend-negative-least", SECTION_FRIENDLINESS,
        "\"In contrast, the negative policy was the most unfriendly.\" (the Discussion: the "
        "positive policy's friendliness was higher than the negative one)",
        lambda c: "In each condition the negative policy's median friendliness is <= both "
                  "others'; " + _ALL.format("conditions"),
        _FRIEND_NEGATIVE_LEAST),
    _f_("exp-friend-bell-stable", SECTION_FRIENDLINESS,
        "\"The distribution of the bell-shaped policy's friendliness did not change much with "
        "varying uncertainty conditions.\"",
        lambda c: "Range over the conditions of the bell-shaped policy's median friendliness "
                  "<= the positive's and the negative's; " + _ALL.format("the two policies"),
        chk.friend_bell_stable),
    _f_("exp-friend-positive-falls-autonomy", SECTION_FRIENDLINESS,
        "\"The positive policy's friendliness decreased when autonomy uncertainty was "
        "increased.\"",
        lambda c: "The positive policy's median friendliness is lower at the high autonomy "
                  "offset than at the low one, at each wrong-target period; "
                  + _ALL.format("pairs of conditions"),
        _POSITIVE_FRIEND_AUTONOMY),
    _f_("exp-friend-positive-rises-intent", SECTION_FRIENDLINESS,
        "\"There was a friendliness increase for the positive policy when intent uncertainty "
        "was higher.\"",
        lambda c: "The positive policy's median friendliness is higher at the long "
                  "wrong-target period than at the short one, at each autonomy offset; "
                  + _ALL.format("pairs of conditions"),
        _POSITIVE_FRIEND_INTENT),
    _f_("exp-friend-negative-rises-autonomy", SECTION_FRIENDLINESS,
        "\"There was a small friendliness increase for the negative policy when the autonomy "
        "uncertainty was higher.\"",
        lambda c: "The negative policy's median friendliness is higher at the high autonomy "
                  f"offset than at the low one by less than {SMALL:g} (small), at each "
                  "wrong-target period; " + _ALL.format("pairs of conditions"),
        _NEGATIVE_FRIEND_AUTONOMY),
    _f_("exp-quest-bell-highest", SECTION_QUESTIONNAIRE,
        "\"It is apparent that the bell-shaped policy had the highest scores.\"",
        lambda c: "Over all conditions, the bell-shaped policy's median score is >= both "
                  "others' for the positive portion and for the (reverse-scored) negative "
                  f"portion (statements {list(c.experiment.positive_statements)} positive); "
                  + _ALL.format("the two portions"),
        chk.quest_bell_highest),
    _f_("exp-quest-moderately-different-from-negative", SECTION_QUESTIONNAIRE,
        "\"Its score distribution was moderately different from the negative policy.\"",
        lambda c: "\"Moderately\" is the paper's circle marker: per condition and portion, "
                  f"bell-shaped vs negative scores with {c.stats.exp_thresholds[0]:g} <= p < "
                  f"{c.stats.exp_thresholds[1]:g} (two-sided Mann-Whitney U, as Fig. 14 marks "
                  "each condition); a majority claim (" + _MOST.format(
                      "(condition, portion)") + "); a case whose sample sizes cannot reach "
                  f"{_sig(c)} is untestable",
        chk.quest_negative_moderate),
    _f_("exp-quest-significantly-different-from-positive", SECTION_QUESTIONNAIRE,
        "\"[Its score distribution was] significantly different from the positive policy.\"",
        lambda c: "Per condition and portion, bell-shaped vs positive scores with "
                  f"{_strong(c)} (two-sided Mann-Whitney U, the paper's solid dot); a majority "
                  "claim (" + _MOST.format("(condition, portion)") + "); a case whose sample "
                  f"sizes cannot reach {_strong(c)} is untestable",
        chk.quest_positive_significant),
    _f_("exp-quest-positive-lowest", SECTION_QUESTIONNAIRE,
        "\"The positive policy had the lowest score in all the uncertainty conditions.\"",
        lambda c: "In each condition the positive policy's median score is <= both others', "
                  "for each portion; " + _ALL.format("conditions x portions"),
        _QUEST_POSITIVE_LOWEST),
    _f_("exp-quest-order", "Discussion/Overall Evaluations",
        "\"The bell-shaped had the highest subjective scores followed by the negative policy "
        "then the positive policy.\"",
        lambda c: "Over all conditions, median scores strictly in the order bell-shaped > "
                  "negative > positive, for each portion; " + _ALL.format("the two portions"),
        chk.quest_order),
    _f_("exp-quest-bell-similar-across-conditions", SECTION_QUESTIONNAIRE,
        "\"The score distributions of the bell-shaped policy in various uncertainty "
        "conditions were similar.\"",
        lambda c: "Per portion, a Kruskal-Wallis test of the bell-shaped policy's scores over "
                  f"the conditions ({_conds(c)}) is not significant (p >= "
                  f"{c.stats.exp_thresholds[1]:g}); " + _ALL.format("the two portions"),
        chk.quest_bell_similar),
    _f_("exp-quest-positive-hh-lowest", SECTION_QUESTIONNAIRE,
        "\"The positive policy had consistently low scores in three uncertainty conditions, "
        "and its score in the condition of high intent and high autonomy uncertainties was "
        "the lowest.\"",
        lambda c: "Per portion, the positive policy's median score in the condition with the "
                  "longer wrong-target period and the larger offset is <= its median in each "
                  "other condition (ties count); " + _ALL.format("the two portions"),
        chk.quest_positive_hh_lowest),
    _f_("exp-quest-negative-higher-low-autonomy", SECTION_QUESTIONNAIRE,
        "\"It seems that the negative policy was evaluated higher when the autonomy "
        "uncertainty was low.\"",
        lambda c: "The negative policy's median score is higher at the small autonomy offset "
                  "than at the large one, at each wrong-target period and for each portion; "
                  + _ALL.format("(pair of conditions, portion)"),
        chk.quest_negative_low_autonomy),
    _f_("exp-positive-not-as-low-as-simulated", SECTION_DISCUSSION,
        "\"In experiments, the positive policy still had the lowest success rates, but they "
        "were not that low as in the simulations.\"",
        lambda c: "Per experiment condition: the positive policy's success rate is <= both "
                  "others' and above its rate in a simulation at the same wrong-target period "
                  "and offset under the simulation's trial rules (periods "
                  f"{', '.join(f'{t:g}' for t in sorted(set(c.experiment.condition_intent_s)))} "
                  "s, offsets "
                  f"{', '.join(f'{o:g}' for o in sorted(set(c.experiment.condition_autonomy_m)))}"
                  " m): the inputs' rows at those levels, else a simulation sbc check runs "
                  f"({LEVELS_SETS} sets, seed {LEVELS_SEED}); "
                  + _ALL.format("(condition, claim)"),
        chk.positive_not_as_low),
    _f_("exp-positive-more-standstill", SECTION_DISCUSSION,
        "\"In addition, there were more standstill moments when using the positive policy in "
        "experiments.\"",
        lambda c: "Per condition, the median standstill time of an approach (standstill_s: "
                  "the human input and the command both at most metrics.zero_speed = "
                  f"{c.metrics.zero_speed:g} m/s, where F = 1) is higher for the positive "
                  "policy than for each other; "
                  "a claim about most conditions (" + _MOST.format("conditions") + ")",
        _POSITIVE_MORE_STANDSTILL),
)
"""Every experiment finding, in the paper's order."""


def experiment_finding_ids() -> list[str]:
    """The ids of `EXPERIMENT_FINDINGS`, in order."""
    return [f.id for f in EXPERIMENT_FINDINGS]


def evaluate_experiment_findings(ed: ExperimentData, config: Config,
                                 simulation: pd.DataFrame | None = None,
                                 findings: Sequence[Finding] = EXPERIMENT_FINDINGS,
                                 levels: LevelsRun | None = None) -> list[FindingResult]:
    """Evaluate every experiment finding on the experiment data.

    `simulation` are the inputs' simulated rows; `levels` the simulation `sbc check` ran
    at the experiment's levels when those rows hold none (`sbc_cli.check.levels`).
    """
    view = ExpView(ed, config, simulation, levels)
    return [f.result(view) for f in findings]
