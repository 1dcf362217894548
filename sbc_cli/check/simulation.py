"""The paper's qualitative simulation findings as data, and their evaluation.

Each `Finding` is one statement of the paper's "Results of the Simulations"
or "Policy Illustration" sections: an id, the statement (quoted or closely
paraphrased) with its section, the rule that decides the verdict (with every
threshold stated; `$sig` and the like are filled in from the values it is
evaluated with) and its check. The findings that compare a measure between
policies over a condition filter are written here as data, `PerCondition`s
of `sbc_cli.check.predicates`; the others are the hand-written checks of
`sbc_cli.check.sim_checks` and `sbc_cli.check.illus_checks`. All of them
read one `SimData` (`sbc_cli.check.sim_view`) and the run's `World`
(`sbc_cli.check.construction`); the verdict rules are those of
`sbc_cli.check.rules` (docs/findings.md): a claim about a set of cases is
"yes" when it holds in all of them, "partly" when it holds in at least
half, "no" otherwise; a claim about "most" cases is "yes" above one half,
"partly" from one quarter. "Significant" is p < thresholds[1] of the
compare result (the paper's circle level, 0.01); "the same" is not
significant at that level. A case that holds *by construction* of the
model under the run's config is labelled so and carries no evidence. This
module evaluates; it must not read files, run the simulator or print.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import pandas as pd

from sbc_cli.check import illus_checks as ill
from sbc_cli.check import sim_checks as chk
from sbc_cli.check.construction import STALL_ALPHA, World
from sbc_cli.check.predicates import (
    PerCondition,
    Summary,
    Tally,
    Versus,
    above,
    at_least,
    below,
    less_than_by,
)
from sbc_cli.check.rules import (
    VERDICTS,
    Finding,
    FindingResult,
    Outcome,
    listing,
    num,
    pct,
    pval,
)
from sbc_cli.check.sim_view import SimData, levels
from sbc_cli.check.tolerances import (
    AROUND,
    COUNT_TOLERANCE,
    GAP_TOLERANCE,
    GREAT,
    HALF_CONTROL,
    HARDLY,
    ILLUS_MID,
    ILLUS_NEAR,
    MAJORITY_FAILURES,
    NEAR_ONE,
    PAPER_BELL_FASTER,
    PAPER_F_GAP,
    PAPER_START_F,
    PAPER_TIMES,
    SLIGHT,
    SPREAD_FACTOR,
    TIME_TOLERANCE,
    UNDERMINED,
)
from sbc_cli.config import Config
from sbc_cli.sim.illustration import Illustration
from sbc_cli.stats.compare import CompareResult

__all__ = [
    "FINDINGS",
    "SECTION_DISCUSSION",
    "SECTION_FRIENDLINESS",
    "SECTION_HELPFULNESS",
    "SECTION_ILLUSTRATION",
    "SECTION_SUCCESS",
    "VERDICTS",
    "Finding",
    "FindingResult",
    "evaluate_findings",
    "finding_ids",
]

SECTION_SUCCESS = "Results of the Simulations/Success Rate and Completion Time"
SECTION_HELPFULNESS = "Results of the Simulations/Helpfulness"
SECTION_FRIENDLINESS = "Results of the Simulations/Friendliness"
SECTION_ILLUSTRATION = "Discussion/Policy Illustration"
SECTION_DISCUSSION = "Discussion/Simulations and Experiments"


# --------------------------------------------------------------------------- by construction
# What holds by construction is not listed here: every comparison is asked of the run's world
# (`Versus.certainty`: policies that are one function, rates fixed at 100 %), so no finding
# carries a hand-made waiver.


def _same_as_bell(measure: str) -> Versus:
    """Positive vs bell on a measure, "not significantly different" (certain where the two
    are one policy)."""
    return Versus("positive", measure, ("bell",), test="same",
                  name=lambda k: f"{k.label} positive vs bell {pval(k.p)}")


# --------------------------------------------------------------------------- comparisons


def _faster_count(t: Tally) -> str:
    data = t.view
    n = sum(data.value(c, "negative", "time") < data.value(c, "bell", "time") for c in t.conds)
    return f"The negative median is the faster one in {n} of {len(t.conds)}."


def _example_below(t: Tally) -> str:
    data, ex = t.view, t.conds[-1]
    return (f"bell's median helpfulness below positive's in {t.count} conditions (e.g. "
            f"{data.label(ex)}: bell {num(data.value(ex, 'bell', 'help'))}, positive "
            f"{num(data.value(ex, 'positive', 'help'))})")


_BELL_BEST = PerCondition(
    levels(), missing="conditions with all three policies",
    versus=(Versus("bell", "rate", ("positive", "negative"), holds=at_least, against="max",
                   name=lambda k: f"{k.label} bell {pct(k.mine)} vs " + ", ".join(
                       f"{p} {pct(r)}" for p, r in k.values.items())),),
    report=Summary(lambda t: "bell's rate >= the others' (comparisons not certain by "
                   f"construction) in {t.count} conditions", failing="beaten in",
                   details=lambda t: {"conditions": len(t.conds)}))

_L5_BELL_MORE = PerCondition(
    levels(intent=lambda i: i == 5), missing="intent L5 with all three policies",
    versus=(Versus("bell", "rate", ("negative", "positive"), holds=above,
                   name=lambda k: f"a{k.a}: bell {pct(k.mine)} vs {k.other} "
                   f"{pct(k.theirs)}"),),
    report=Summary(lambda t: f"intent L5: bell strictly more successful in {t.count} "
                   "comparisons (those certain by construction left out): "
                   + listing(t.names, 12)
                   if t.names else "intent L5: every comparison is certain by construction",
                   details=lambda t: {"conditions": len(t.conds)}))

_NEGATIVE_FASTER_LOW = PerCondition(
    levels(("negative", "bell"), lambda i: i <= 1, lambda a: a <= 1),
    missing="intent and autonomy L0-L1",
    versus=(Versus("negative", "time", ("bell",), holds=below, test="significant",
                   name=lambda k: f"{k.label} neg {num(k.mine, '.2f')} s vs bell "
                   f"{num(k.theirs, '.2f')} s ({pval(k.p)})"
                   + k.view.step_note(k.mine - k.theirs)),),
    report=Summary(lambda t: f"negative faster and significant in {t.count}: "
                   + "; ".join(t.names), counted=False, explain=_faster_count))

_HELP_NEGATIVE_HIGHEST = PerCondition(
    levels(), missing="conditions with all three policies",
    versus=(Versus("negative", "help", ("positive", "bell"), holds=above, against="max",
                   name=lambda k: f"{k.label} neg {num(k.mine)} vs {num(k.theirs)}"),),
    report=Summary(lambda t: f"negative's median helpfulness above both others' in "
                   f"{t.count} conditions", failing="not in", most=True))

_HELP_POSITIVE_EQUALS_BELL = PerCondition(
    levels(autonomy=lambda a: a == 0), missing="autonomy L0 with all three policies",
    versus=(_same_as_bell("help"),
            Versus("negative", "help", ("bell",), holds=above, test="significant",
                   name=lambda k: f"i{k.i}: neg {num(k.mine)} vs bell {num(k.theirs)} "
                   f"{pval(k.p)}")),
    report=Summary(lambda t: "autonomy L0: negative significantly higher (and positive = "
                   f"bell where not by construction) in {t.count} checks; "
                   + listing(t.names, 6)))

_HELP_SAME_LOW = PerCondition(
    levels(("positive", "bell"), lambda i: i <= 1, lambda a: a <= 1),
    missing="intent and autonomy L0-L1", versus=(_same_as_bell("help"),),
    report=Summary(lambda t: f"positive vs bell helpfulness not significant in {t.count} "
                   "conditions not equal by construction: " + listing(t.names)))

_HELP_BELL_DIFFERENT = PerCondition(
    levels(), missing="conditions with all three policies",
    versus=(Versus("bell", "help", ("negative", "positive"), test="significant",
                   # the low block: the more specific "not statistically different" stands
                   skip=lambda k: k.other == "positive" and k.i <= 1 and k.a <= 1,
                   name=lambda k: f"{k.label} vs {k.other} {pval(k.p)}"),),
    report=Summary(lambda t: "bell's helpfulness different from the other policy's with "
                   f"p < {t.view.t_sig:g} in {t.count} comparisons", failing="not in",
                   most=True))

_HELP_BELL_BELOW_POSITIVE = PerCondition(
    levels(("positive", "bell"), autonomy=lambda a: a >= 1,
           keep=lambda i, a: i >= 2 or a >= 2),
    missing="conditions with autonomy >= L1 outside the low block (both < L2)",
    versus=(Versus("bell", "help", ("positive",), holds=below, name=lambda k: k.label),),
    report=Summary(_example_below, counted=False))

_FRIEND_BELL_HIGHEST = PerCondition(
    levels(), missing="conditions with all three policies",
    versus=(Versus("bell", "friend", ("positive", "negative"), holds=above,
                   test="significant",
                   # the paper: the same at autonomy L0 (see friend-positive-equals-bell)
                   skip=lambda k: k.other == "positive" and k.a == 0,
                   name=lambda k: f"{k.label} bell {num(k.mine)} vs {k.other} "
                   f"{num(k.theirs)} ({pval(k.p)})"),),
    report=Summary(lambda t: f"bell higher and significantly different in {t.count} "
                   "comparisons", failing="not in",
                   when_none="comparisons of bell with another policy"))

_FRIEND_POSITIVE_EQUALS_BELL = PerCondition(
    levels(autonomy=lambda a: a == 0), missing="autonomy L0 with all three policies",
    versus=(_same_as_bell("friend"),
            Versus("bell", "friend", ("negative",), holds=above, test="significant",
                   name=lambda k: f"i{k.i}: bell {num(k.mine)} - neg {num(k.theirs)} = "
                   f"{k.mine - k.theirs:+.3f} ({pval(k.p)})"),
            # "slightly" holds where the uncertainties are low (the specific sentence)
            Versus("bell", "friend", ("negative",), holds=less_than_by(SLIGHT),
                   skip=lambda k: k.i > 1,
                   name=lambda k: f"i{k.i} slight: {k.mine - k.theirs:+.3f} < {SLIGHT:g}")),
    report=Summary(lambda t: "autonomy L0: bell significantly above negative at every "
                   f"intent level, by less than {SLIGHT:g} at L0-L1 (and positive = bell "
                   f"where not by construction), in {t.count} checks", failing="not in"))

_FRIEND_POSITIVE_LEAST = PerCondition(
    levels(autonomy=lambda a: a >= 1), missing="autonomy L1-L5 with all three policies",
    versus=(Versus("positive", "friend", ("bell", "negative"), holds=below,
                   test="significant",
                   name=lambda k: f"{k.label} pos {num(k.mine)} vs {k.other} "
                   f"{num(k.theirs)} ({pval(k.p)})"),),
    report=Summary(lambda t: "positive less friendly than bell and negative, significantly "
                   "(positive vs negative: an extra two-sided Mann-Whitney U), in "
                   f"{t.count} comparisons", failing="not in", counted=False))


# --------------------------------------------------------------------------- the list


_CASES = {
    "success-100-no-autonomy": "(condition, policy) cells",
    "success-100-negative-bell-with-autonomy": "(condition, policy) cells",
    "success-positive-under-20": "conditions", "success-intent-l5-lowers": "policies",
    "success-bell-best": "conditions",
    "success-l5-bell-more-successful": "(autonomy level, other policy) comparisons",
    "success-l5-rises-with-autonomy": "policies",
    "time-rises-with-uncertainty": "(policy, direction) pairs",
    "time-negative-faster-when-low": "conditions", "time-bell-faster-22-of-36": "conditions",
    "time-bell-efficient-overall": "pooled comparisons",
    "time-negative-advantage-shrinks": "rows and columns",
    "time-larger-steps-at-high-intent": "(policy, step) pairs",
    "help-negative-highest": "conditions", "help-bell-lowest-in-most": "conditions",
    "help-positive-equals-bell-no-autonomy": "checks",
    "help-autonomy-lowers": "(policy, condition) cells",
    "help-negative-bell-gap-shrinks": "intent levels",
    "help-positive-bell-same-when-low": "conditions",
    "help-bell-below-positive-at-higher": "conditions",
    "help-autonomy-widens-spread": "(policy, intent) pairs",
    "friend-bell-highest-significant": "(condition, policy) comparisons",
    "friend-positive-equals-bell-no-autonomy": "checks",
    "friend-autonomy-drops-positive": "checks",
    "friend-negative-bell-flat-with-autonomy": "(policy, intent) pairs",
    "friend-positive-least-friendly": "(condition, other policy) comparisons",
    "friend-larger-declines-at-high-intent": "(policy, step) pairs",
    "friend-bell-advantage-grows-with-intent": "checks",
    "illus-110mm-trends": "trends", "help-bell-different-from-others": "comparisons",
    "illus-stuck-trail-minus-one": "steps",
}
"""What a case of each finding is (the counts' noun); "checks" where not listed."""


def _finding(id: str, section: str, statement: str, rule: str,
             check: Callable[[SimData], Outcome], needs: str = "sweep") -> Finding:
    return Finding(id=id, section=section, statement=statement, rule=rule, needs=needs,
                   check=check, cases=_CASES.get(id, "checks"))


_ALL = ("yes if it holds in every case, partly if in at least half, else no")
_MOST = "yes in more than half of the cases, partly in at least a quarter, else no"
_L5_UNTESTABLE = (
    "A policy's case is untestable when it had no failure there and the tip could not stall "
    f"at the wrong bolt before re-inference: under the stall rule its alpha stays below "
    f"{STALL_ALPHA:g} $at_nominal of its target (the policy with the run's estimates), or no "
    "approach reached its wrong bolt by tau - W (W = $window s; from the run); untestable "
    "when every case is.")

FINDINGS: tuple[Finding, ...] = (
    _finding(
        "success-100-no-autonomy", SECTION_SUCCESS,
        "\"When no autonomy uncertainty was present and the intent uncertainty was not high "
        "(less than L5), three policies achieved a success rate of 100%.\"",
        f"Each policy's success rate is exactly 100 % at autonomy L0, intent L0-L4; cases: "
        f"(condition, policy) cells; {_ALL}. Certain where the run's world makes a "
        f"failure there impossible (the stall rule, stuck_nominal_radius <= the success "
        f"radius, no stall's anchor within reach of a wrong bolt before re-inference below "
        f"L5, and every approach succeeding before the time limit; docs/findings.md).",
        chk.all_100_no_autonomy),
    _finding(
        "success-100-negative-bell-with-autonomy", SECTION_SUCCESS,
        "\"The negative and bell-shaped policies continued to have a success rate of 100% "
        "when the autonomy uncertainty increased from L1 to L5.\" (intent < L5)",
        f"Negative and bell success rates exactly 100 % at autonomy L1-L5, intent L0-L4; "
        f"cases: (condition, policy) cells; {_ALL}. Certain where the run's world makes a "
        f"failure there impossible (the stall rule, and the negative policy's alpha below "
        f"{STALL_ALPHA:g} $at_nominal of the target and within the offset, from the run's "
        f"sigma_a).",
        chk.neg_bell_100),
    _finding(
        "success-positive-under-20", SECTION_SUCCESS,
        "\"The positive policy resulted in the robot's end-effector stuck at the nominal "
        "target due to the autonomy uncertainty and had success rates lower than 20%.\"",
        f"Per condition at autonomy L1-L5, intent L0-L4: the positive success rate is < "
        f"$paper_low % and more than {100 * MAJORITY_FAILURES:g} % of its failures are stalls "
        f"at the nominal target (outcome stuck, end_to_nominal_m $at_nominal); cases: "
        f"conditions; {_ALL}.",
        chk.positive_under_20),
    _finding(
        "success-intent-l5-lowers", SECTION_SUCCESS,
        "\"The L5 intent uncertainty undermined all three policies' success rates.\"",
        "At autonomy L0 (where all three reach 100 % below L5), each policy's success rate "
        f"at intent L5 is at least {100 * UNDERMINED:g} percentage points below its rate at "
        f"L4 (the highest lower level present; \"undermined\"); cases: policies; {_ALL}. "
        f"{_L5_UNTESTABLE}",
        chk.l5_lowers),
    _finding(
        "success-bell-best", SECTION_SUCCESS,
        "\"The bell-shaped policy had the best success rate [in] all conditions.\"",
        "In each condition the bell-shaped policy's success rate is >= the others' (ties "
        "count as best); comparisons the run's world fixes are certain and left out (the "
        "positive one where it is the bell-shaped policy, autonomy L0; every one where the "
        "bell-shaped rate is fixed at 100 %: stall rule, autonomy L1-L5, and autonomy L0 "
        f"below the top intent level); cases: conditions; {_ALL}.",
        _BELL_BEST),
    _finding(
        "success-l5-bell-more-successful", SECTION_SUCCESS,
        "\"The L5 intent uncertainty undermined all three policies' success rates, but the "
        "bell-shaped policy was consistently more successful than the other policies.\"",
        "At intent L5, in each autonomy level, the bell-shaped policy's success rate is "
        "strictly above each other policy's (\"consistently\"), except that a tie of two "
        "things equal by construction is allowed and certain: against positive where it is "
        "the bell-shaped policy (autonomy L0) and where the run's world fixes both rates at "
        "100 % (an observed tie the world does not fix is evidence); strictly above a rate "
        "fixed at 100 % is impossible (untestable); cases: (autonomy level, other policy); "
        f"{_ALL}.",
        _L5_BELL_MORE),
    _finding(
        "success-l5-rises-with-autonomy", SECTION_SUCCESS,
        "\"At L5 intent uncertainty, the success rate of applying the negative and "
        "bell-shaped policies increased with the increase of the autonomy uncertainty.\"",
        "At intent L5, for the negative and bell-shaped policies: the rate at the highest "
        "autonomy level is above the rate at the lowest, and the Spearman correlation of "
        f"rate with level is > 0; cases: the two policies; {_ALL}. {_L5_UNTESTABLE}",
        chk.l5_rises_with_autonomy),
    _finding(
        "time-rises-with-uncertainty", SECTION_SUCCESS,
        "\"The completion times of applying three policies increased gradually when "
        "increasing the uncertainty levels.\"",
        "Median completion time (successes; cells with >= $min_box % success, as the paper "
        "shows) rises in more than half of the steps between adjacent levels, along intent "
        f"(fixed autonomy) and along autonomy (fixed intent); cases: (policy, direction); "
        f"{_ALL}.",
        chk.time_rises),
    _finding(
        "time-negative-faster-when-low", SECTION_SUCCESS,
        "\"When both types of uncertainty were low, using the negative policy could "
        "accomplish the task quicker, and their difference was statistically significant.\"",
        "Low = intent and autonomy L0-L1 (the paper's \"less than L2\"); in each such "
        "condition the negative policy's median completion time is below the bell-shaped "
        f"one's with p < $sig (two-sided Mann-Whitney); cases: conditions; {_ALL}.",
        _NEGATIVE_FASTER_LOW),
    _finding(
        "time-bell-faster-22-of-36", SECTION_SUCCESS,
        "\"In 22 out of 36 uncertainty conditions, the bell-shaped policy's completion was "
        "shorter.\"",
        "Count the conditions (with both policies' times shown) where the bell-shaped "
        "median completion time is below the negative one's: yes within "
        f"{COUNT_TOLERANCE} of {PAPER_BELL_FASTER[0]} (per {PAPER_BELL_FASTER[1]} "
        "conditions, scaled to the conditions present), partly if otherwise bell is faster "
        "in more than half, else no.",
        chk.bell_faster_count),
    _finding(
        "time-bell-efficient-overall", SECTION_SUCCESS,
        "\"The bell-shaped policy was more efficient in overall.\"",
        "The median completion time over all successful approaches of all conditions is "
        "lower for the bell-shaped than for the negative policy (the paper compares these "
        "two; a pooled Mann-Whitney p is reported, not required).",
        chk.bell_efficient_overall),
    _finding(
        "time-negative-advantage-shrinks", SECTION_SUCCESS,
        "\"The negative policy's advantage becomes smaller with increases of uncertainty in "
        "either intent or autonomy [...] and eventually overpassed its.\"",
        "Cases: the intent rows and autonomy columns whose lowest level has a negative "
        "advantage (the gap, bell minus negative median completion time, > 0); a case holds "
        "when the gap is smaller at the highest level and negative (the negative policy "
        f"slower: \"eventually overpassed\"); {_ALL}; no case at all is no (the premise is "
        "absent).",
        chk.negative_advantage_shrinks),
    _finding(
        "time-larger-steps-at-high-intent", SECTION_SUCCESS,
        "\"Both policies' completion time had larger increases when the intent uncertainty "
        "rose from L3 to L4 and from L4 to L5.\"",
        "For negative and bell, the mean (over autonomy levels) increase of the median "
        "completion time at L3->L4 and at L4->L5 each exceed every earlier step's "
        f"(L0->L1, L1->L2, L2->L3); needs all six intent levels; cases: (policy, step); "
        f"{_ALL}.",
        chk.time_steps_high_intent),
    _finding(
        "help-negative-highest", SECTION_HELPFULNESS,
        "\"Generally, the negative policy had the highest helpfulness across all uncertainty "
        "conditions.\"",
        "\"Generally\" is a majority claim: the negative policy's median helpfulness is "
        f"above both others' in a condition; cases: conditions; {_MOST}.",
        _HELP_NEGATIVE_HIGHEST),
    _finding(
        "help-bell-lowest-in-most", SECTION_HELPFULNESS,
        "\"The bell-shaped policy had the lowest helpfulness in most of the conditions.\"",
        "Conditions where the bell-shaped median helpfulness is <= both others' (ties "
        "count): yes in more than half of the conditions, partly in at least a quarter, "
        "else no.",
        chk.help_bell_lowest),
    _finding(
        "help-positive-equals-bell-no-autonomy", SECTION_HELPFULNESS,
        "\"When no autonomy uncertainty was presented, the positive policy and the "
        "bell-shaped policy had the same helpfulness, which was significantly lower than "
        "the negative policy.\"",
        "At autonomy L0, per intent level: negative's median above bell's with p < $sig; "
        "positive vs bell not significant (p >= $sig: \"the same\") holds by construction "
        "where the two are one policy (sigma_a = 0) and is then labelled so and left out; "
        f"cases: the checks per level; {_ALL}.",
        _HELP_POSITIVE_EQUALS_BELL),
    _finding(
        "help-autonomy-lowers", SECTION_HELPFULNESS,
        "\"While adding the autonomy uncertainty, the helpfulness of the three policies "
        "became lower.\"",
        "Each policy's median helpfulness at each autonomy level >= L1 is below its value "
        f"at L0 (same intent level); cases: (policy, condition); {_ALL}.",
        chk.help_autonomy_lowers),
    _finding(
        "help-negative-bell-gap-shrinks", SECTION_HELPFULNESS,
        "\"[With autonomy uncertainty] the difference between the negative policy and the "
        "bell-shaped policy was reducing.\"",
        "Negative minus bell median helpfulness is smaller at the highest autonomy level "
        f"than at L0, for each intent level; {_ALL}.",
        chk.help_gap_shrinks),
    _finding(
        "help-positive-bell-same-when-low", SECTION_HELPFULNESS,
        "\"When both uncertainties were low (less than L2), the helpfulness of bell-shaped "
        "and positive policies were not statistically different.\"",
        "At intent and autonomy L0-L1: positive vs bell helpfulness p >= $sig; conditions "
        f"where the two are one policy (autonomy L0) hold by construction and are left out; "
        f"{_ALL}.",
        _HELP_SAME_LOW),
    _finding(
        "help-bell-below-positive-at-higher", SECTION_HELPFULNESS,
        "\"The helpfulness of the bell-shaped policy became lower than the positive policy "
        "when increasing the uncertainties.\"",
        "In conditions with autonomy >= L1 outside the low block (intent or autonomy >= L2) "
        f"the bell-shaped median helpfulness is below the positive one's; {_ALL}.",
        _HELP_BELL_BELOW_POSITIVE),
    _finding(
        "help-autonomy-widens-spread", SECTION_HELPFULNESS,
        "\"The autonomy uncertainty greatly increased the distribution variance of the "
        "helpfulness.\"",
        f"\"Greatly\" = the mean interquartile range at autonomy L1-L5 is at least "
        f"{SPREAD_FACTOR:g} x the IQR at L0; cases: (policy, intent level); {_ALL}.",
        chk.help_spread),
    _finding(
        "friend-bell-highest-significant", SECTION_FRIENDLINESS,
        "\"Among all the uncertainty conditions, the bell-shaped policy had the highest "
        "friendliness, and its friendliness was statistically different from others.\"",
        "In each condition the bell-shaped median friendliness is above the other policy's "
        "with p < $sig, for negative everywhere and for positive at autonomy >= L1 (the "
        "paper itself says positive = bell at L0); cases: (condition, policy); "
        f"{_ALL}.",
        _FRIEND_BELL_HIGHEST),
    _finding(
        "friend-positive-equals-bell-no-autonomy", SECTION_FRIENDLINESS,
        "\"When no autonomy uncertainty was presented, the positive policy and the "
        "bell-shaped policy had the same friendliness. Both [...] slightly higher than the "
        "negative policy, and this difference was statistically significant.\"",
        "At autonomy L0: bell's median above negative's with p < $sig at every intent "
        f"level, and by less than {SLIGHT:g} (\"slightly\") at intent L0-L1 only (the more "
        "specific \"small but grew larger when the intent uncertainty was high\"); positive "
        "vs bell p >= $sig holds by construction where the two are one policy and is then "
        f"labelled so and left out; cases: the checks; {_ALL}.",
        _FRIEND_POSITIVE_EQUALS_BELL),
    _finding(
        "friend-autonomy-drops-positive", SECTION_FRIENDLINESS,
        "\"Presence of the autonomy uncertainty could cause great drops to the positive "
        "policy's friendliness, however, continuously increasing the autonomy uncertainty "
        "only led to mild decreases.\"",
        f"Per intent level: the positive median friendliness drops by >= {GREAT:g} from "
        "autonomy L0 to the next level, and every later step's decline is smaller than "
        f"that drop; cases: the two checks per level; {_ALL}.",
        chk.friend_autonomy_drops_positive),
    _finding(
        "friend-negative-bell-flat-with-autonomy", SECTION_FRIENDLINESS,
        "\"The friendliness decreases of the negative and bell-shaped policies were hardly "
        "observable when only increasing the autonomy uncertainty at lower levels of intent "
        "uncertainty (L4 or lower).\"",
        f"For negative and bell at intent L0-L4: the median's largest decline from autonomy "
        f"L0 to any higher level is below {HARDLY:g}; cases: (policy, intent); {_ALL}.",
        chk.friend_flat_neg_bell),
    _finding(
        "friend-positive-least-friendly", SECTION_FRIENDLINESS,
        "\"This made the positive policy significantly unfriendly compared to the other "
        "policies.\" (with autonomy uncertainty)",
        "At autonomy >= L1 the positive median friendliness is below bell's and negative's, "
        "each with p < $sig (positive vs negative by an extra two-sided Mann-Whitney U); "
        f"cases: (condition, other policy); {_ALL}.",
        _FRIEND_POSITIVE_LEAST),
    _finding(
        "friend-larger-declines-at-high-intent", SECTION_FRIENDLINESS,
        "\"Three policies' friendliness had larger declines when the intent uncertainty rose "
        "from L3 to L4 and from L4 to L5.\"",
        "For each policy, the mean (over autonomy levels) decline of median friendliness at "
        "L3->L4 and at L4->L5 each exceed every earlier step's; needs all six intent "
        f"levels; cases: (policy, step); {_ALL}.",
        chk.friend_steps_high_intent),
    _finding(
        "friend-bell-advantage-grows-with-intent", SECTION_FRIENDLINESS,
        "\"When the uncertainties were low, the friendliness advantage of the bell-shaped "
        "policy was small but grew larger when the intent uncertainty was high.\"",
        f"Bell minus negative median friendliness is below {SLIGHT:g} in magnitude at the "
        "lowest condition, and larger at the highest intent level than at the lowest, for "
        f"each autonomy level; {_ALL}.",
        chk.friend_advantage_grows),
    _finding(
        "illus-positive-stuck", SECTION_ILLUSTRATION,
        "\"When using the positive policy, the approaching task failed with the end effector "
        "stuck at the nominal target.\"",
        f"The positive policy's illustration run ends stuck, closer to the nominal than to "
        f"the true target; {_ALL}.",
        ill.illus_positive_stuck, "illustration"),
    _finding(
        "illus-negative-faster-than-bell", SECTION_ILLUSTRATION,
        "\"Applying the negative and bell-shaped policies successfully accomplished the "
        "task, and the negative policy (8.1s) had a shorter completion time than the "
        "bell-shaped policy (8.8s).\"",
        f"Checks: both succeed; negative faster than bell; each time within "
        f"{100 * TIME_TOLERANCE:g} % of the paper's {PAPER_TIMES['negative']:g} s and "
        f"{PAPER_TIMES['bell']:g} s; {_ALL}.",
        ill.illus_times, "illustration"),
    _finding(
        "illus-start-step", SECTION_ILLUSTRATION,
        "\"The positive and bell-shaped policies both assigned 0 to the robotic agent [at "
        "the start] [...] the negative policy had the final motion command along the robotic "
        "agent's input, which resulted in helpfulness near 1 [...] the robotic agent's "
        "friendliness was around 0.5.\"",
        f"At the first step: positive and bell alpha = 0; negative H >= {NEAR_ONE:g}; "
        f"negative F within {AROUND:g} of {PAPER_START_F:g}; {_ALL}.",
        ill.illus_start, "illustration"),
    _finding(
        "illus-110mm-trends", SECTION_ILLUSTRATION,
        "\"From the start point to the point 110 mm away, more control power was assigned to "
        "the robotic agent by the positive and bell-shaped policy. Consequently, the robotic "
        "agent became more helpful [...] friendliness gradually reduced. In contrast, the "
        "robotic agent's helpfulness with the negative policy was reducing, but its "
        "friendliness was increasing.\"",
        f"From the first step to the step nearest {1000 * ILLUS_MID:g} mm from the target: "
        "positive and bell alpha and H rise and F falls; negative H falls and F rises; cases: "
        f"the eight trends; {_ALL}.",
        ill.illus_110mm, "illustration"),
    _finding(
        "illus-50mm-returned", SECTION_ILLUSTRATION,
        "\"When the end effector was 50 mm away from the target, it followed the robotic agent "
        "completely [...] due to the assertion of the positive policy. [...] In contrast, the "
        "negative and bell-shaped policies had returned a majority of the control power to "
        "the human operator at this close range.\"",
        f"At the step nearest {1000 * ILLUS_NEAR:g} mm from the target: negative and bell "
        f"alpha < {HALF_CONTROL:g} (a majority of the control to the human), positive alpha > "
        f"{HALF_CONTROL:g} and above both others'; cases: the five checks; {_ALL}.",
        ill.illus_50mm, "illustration"),
    _finding(
        "illus-friendliness-gap-small", SECTION_ILLUSTRATION,
        "\"The bell-shaped policy's trajectory was much closer to the human's than the "
        "negative policy [...], but their friendliness difference was only 0.1.\" "
        "(Discussion/Friendliness and Helpfulness, on Fig. 15)",
        f"Mean friendliness of bell minus negative in the illustration within "
        f"{GAP_TOLERANCE:g} of {PAPER_F_GAP:g}.",
        ill.illus_friendliness_gap, "illustration"),
    _finding(
        "help-bell-different-from-others", SECTION_DISCUSSION,
        "\"In the simulation, the bell-shaped policy's helpfulness was statistically "
        "different from others.\"",
        "A majority claim over the comparisons of bell with negative in each condition and "
        "with positive outside autonomy L0 (equal by construction there, labelled so) and "
        "outside the low block (intent and autonomy L0-L1, where the more specific \"not "
        "statistically different\" stands); a comparison holds when helpfulness differs "
        f"with p < $sig; {_MOST}.",
        _HELP_BELL_DIFFERENT),
    _finding(
        "illus-stuck-trail-minus-one", SECTION_DISCUSSION,
        "\"During this stuck time, the friendliness kept measuring -1 according to the "
        "definition as the friendliness trail shown in Fig. 15b.\"",
        "In the illustration, every step of the positive policy's final stall window (the "
        "engine's: the W = $window s = $window_steps control steps after the stall's anchor, "
        f"from the end event) has F = -1; cases: those steps; {_ALL}; no when it did not end "
        "stuck.",
        ill.illus_stuck_trail, "illustration"),
)
"""Every finding, in the paper's order."""




def finding_ids() -> list[str]:
    """The ids of `FINDINGS`, in order."""
    return [f.id for f in FINDINGS]


def evaluate_findings(metrics: pd.DataFrame, compare: CompareResult,
                      illustration: Illustration | None,
                      findings: Sequence[Finding] = FINDINGS,
                      config: Config | None = None, world: World | None = None
                      ) -> list[FindingResult]:
    """Evaluate every finding on one table, its compare result and the illustration.

    `config` gives the run's trial rules (stuck rule, window, radii: the untestable
    checks and the by-construction derivations); default the documented defaults.
    `world` gives the run's estimates (its manifest's calibration); default the table's
    recorded `sigma_n`/`sigma_a`, else what the config gives (`world_for`).
    """
    data = SimData(metrics, compare, illustration, config, world)
    return [f.result(data) for f in findings]
