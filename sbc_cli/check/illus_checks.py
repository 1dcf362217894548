"""The Policy Illustration findings: checks of the 2D run of Fig. 15.

Each takes the `SimData` of `sbc_cli.check.sim_view` (whose `illus` is the
`Illustration` of `sbc_cli.sim.illustration.run_illustration`; a finding
that needs it is n/a without one) and returns an `Outcome`: how the
positive policy ends, the negative and bell-shaped times, alpha, H and F at
the start, at the marked points 110 mm and 50 mm from the target, and in
the final stall window. This module evaluates; it must not run the
illustration, read files or print.
"""

from __future__ import annotations

import math

import numpy as np

from sbc_cli.check.rules import Cases, Outcome, Parts, claim, count, listing, num
from sbc_cli.check.sim_view import SimData
from sbc_cli.check.tolerances import (
    AROUND,
    EPS,
    GAP_TOLERANCE,
    HALF_CONTROL,
    ILLUS_MID,
    ILLUS_NEAR,
    NEAR_ONE,
    PAPER_F_GAP,
    PAPER_POLICIES,
    PAPER_START_F,
    PAPER_TIMES,
    TIME_TOLERANCE,
)
from sbc_cli.sim.illustration import Illustration, IllustrationRun

__all__ = ["illus_110mm", "illus_50mm", "illus_friendliness_gap", "illus_positive_stuck",
           "illus_start", "illus_stuck_trail", "illus_times"]



def _positive_run(data: SimData) -> tuple[Illustration, IllustrationRun | None]:
    """The illustration and its positive policy's run (None when it was not run)."""
    illus = data.illus
    assert illus is not None
    return illus, illus.runs.get("positive")


def illus_positive_stuck(data: SimData) -> Outcome:
    illus, run = _positive_run(data)
    if run is None:
        return data.na("the positive policy in the illustration")
    end = np.asarray(run.steps["tip"])[-1]
    to_nominal = float(np.linalg.norm(end - illus.nominal))
    to_true = float(np.linalg.norm(end - illus.target))
    parts = Parts()
    parts.case("ends stuck", run.outcome == "stuck")
    closer = to_nominal < to_true
    certain = _stuck_is_closer(data, illus)
    if run.outcome == "stuck" and certain is not None:
        # given the stall rule's stall, where it ends is fixed: no further evidence
        (parts.construct("closer to the nominal target", certain) if closer
         else parts.contradict("closer to the nominal target", closer))
    else:
        parts.case("closer to the nominal target", closer)
    ev = (f"positive: {run.outcome} after {run.duration:.2f} s, ending {1000 * to_nominal:.1f} "
          f"mm from the nominal and {1000 * to_true:.1f} mm from the true target")
    return parts.outcome(ev, "", {"outcome": run.outcome, "to_nominal_m": to_nominal,
                                  "to_true_m": to_true})


def _stuck_is_closer(data: SimData, illus: Illustration) -> str | None:
    """Why a stuck run under the stall rule ends closer to the nominal than to the true
    target (None when the world does not fix it): a stall ends only within the nominal
    radius r of the robot's target, the robot's target lies `offset` from the true one, and
    offset > 2 r."""
    r = data.nominal_radius
    if not data.world.stall_rule or not illus.offset > 2 * r:
        return None
    return (f"under the stall rule a stall ends only {1000 * r:g} mm or less from the robot's "
            f"target, which is {1000 * illus.offset:g} mm from the true one (more than twice "
            "that): a stuck run ends closer to the nominal target")


def illus_times(data: SimData) -> Outcome:
    illus = data.illus
    assert illus is not None
    neg, bell = illus.runs.get("negative"), illus.runs.get("bell")
    if neg is None or bell is None:
        return data.na("the negative and bell-shaped policies in the illustration")
    tn, tb = neg.completion_time, bell.completion_time
    holds = [neg.outcome == "success", bell.outcome == "success",
             math.isfinite(tn) and math.isfinite(tb) and tn < tb,
             *(math.isfinite(t) and abs(t - PAPER_TIMES[p]) <= TIME_TOLERANCE * PAPER_TIMES[p]
               for p, t in (("negative", tn), ("bell", tb)))]
    ev = (f"negative {neg.outcome} in {neg.duration:.2f} s, bell {bell.outcome} in "
          f"{bell.duration:.2f} s (paper: {PAPER_TIMES['negative']:g} s and "
          f"{PAPER_TIMES['bell']:g} s); {count(holds)} checks hold")
    start_d = float(np.linalg.norm(illus.nominal))
    ev += (f"; the robot's target is {1000 * start_d:.1f} mm from the start, negative alpha "
           f"{float(neg.steps['alpha'][0]):.3f} there")
    return claim(holds, ev, "", {"negative_s": tn, "bell_s": tb})


def illus_start(data: SimData) -> Outcome:
    illus = data.illus
    assert illus is not None
    runs = illus.runs
    if not all(p in runs for p in PAPER_POLICIES):
        return data.na("all three policies in the illustration")
    a_pos, a_bell = float(runs["positive"].steps["alpha"][0]), float(runs["bell"].steps["alpha"][0])
    h_neg, f_neg = float(runs["negative"].H[0]), float(runs["negative"].F[0])
    parts = Parts()
    for p, a in (("positive", a_pos), ("bell", a_bell)):
        why = _start_alpha_zero(data, illus, p)
        if why is None:
            parts.case(f"{p} alpha = 0", a == 0.0)
        elif a == 0.0:
            parts.construct(f"{p} alpha = 0", why)
        else:
            parts.contradict(f"{p} alpha = 0", False)
    parts.case(f"negative H >= {NEAR_ONE:g}", h_neg >= NEAR_ONE)
    parts.case(f"negative F within {AROUND:g} of {PAPER_START_F:g}",
               abs(f_neg - PAPER_START_F) <= AROUND)
    ev = (f"at the start: alpha positive {a_pos:.3f}, bell {a_bell:.3f}; negative "
          f"H {h_neg:.3f} (paper: near 1), F {f_neg:.3f} (paper: about {PAPER_START_F:g})")
    ev += (f"; negative alpha {float(runs['negative'].steps['alpha'][0]):.3f}, the robot's "
           f"target {1000 * float(np.linalg.norm(illus.nominal)):.1f} mm from the start")
    return parts.outcome(ev, "", {"alpha_positive": a_pos, "alpha_bell": a_bell,
                                  "H_negative": h_neg, "F_negative": f_neg})


def _start_d(illus: Illustration) -> float:
    """The start's distance to the robot's target: the illustration starts at the origin."""
    return float(np.linalg.norm(illus.nominal))


def _start_alpha_zero(data: SimData, illus: Illustration, policy: str) -> str | None:
    """Why the policy's alpha at the start is exactly 0 by the model's equations (the start
    lies at d = D from the robot's target, where conf_in = erf(0) = 0), or None."""
    d = _start_d(illus)
    a = data.world.alpha_at(policy, d, illus.estimates)
    if a is None or a != 0.0:
        return None
    return (f"the start is {1000 * d:.1f} mm from the robot's target (D = "
            f"{1000 * data.config.model.D:g} mm, the edge of shared control), where the "
            f"{policy} policy's conf_in factor is erf(0) = 0: alpha = 0 by the model's "
            "equations")


def illus_friendliness_gap(data: SimData) -> Outcome:
    illus = data.illus
    assert illus is not None
    neg, bell = illus.runs.get("negative"), illus.runs.get("bell")
    if neg is None or bell is None:
        return data.na("the negative and bell-shaped policies in the illustration")
    gap = float(np.mean(bell.F)) - float(np.mean(neg.F))
    holds = [abs(gap - PAPER_F_GAP) <= GAP_TOLERANCE]
    ev = (f"mean friendliness bell {float(np.mean(bell.F)):.3f}, negative "
          f"{float(np.mean(neg.F)):.3f}: difference {gap:+.3f} (paper: {PAPER_F_GAP:g}, within "
          f"{GAP_TOLERANCE:g})")
    return claim(holds, ev, "", {"gap": gap})


def _nearest_step(run: IllustrationRun, target: np.ndarray, distance: float) -> tuple[int, float]:
    """The first step whose tip is nearest `distance` from the (true) target, and its distance."""
    b = np.linalg.norm(np.asarray(run.steps["tip"]) - target, axis=1)
    k = int(np.argmin(np.abs(b - distance)))
    return k, float(b[k])


def illus_110mm(data: SimData) -> Outcome:
    illus = data.illus
    assert illus is not None
    if not all(p in illus.runs for p in PAPER_POLICIES):
        return data.na("all three policies in the illustration")
    parts, where = Parts(), []
    for p in PAPER_POLICIES:
        run = illus.runs[p]
        k, b = _nearest_step(run, illus.target, ILLUS_MID)
        where.append(f"{p} step {k} at {1000 * b:.1f} mm")
        series = {"alpha": np.asarray(run.steps["alpha"], dtype=float), "H": run.H, "F": run.F}
        # positive and bell: more control to the robot, more help, less friendly;
        # negative: less help, friendlier
        want = {"alpha": 1, "H": 1, "F": -1} if p != "negative" else {"H": -1, "F": 1}
        rises = _alpha_rises(data, illus, p, b)
        if rises is not None and float(run.H[0]) == 0.0 and float(run.F[0]) >= 1.0 - EPS:
            # a part of the H and F cases, not a case: their end values are the evidence
            parts.construct(f"{p} H = 0 and F = 1 at the start", "alpha = 0 there, so m = x: "
                            "H = alpha cos(y, v) = 0 and F = cos(x, m) = 1 by the measures' "
                            "definitions; the H and F trends rest on their values at the "
                            "marked step", counted=False)
        for name, sign in want.items():
            v0, v1 = float(series[name][0]), float(series[name][k])
            text = f"{p} {name} {v0:.3f} -> {v1:.3f} ({'rises' if sign > 0 else 'falls'})"
            ok = sign * (v1 - v0) > 0
            if name == "alpha" and rises is not None:
                (parts.construct(text, rises) if ok else parts.contradict(text, ok))
            else:
                parts.case(text, ok)
    ev = (f"from the start to the step nearest {1000 * ILLUS_MID:g} mm from the target "
          f"({', '.join(where)}): {count(parts.holds)} trends of evidence as the paper says"
          + (f" ({parts.certain} more certain by construction)" if parts.certain else "")
          + "; "
          + "; ".join(n for n, _ in parts.evidence))
    return parts.outcome(ev)


def _alpha_rises(data: SimData, illus: Illustration, policy: str, b: float) -> str | None:
    """Why the policy's alpha rises from the start to a step b from the true target, by the
    model's equations, or None: it is 0 at the start (`_start_alpha_zero`), and at the step
    the robot's target is between b - offset and b + offset away (the triangle inequality),
    inside (0, D), where each of its factors is positive."""
    if _start_alpha_zero(data, illus, policy) is None:
        return None
    lo, hi = b - illus.offset, b + illus.offset
    floor = data.world.alpha_floor(policy, lo, hi, illus.estimates)
    if floor is None or not floor > 0:
        return None
    return (f"alpha is 0 at the start, and at the step {1000 * b:.1f} mm from the true target "
            f"the robot's target is {1000 * lo:.1f}-{1000 * hi:.1f} mm away, inside (0, D), "
            f"where the {policy} policy's alpha is at least {floor:.3g} > 0")


def illus_50mm(data: SimData) -> Outcome:
    illus = data.illus
    assert illus is not None
    if not all(p in illus.runs for p in PAPER_POLICIES):
        return data.na("all three policies in the illustration")
    alpha, where = {}, []
    for p in PAPER_POLICIES:
        k, b = _nearest_step(illus.runs[p], illus.target, ILLUS_NEAR)
        alpha[p] = float(np.asarray(illus.runs[p].steps["alpha"], dtype=float)[k])
        where.append(f"{p} {alpha[p]:.3f} (step {k}, {1000 * b:.1f} mm)")
    parts = Parts()
    for p in ("negative", "bell"):
        parts.case(f"{p} below {HALF_CONTROL:g}", alpha[p] < HALF_CONTROL)
    parts.case(f"positive above {HALF_CONTROL:g}", alpha["positive"] > HALF_CONTROL)
    for p in ("negative", "bell"):
        parts.case(f"positive above {p}", alpha["positive"] > alpha[p])
    ev = (f"alpha at the step nearest {1000 * ILLUS_NEAR:g} mm from the target: "
          f"{', '.join(where)}; {count(parts.holds)} checks hold")
    if parts.failing():
        ev += f"; not: {listing(parts.failing())}"
    return parts.outcome(ev, "", alpha)


def illus_stuck_trail(data: SimData) -> Outcome:
    illus, run = _positive_run(data)
    if run is None:
        return data.na("the positive policy in the illustration")
    if run.outcome != "stuck":
        return Outcome("no", f"positive: {run.outcome} after {run.duration:.2f} s",
                       "The positive policy's illustration run did not end stuck: there is no "
                       "stall window.", {"outcome": run.outcome},
                       cases=Cases(evidence=1, holding=0))
    # the engine's final stall window: the steps after the anchor step of the end event
    F = np.asarray(run.F, dtype=float)[run.final_window(data.config.trial.rate_hz,
                                                        data.window_steps)]
    trail = [bool(f <= -1.0 + EPS) for f in F]
    if not trail:
        return data.na("steps in the positive run's final stall window")
    ev = (f"positive stuck after {run.duration:.2f} s; F = -1 at {count(trail)} steps of its "
          f"final stall window (the {len(trail)} steps after the stall's anchor at "
          f"{num(run.last_progress_t, '.2f')} s; W = {data.stuck_window:g} s = "
          f"{data.window_steps} steps; F there from {float(F.min()):.3f} to "
          f"{float(F.max()):.3f})")
    return claim(trail, ev, "", {"steps": len(trail), "at_minus_one": sum(trail)})


