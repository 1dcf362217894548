"""The simulation findings whose logic is their own: hand-written checks of a sweep.

The findings that compare policies per condition are data
(`sbc_cli.check.predicates`, listed in `sbc_cli.check.simulation`); these are
the others: cells that must all be at 100 %, the intent-L5 findings with
their untestable cases, trends and steps along the levels, pooled and
counted comparisons, spreads. Each takes the `SimData` of
`sbc_cli.check.sim_view` and returns an `Outcome`; the rule texts are in
`sbc_cli.check.simulation`, the tolerances in `sbc_cli.check.tolerances`.
This module evaluates; it must not read files, run the simulator or print.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np

from sbc_cli.check.construction import Derivation, within
from sbc_cli.check.rules import (
    Cases,
    Outcome,
    Parts,
    claim,
    cond_label,
    count,
    listing,
    num,
    pct,
    verdict_most,
)
from sbc_cli.check.sim_view import SimCell, SimData
from sbc_cli.check.tolerances import (
    COUNT_TOLERANCE,
    EPS,
    GREAT,
    HARDLY,
    MAJORITY_FAILURES,
    PAPER_BELL_FASTER,
    PAPER_MIN_SUCCESS,
    PAPER_POLICIES,
    SLIGHT,
    SPREAD_FACTOR,
    UNDERMINED,
)
from sbc_cli.stats.ranks import mann_whitney, spearman

__all__ = [
    "all_100_no_autonomy", "bell_efficient_overall", "bell_faster_count",
    "friend_advantage_grows", "friend_autonomy_drops_positive", "friend_flat_neg_bell",
    "friend_steps_high_intent", "help_autonomy_lowers", "help_bell_lowest", "help_gap_shrinks",
    "help_spread", "l5_lowers", "l5_rises_with_autonomy", "neg_bell_100",
    "negative_advantage_shrinks", "positive_under_20", "time_rises", "time_steps_high_intent",
]


def _outcome_counts(data: SimData, keys: Iterable[tuple[int, int, str]]) -> str:
    total: dict[str, int] = {}
    for k in keys:
        c = data.cells.get(k)
        if c is None:
            continue
        for name, n in c.outcomes.items():
            if name != "success":
                total[name] = total.get(name, 0) + n
    return ", ".join(f"{n} {name}" for name, n in sorted(total.items())) or "none recorded"



# --------------------------------------------------------------------------- success rate


def _all_at_100(data: SimData, policies: Sequence[str], autonomy: Callable[[int], bool],
                what: str, derivation: Derivation) -> Outcome:
    """Cells that must be at 100 %: certain where the world says none of its approaches can
    fail (shown with the finding's derivation), evidence elsewhere."""
    keys = [(i, a, p) for i in data.intents for a in data.autonomies for p in policies
            if i < 5 and autonomy(a) and (i, a, p) in data.cells]
    if not keys:
        return data.na(what)
    parts = Parts()
    for i, a, p in keys:
        rate = data.cells[(i, a, p)].rate
        name = f"{p} {cond_label(i, a)} {pct(rate)}"
        if data.world.cannot_fail(i, a, p).holds:
            if rate == 1.0:
                parts.construct(cond_label(i, a) + f" {p}", derivation.reason)
            else:
                parts.contradict(name, False)
        else:
            parts.case(name, rate == 1.0)
    at_100 = sum(data.cells[k].rate == 1.0 for k in keys)
    ev = f"{at_100}/{len(keys)} (condition, policy) cells at 100 %"
    bad = [f"{p} {cond_label(i, a)} {pct(data.cells[(i, a, p)].rate)}" for i, a, p in keys
           if data.cells[(i, a, p)].rate != 1.0]
    if bad:
        ev += f"; below: {listing(bad)}"
    failed = [k for k in keys if data.cells[k].rate != 1.0]
    expl = f"Outcomes of the failed approaches: {_outcome_counts(data, failed)}."
    if parts.contradicted:
        expl += (" Under this config the derivation says these cells cannot fail; the data do "
                 "not come from this config's world, or the derivation is wrong.")
    return parts.outcome(ev, expl, {"cells": len(keys), "at_100": at_100})


def all_100_no_autonomy(data: SimData) -> Outcome:
    return _all_at_100(data, PAPER_POLICIES, lambda a: a == 0, "autonomy L0 with intent L0-L4",
                       data.world.no_autonomy_cannot_fail())


def neg_bell_100(data: SimData) -> Outcome:
    levels = [a for a in data.autonomies if a >= 1]
    return _all_at_100(data, ("negative", "bell"), lambda a: a >= 1,
                       "autonomy L1-L5 with intent L0-L4",
                       data.world.neg_bell_cannot_fail_at(levels))


def positive_under_20(data: SimData) -> Outcome:
    keys = [(i, a, "positive") for i in data.intents for a in data.autonomies
            if i < 5 and a >= 1 and (i, a, "positive") in data.cells]
    if not keys:
        return data.na("the positive policy at autonomy L1-L5 with intent L0-L4")
    parts, unknown = Parts(), 0
    for i, a, p in keys:
        c = data.cells[(i, a, p)]
        failures = c.n - c.successes
        unknown += c.nominal_known == 0 and failures > 0
        stalled = c.nominal_known == 0 or c.at_nominal > MAJORITY_FAILURES * failures
        parts.case(f"{cond_label(i, a)} {pct(c.rate)}, {c.at_nominal} of {failures} failures stuck "
                   f"{within(data.nominal_radius)} of the nominal target",
                   c.rate < PAPER_MIN_SUCCESS and stalled)
    rates = [data.cells[k].rate for k in keys]
    ev = (f"{count(parts.holds)} conditions under {100 * PAPER_MIN_SUCCESS:g} % with most "
          f"failures stuck at the nominal target (mean rate {pct(float(np.mean(rates)))}, "
          f"max {pct(max(rates))})")
    if parts.failing():
        ev += "; not in " + listing(parts.failing())
    if unknown:
        ev += (f"; where the failures ended is unknown in {unknown} condition(s) (no "
               "end_to_nominal_m): only their rate is checked")
    expl = f"Positive-policy outcomes in these cells: {_outcome_counts(data, keys)}."
    if data.world.stall_rule:
        # a part of every case, not a case: the rate and "stalls, not timeouts" stay evidence
        parts.construct("\"at the nominal target\" of every stuck failure",
                        f"under the stall rule a stall ends an approach only "
                        f"{within(data.nominal_radius)} of the robot's target; what is "
                        "evidence is the rate and that the failures are stalls, not timeouts",
                        counted=False)
    return parts.outcome(ev, expl, {"cells": len(keys), "mean_rate": np.mean(rates)})


# --------------------------------------------------------------------------- intent L5


def l5_lowers(data: SimData) -> Outcome:
    if 5 not in data.intents or 0 not in data.autonomies:
        return data.na("intent L5 at autonomy L0")
    lower = [i for i in data.intents if i < 5]
    if not lower:
        return data.na("an intent level below L5")
    ref, parts = max(lower), Parts()
    for p in PAPER_POLICIES:
        hi, lo = data.cell(5, 0, p), data.cell(ref, 0, p)
        if hi is None or lo is None:
            continue
        name = f"{p} {pct(lo.rate)} at L{ref} -> {pct(hi.rate)} at L5"
        if data.world.cannot_fail(ref, 0, p).holds and lo.rate == 1.0:
            parts.construct(f"{p} 100 % at L{ref}", data.world.fixed(ref, 0, p, "rate").reason,
                            counted=False)
        why = data.l5_cannot_fail(p, 0)
        if why is not None:
            parts.untestable.append(why)
            continue
        parts.case(name, lo.rate - hi.rate >= UNDERMINED - EPS)
    if not parts.evidence and not parts.n_untestable:
        return data.na("the policies at intent L5 and a lower level, autonomy L0")
    ev = (f"autonomy L0, at least {100 * UNDERMINED:g} points lost from L{ref} to L5 in "
          f"{count(parts.holds)} policies: " + "; ".join(n for n, _ in parts.evidence))
    expl = f"Outcomes at i5_a0: {_outcome_counts(data, [(5, 0, p) for p in PAPER_POLICIES])}."
    return parts.outcome(ev, expl, {"reference_level": ref})


def l5_rises_with_autonomy(data: SimData) -> Outcome:
    if 5 not in data.intents:
        return data.na("intent L5")
    parts, details = Parts(), {}
    for p in ("negative", "bell"):
        levels = [a for a in data.autonomies if (5, a, p) in data.cells]
        if len(levels) < 2:
            continue
        rates = [data.cells[(5, a, p)].rate for a in levels]
        rho = spearman(levels, rates)
        details[p] = {"levels": levels, "rates": rates, "rho": rho}
        fixed = [a for a, r in zip(levels, rates, strict=True)
                 if r == 1.0 and data.world.cannot_fail(5, a, p).holds]
        for a in fixed:
            # parts of the policy's case: with them fixed the case rests on the others
            parts.construct(f"{p} a{a} 100 %", data.world.fixed(5, a, p, "rate").reason,
                            counted=False)
        why = data.l5_cannot_fail(p, levels[0])
        if why is not None:
            parts.untestable.append(why)
            continue
        free = [f"a{a}" for a in levels if a not in fixed]
        parts.case(f"{p}: " + ", ".join(f"a{a} {pct(r)}" for a, r in zip(levels, rates,
                                                                           strict=True))
                   + f" (Spearman rho {num(rho, '.2f')}"
                   + (f"; rests on {', '.join(free)} alone, the rest fixed at 100 %)"
                      if fixed else ")"),
                   rates[-1] > rates[0] and math.isfinite(rho) and rho > 0)
    if not details:
        return data.na("two or more autonomy levels at intent L5")
    ev = "intent L5: " + "; ".join(n for n, _ in parts.evidence)
    return parts.outcome(ev, "", details)


# --------------------------------------------------------------------------- completion time


def _steps(levels: list[int]) -> list[tuple[int, int]]:
    return list(zip(levels[:-1], levels[1:], strict=True))


def _trend(data: SimData, p: str, direction: str, value: Callable[[SimCell], float],
           shown: Callable[[int, int, str], bool]) -> tuple[int, int, int]:
    """(rising steps, steps, steps within one control step) of value along intent (fixed
    autonomy) or autonomy (fixed intent)."""
    rises = total = small = 0
    outer = data.autonomies if direction == "intent" else data.intents
    inner = data.intents if direction == "intent" else data.autonomies
    for o in outer:
        for lo, hi in _steps(inner):
            k1 = (lo, o) if direction == "intent" else (o, lo)
            k2 = (hi, o) if direction == "intent" else (o, hi)
            if not (shown(*k1, p) and shown(*k2, p)):
                continue
            v1, v2 = value(data.cells[(*k1, p)]), value(data.cells[(*k2, p)])
            if not (math.isfinite(v1) and math.isfinite(v2)):
                continue
            total += 1
            rises += v2 > v1
            small += data.one_step(v2 - v1)
    return rises, total, small


def time_rises(data: SimData) -> Outcome:
    holds, parts = [], []
    for p in PAPER_POLICIES:
        for direction in ("intent", "autonomy"):
            r, n, small = _trend(data, p, direction, lambda c: c.time, data.time_shown)
            if n == 0:
                parts.append(f"{p}/{direction}: no steps")
                continue
            holds.append(2 * r > n)
            parts.append(f"{p}/{direction}: {r}/{n} steps rise"
                         + (f" ({small} within one control step)" if small else ""))
    if not holds:
        return data.na(f"adjacent levels with completion times (success >= "
                   f"{100 * data.min_box:g} %)")
    ev = "median completion time between adjacent levels: " + "; ".join(parts)
    return claim(holds, ev)



def _bell_vs_negative_times(data: SimData) -> tuple[list[tuple[int, int]], list[bool]]:
    conds = [(i, a) for i, a in data.conditions(("negative", "bell"))
             if data.time_shown(i, a, "negative") and data.time_shown(i, a, "bell")]
    faster = [data.cells[(i, a, "bell")].time < data.cells[(i, a, "negative")].time
              for i, a in conds]
    return conds, faster


def bell_faster_count(data: SimData) -> Outcome:
    conds, faster = _bell_vs_negative_times(data)
    if not conds:
        return data.na("conditions with completion times of both policies")
    n, k = len(conds), sum(faster)
    paper, of = PAPER_BELL_FASTER
    expected = paper / of * n
    tol = COUNT_TOLERANCE / of * n
    if abs(k - expected) <= tol:
        verdict = "yes"
    elif 2 * k > n:
        verdict = "partly"
    else:
        verdict = "no"
    step = sum(data.one_step(data.cells[(i, a, "bell")].time
                             - data.cells[(i, a, "negative")].time) for i, a in conds)
    ev = (f"bell's median completion time shorter than negative's in {k} of {n} conditions "
          f"(paper: {paper} of {of}; {expected:.1f} expected of {n}); the two medians are "
          f"within one control step ({data.dt:g} s) of each other in {step}")
    return claim(faster, ev, "", verdict=verdict,
                 details={"bell_faster": k, "conditions": n, "within_one_step": step,
                          "expected": expected,
                          "tolerance": tol})


def bell_efficient_overall(data: SimData) -> Outcome:
    t = data.table
    ok = t["success"] & t["completion_time"].notna()
    tb = t.loc[ok & (t["policy"] == "bell"), "completion_time"]
    tn = t.loc[ok & (t["policy"] == "negative"), "completion_time"]
    if not len(tb) or not len(tn):
        return data.na("completion times of the bell-shaped and negative policies")
    mb, mn = float(tb.median()), float(tn.median())
    p = mann_whitney(tb, tn).p
    ev = (f"median over all successful approaches: bell {mb:.2f} s (n={len(tb)}), negative "
          f"{mn:.2f} s (n={len(tn)}); pooled two-sided Mann-Whitney p={p:.2g}")
    return claim([mb < mn], ev, "", {"bell": mb, "negative": mn, "p": p})


def negative_advantage_shrinks(data: SimData) -> Outcome:
    def gap(i: int, a: int) -> float:
        if not (data.time_shown(i, a, "bell") and data.time_shown(i, a, "negative")):
            return math.nan
        return data.cells[(i, a, "bell")].time - data.cells[(i, a, "negative")].time

    lines = [(f"i{i}", [(f"a{a}", gap(i, a)) for a in data.autonomies]) for i in data.intents]
    lines += [(f"a{a}", [(f"i{i}", gap(i, a)) for i in data.intents]) for a in data.autonomies]
    parts, without = Parts(), []
    for name, cells in lines:
        shown = [(lv, g) for lv, g in cells if math.isfinite(g)]
        if len(shown) < 2:
            continue
        (l0, g0), (l1, g1) = shown[0], shown[-1]
        text = (f"{name}: {l0} {g0:+.2f}{' (one step)' if data.one_step(g0) else ''} -> "
                f"{l1} {g1:+.2f}{' (one step)' if data.one_step(g1) else ''}")
        if g0 > 0:  # the negative policy is faster at the lowest level: a case
            parts.case(text, g1 < g0 and g1 < 0)
        else:
            without.append(text)
    if not parts.evidence and not without:
        return data.na("two or more levels with both policies' completion times")
    ev = (f"bell minus negative median time (s), lowest -> highest level: of the rows/columns "
          f"starting with a negative advantage (> 0), the gap shrinks and ends with negative "
          f"slower (< 0) in {count(parts.holds)}")
    if parts.evidence:
        ev += ": " + listing([n for n, _ in parts.evidence], 12)
    if without:
        ev += f"; no initial advantage in {len(without)}: " + listing(without, 6)
    if not parts.evidence:
        return Outcome("no", ev, "No intent row or autonomy column starts with the negative "
                        "policy faster: the premise (an advantage at low uncertainty) is absent.",
                        {"cases": 0, "without_advantage": len(without)}, cases=Cases())
    return parts.outcome(ev, "", {"without_advantage": len(without)})


def _larger_high_intent_steps(data: SimData, policies: Sequence[str],
                              value: Callable[[SimCell], float],
                              shown: Callable[[int, int, str], bool], sign: float,
                              what: str) -> Outcome:
    need = {0, 1, 2, 3, 4, 5}
    if not need <= set(data.intents):
        return data.na("all six intent levels (L0-L5)")
    holds, parts = [], []
    details: dict[str, Any] = {}
    for p in policies:
        inc = []
        for lo in range(5):
            diffs = [sign * (value(data.cells[(lo + 1, a, p)]) - value(data.cells[(lo, a, p)]))
                     for a in data.autonomies
                     if shown(lo, a, p) and shown(lo + 1, a, p)]
            diffs = [d for d in diffs if math.isfinite(d)]
            inc.append(float(np.mean(diffs)) if diffs else math.nan)
        if not all(math.isfinite(v) for v in inc):
            continue
        early = max(inc[:3])
        holds.extend([inc[3] > early, inc[4] > early])
        details.setdefault("failing", []).extend(
            f"{p} L{k}->L{k + 1}" for k in (3, 4) if not inc[k] > early)
        parts.append(f"{p}: " + ", ".join(f"L{k}->L{k + 1} {v:+.3f}" for k, v in enumerate(inc)))
        details[p] = inc
    details.setdefault("failing", [])
    if not holds:
        return data.na(f"{what} at every intent level")
    ev = (f"mean {what} per intent step (over autonomy levels): " + "; ".join(parts)
          + f"; L3->L4 and L4->L5 exceed every earlier step in {count(holds)}")
    return claim(holds, ev, "", details)


def time_steps_high_intent(data: SimData) -> Outcome:
    out = _larger_high_intent_steps(data, ("negative", "bell"), lambda c: c.time,
                                    data.time_shown, 1.0, "completion-time increase (s)")
    failing = out.details.get("failing", [])
    expl = f"Not larger: {listing(failing) or 'none'}."
    return dataclasses.replace(out, explanation=expl if out.verdict != "n/a"
                               else out.explanation)



def help_bell_lowest(data: SimData) -> Outcome:
    conds = data.conditions()
    if not conds:
        return data.na("conditions with all three policies")
    lowest = [data.cells[(i, a, "bell")].help
              <= min(data.cells[(i, a, p)].help for p in ("positive", "negative"))
              for i, a in conds]
    k = sum(lowest)
    pos_lowest = [(i, a) for i, a in conds
                  if data.cells[(i, a, "positive")].help < data.cells[(i, a, "bell")].help]
    ev = (f"bell's median helpfulness the lowest (ties count) in {k} of {len(conds)} "
          f"conditions; the positive policy is lower than bell in {len(pos_lowest)}")
    if pos_lowest:
        i, a = pos_lowest[0]
        ev += (f" (e.g. {cond_label(i, a)}: positive "
               f"{num(data.cells[(i, a, 'positive')].help)}, bell "
               f"{num(data.cells[(i, a, 'bell')].help)})")
    return claim(lowest, ev, "", verdict=verdict_most(k, len(conds)),
                 details={"bell_lowest": k, "conditions": len(conds),
                          "positive_below_bell": len(pos_lowest)})



def help_autonomy_lowers(data: SimData) -> Outcome:
    if 0 not in data.autonomies or len(data.autonomies) < 2:
        return data.na("autonomy L0 and a higher level")
    holds, bad = [], []
    for p in PAPER_POLICIES:
        for i in data.intents:
            base = data.cell(i, 0, p)
            if base is None:
                continue
            for a in data.autonomies[1:]:
                c = data.cell(i, a, p)
                if c is None:
                    continue
                holds.append(c.help < base.help)
                if not c.help < base.help:
                    bad.append(f"{p} {cond_label(i, a)} {num(c.help)} vs a0 {num(base.help)}")
    if not holds:
        return data.na("cells at autonomy L0 and above")
    ev = f"median helpfulness below the autonomy-L0 value in {count(holds)} cells"
    if bad:
        ev += f"; not in {listing(bad)}"
    return claim(holds, ev)


def help_gap_shrinks(data: SimData) -> Outcome:
    holds, parts = [], []
    for i in data.intents:
        levels = [a for a in data.autonomies if all((i, a, p) in data.cells
                                                    for p in ("negative", "bell"))]
        if len(levels) < 2 or levels[0] != 0:
            continue

        def g(a: int, i: int = i) -> float:
            return data.cells[(i, a, "negative")].help - data.cells[(i, a, "bell")].help

        holds.append(g(levels[-1]) < g(0))
        parts.append(f"i{i}: a0 {g(0):+.3f} -> a{levels[-1]} {g(levels[-1]):+.3f}")
    if not holds:
        return data.na("autonomy L0 and a higher level with both policies")
    ev = f"negative minus bell median helpfulness shrinks in {count(holds)}: " + \
        listing(parts, 6)
    return claim(holds, ev)



def help_spread(data: SimData) -> Outcome:
    if 0 not in data.autonomies or len(data.autonomies) < 2:
        return data.na("autonomy L0 and a higher level")
    holds, parts = [], []
    for p in PAPER_POLICIES:
        ratios = []
        for i in data.intents:
            base = data.cell(i, 0, p)
            higher = [data.cells[(i, a, p)].help_iqr for a in data.autonomies[1:]
                      if (i, a, p) in data.cells]
            if base is None or not higher:
                continue
            m = float(np.mean(higher))
            ok = m >= SPREAD_FACTOR * base.help_iqr and m > 0
            holds.append(ok)
            ratios.append(m / base.help_iqr if base.help_iqr > 0 else math.inf)
        if ratios:
            parts.append(f"{p}: IQR ratio " + ", ".join(num(r, '.1f') if math.isfinite(r)
                                                         else "inf" for r in ratios))
    if not holds:
        return data.na("helpfulness spreads at autonomy L0 and above")
    ev = (f"mean IQR of helpfulness at autonomy L1-L5 >= {SPREAD_FACTOR:g} x the L0 IQR in "
          f"{count(holds)} (policy, intent) pairs; " + "; ".join(parts))
    return claim(holds, ev)



# --------------------------------------------------------------------------- friendliness


def friend_autonomy_drops_positive(data: SimData) -> Outcome:
    if 0 not in data.autonomies or len(data.autonomies) < 2:
        return data.na("autonomy L0 and a higher level")
    holds, parts = [], []
    for i in data.intents:
        levels = [a for a in data.autonomies if (i, a, "positive") in data.cells]
        if len(levels) < 2 or levels[0] != 0:
            continue
        f = [data.cells[(i, a, "positive")].friend for a in levels]
        first = f[0] - f[1]
        later = [f[k] - f[k + 1] for k in range(1, len(f) - 1)]
        holds.append(first >= GREAT)
        holds.append(all(d < first for d in later))
        parts.append(f"i{i}: a0->a{levels[1]} -{first:.3f}, later steps "
                     + (", ".join(f"{-d:+.3f}" for d in later) or "none"))
    if not holds:
        return data.na("the positive policy at autonomy L0 and above")
    ev = (f"positive's median friendliness drops >= {GREAT:g} at the first autonomy level and "
          f"less after, in {count(holds)} checks; " + listing(parts, 6))
    return claim(holds, ev)


def friend_flat_neg_bell(data: SimData) -> Outcome:
    if 0 not in data.autonomies or len(data.autonomies) < 2:
        return data.na("autonomy L0 and a higher level")
    holds, bad, worst = [], [], 0.0
    for p in ("negative", "bell"):
        for i in data.intents:
            if i > 4 or (i, 0, p) not in data.cells:
                continue
            base = data.cells[(i, 0, p)].friend
            vals = [data.cells[(i, a, p)].friend for a in data.autonomies[1:]
                    if (i, a, p) in data.cells]
            if not vals:
                continue
            decline = base - min(vals)
            worst = max(worst, decline)
            holds.append(decline < HARDLY)
            if decline >= HARDLY:
                bad.append(f"{p} i{i} -{decline:.3f}")
    if not holds:
        return data.na("negative/bell at intent L0-L4 and several autonomy levels")
    ev = (f"largest decline of the median from autonomy L0 below {HARDLY:g} in "
          f"{count(holds)} (policy, intent) pairs (largest {worst:.3f})")
    if bad:
        ev += f"; not in {listing(bad)}"
    return claim(holds, ev)



def friend_steps_high_intent(data: SimData) -> Outcome:
    out = _larger_high_intent_steps(data, PAPER_POLICIES, lambda c: c.friend,
                                    lambda i, a, p: (i, a, p) in data.cells, -1.0,
                                    "friendliness decline")
    failing = out.details.get("failing", [])
    expl = f"Not larger: {listing(failing) or 'none'}."
    return dataclasses.replace(out, explanation=expl if out.verdict != "n/a"
                               else out.explanation)


def friend_advantage_grows(data: SimData) -> Outcome:
    holds, parts = [], []
    for a in data.autonomies:
        levels = [i for i in data.intents if all((i, a, p) in data.cells
                                                 for p in ("negative", "bell"))]
        if len(levels) < 2:
            continue

        def g(i: int, a: int = a) -> float:
            return data.cells[(i, a, "bell")].friend - data.cells[(i, a, "negative")].friend

        holds.append(g(levels[-1]) > g(levels[0]))
        parts.append(f"a{a}: i{levels[0]} {g(levels[0]):+.3f} -> i{levels[-1]} "
                     f"{g(levels[-1]):+.3f}")
    if not holds:
        return data.na("two or more intent levels with both policies")
    lo = (data.intents[0], data.autonomies[0])
    if all((*lo, p) in data.cells for p in ("negative", "bell")):
        g0 = data.cells[(*lo, "bell")].friend - data.cells[(*lo, "negative")].friend
        holds.append(abs(g0) < SLIGHT)
        parts.insert(0, f"small at {cond_label(*lo)}: {g0:+.3f}")
    ev = (f"bell minus negative median friendliness small at low uncertainty and larger at "
          f"the highest intent level in {count(holds)}: " + listing(parts, 8))
    return claim(holds, ev)


