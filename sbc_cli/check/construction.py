"""What the run's world makes possible or certain, derived from the model (docs/world.md).

docs/world.md ("The outcome rule") derives from the model's equations which
success findings hold *by construction* under the stall rule, and which
intent-L5 failures cannot happen at all. A `World` holds what those
derivations need — the run's config, the policies' uncertainty estimates
(the run's calibration) and the home tip's distance to each bolt — and
answers them from the policy functions of `sbc_cli.model`, so that a
config with another stuck rule, nominal radius, stuck window or estimate
reading gets other answers. Nothing here looks at a policy's results; the
findings (`sbc_cli.check.simulation`) combine these answers with the run's
data. This module must not read files, run the simulator or print.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np
import pandas as pd

from sbc_cli.config import Config
from sbc_cli.model.arbitration import conf_au, conf_in
from sbc_cli.model.policies import BUILTIN_POLICIES, Estimates

__all__ = ["BOUNDS", "STALL_ALPHA", "Derivation", "Fixed", "World", "within", "world_for"]

STALL_ALPHA = 0.5
"""A stall needs alpha >= 0.5: the command (1 - alpha) x_t + alpha y_t vanishes only when
|(1 - alpha) x_t| = |alpha y_t|, and |y_t| <= |x_t| (docs/world.md, "The outcome rule")."""

_GRID = 2001
"""Distances at which a policy's alpha is evaluated between 0 and a radius (its peak)."""


@dataclass(frozen=True)
class Derivation:
    """One answer of the world: whether it holds, and why, with the numbers used."""

    holds: bool
    reason: str


BOUNDS: dict[str, tuple[float, float]] = {
    "rate": (0.0, 1.0), "alpha": (0.0, 1.0), "help": (-1.0, 1.0), "friend": (-1.0, 1.0),
    "H": (-1.0, 1.0), "F": (-1.0, 1.0), "time": (0.0, math.inf)}
"""The range every value of a measure lies in by its definition (docs/metrics.md): a rate
and alpha in [0, 1], helpfulness and friendliness in [-1, 1], a time >= 0."""


@dataclass(frozen=True)
class Fixed:
    """What the world fixes of one value: the interval it must lie in, exact when lo = hi.

    `reason` says why when the world fixes more than the measure's own bounds.
    """

    lo: float
    hi: float
    reason: str = ""

    @property
    def exact(self) -> bool:
        return self.lo == self.hi

    @property
    def derived(self) -> bool:
        """Fixed by a derivation of the world, not only by the measure's definition."""
        return bool(self.reason)

    def contains(self, v: float) -> bool:
        """Whether an observed value agrees with what the world fixes (NaN never does)."""
        return bool(self.lo <= v <= self.hi)

    @classmethod
    def bounds(cls, measure: str) -> Fixed:
        lo, hi = BOUNDS.get(measure, (-math.inf, math.inf))
        return cls(lo, hi)

    @classmethod
    def at(cls, value: float, reason: str) -> Fixed:
        return cls(value, value, reason)


def _mm(v: float) -> str:
    return "inf" if not math.isfinite(v) else f"{1000 * v:g} mm"


def within(radius: float) -> str:
    """"within 10 mm" (a radius in m), or "at any distance" for an unbounded one."""
    return f"within {_mm(radius)}" if math.isfinite(radius) else "at any distance"


@dataclass(frozen=True)
class World:
    """The run's config, the policies' estimates and the geometry the derivations use.

    Attributes:
        config: the run's config.
        sigma_n: the intent estimate (m) per intent level, None where unknown.
        sigma_a: the autonomy estimate (m) per autonomy level.
        source: where the estimates came from.
        home_to_bolt_m: distance of the home tip from each bolt head.
    """

    config: Config
    sigma_n: tuple[float | None, ...]
    sigma_a: tuple[float, ...]
    source: str
    home_to_bolt_m: tuple[float, ...]
    theta_max: float | None = None
    tracking_m: float = 0.0
    _memo: dict[tuple[Any, ...], Derivation] = field(default_factory=dict, compare=False,
                                                     repr=False)

    @property
    def stall_rule(self) -> bool:
        return self.config.trial.stuck_rule == "stall"

    # -- what a value can be -------------------------------------------------------------

    def fixed(self, intent: int, autonomy: int, policy: str, measure: str) -> Fixed:
        """What the world fixes of a policy's measure in a condition: a rate at 100 % where
        no approach can fail, else the measure's own bounds."""
        if measure == "rate" and self.cannot_fail(intent, autonomy, policy).holds:
            why = ("no approach can fail at autonomy L0 here (the stall at a wrong bolt and "
                   "the time limit are out of reach; derived as for success-100-no-autonomy)"
                   if autonomy == 0 else
                   "the negative and bell-shaped policies cannot fail with an autonomy offset "
                   "(derived as for success-100-negative-bell-with-autonomy)")
            return Fixed.at(1.0, "the rate is 100 % by construction: " + why)
        return Fixed.bounds(measure)

    def identical(self, autonomy: int, x: str, y: str) -> Derivation | None:
        """Two policies that are one function here (every measure equal, from the same
        draws), or None."""
        if {x, y} == {"positive", "bell"}:
            d = self.positive_is_bell(autonomy)
            if d.holds:
                return d
        return None

    def cannot_fail(self, intent: int, autonomy: int, policy: str) -> Derivation:
        """No approach of the policy in the condition can fail (its rate is 100 %)."""
        key = ("cannot_fail", intent, autonomy, policy)
        if key not in self._memo:
            if autonomy == 0:
                d = self.no_autonomy_cannot_fail([intent])
            elif policy in ("negative", "bell"):
                d = self.neg_bell_cannot_fail(autonomy)
            else:
                d = Derivation(False, f"the {policy} policy can stall at its target")
            self._memo[key] = d
        return self._memo[key]

    def peak_alpha(self, policy: str, intent: int, autonomy: int, radius: float
                   ) -> float | None:
        """The policy's largest alpha within `radius` of its target (0 < d), None if unknown.

        The negative policy reads sigma_a only; the others need the level's sigma_n.
        """
        fn = BUILTIN_POLICIES.get(policy)
        if fn is None or not 0 <= autonomy < len(self.sigma_a):
            return None
        sn = self.sigma_n[intent] if 0 <= intent < len(self.sigma_n) else None
        if sn is None:
            if policy != "negative":
                return None
            sn = 0.0  # a placeholder: conf_au does not read sigma_n
        D = self.config.model.D
        # beyond D every confidence is 0, so the peak lies within min(radius, D)
        d = np.linspace(0.0, min(radius, D), _GRID)[1:]
        alpha = np.asarray(fn(d, Estimates(sigma_n=sn, sigma_a=self.sigma_a[autonomy]),
                              self.config.model), dtype=float)
        return float(alpha.max())

    def alpha_at(self, policy: str, d: float, estimates: Estimates) -> float | None:
        """A built-in policy's alpha at distance d with these estimates, None for others."""
        fn = BUILTIN_POLICIES.get(policy)
        if fn is None:
            return None
        return float(np.asarray(fn(np.array([d]), estimates, self.config.model))[0])

    def alpha_floor(self, policy: str, lo: float, hi: float, estimates: Estimates
                    ) -> float | None:
        """A lower bound of a built-in policy's alpha for every d in [lo, hi] inside (0, D),
        from its factors' monotonicity: conf_in falls with d (its least at hi), conf_au rises
        (its least at lo); None outside (0, D) or for other policies."""
        model = self.config.model
        if not 0 < lo <= hi < model.D or policy not in BUILTIN_POLICIES:
            return None
        ci = float(conf_in(hi, estimates.sigma_n, model.D, model.E))
        ca = float(conf_au(lo, estimates.sigma_a, model.D, model.gamma))
        return {"positive": ci, "negative": ca, "bell": ci * ca}[policy]

    def can_stall(self, policy: str, intent: int, autonomy: int) -> Derivation | None:
        """Can the policy's alpha reach 0.5 within stuck_nominal_radius of its target?

        None when the estimates are unknown.
        """
        r = self.config.trial.stuck_nominal_radius
        peak = self.peak_alpha(policy, intent, autonomy, r)
        if peak is None:
            return None
        verb = "reaches" if peak >= STALL_ALPHA else "stays below"
        return Derivation(peak >= STALL_ALPHA,
                          f"the {policy} policy's alpha {verb} {STALL_ALPHA:g} {within(r)} "
                          f"of its target at i{intent}_a{autonomy} (peak {peak:.3f})")

    def positive_is_bell(self, autonomy: int) -> Derivation:
        """The bell-shaped policy is the positive one at this autonomy level (sigma_a = 0)."""
        sa = self.sigma_a[autonomy] if 0 <= autonomy < len(self.sigma_a) else math.nan
        if sa == 0:
            return Derivation(True, f"at autonomy L{autonomy} sigma_a = 0, so conf_au = 1 at "
                              "every d > 0 and the bell-shaped alpha is the positive one; "
                              "both run from the same draws")
        return Derivation(False, f"at autonomy L{autonomy} sigma_a = {_mm(sa)}")

    def neg_bell_cannot_fail(self, autonomy: int) -> Derivation:
        """Negative and bell can neither stall at a target nor be held until the time limit.

        Under the stall rule: the negative policy's alpha (the bell-shaped one's
        is at most it, conf_in <= 1) stays below 0.5 within stuck_nominal_radius
        of any target, and within the offset of the perceived bolt, so no
        cancellation point between the perceived and the true bolt holds the tip.
        """
        return self.neg_bell_cannot_fail_at([autonomy])

    def neg_bell_cannot_fail_at(self, levels: list[int]) -> Derivation:
        """`neg_bell_cannot_fail` at every one of these autonomy levels, in one sentence."""
        t = self.config.trial
        if not self.stall_rule:
            return Derivation(False, f"trial.stuck_rule = {t.stuck_rule!r}")
        bad = [a for a in levels if not 0 < a < len(t.autonomy_levels_m)]
        if bad or not levels:
            return Derivation(False, f"no autonomy offset at L{bad[0] if bad else '-'}")
        peaks = []
        for a in levels:
            near = self.peak_alpha("negative", 0, a, t.stuck_nominal_radius)
            between = self.peak_alpha("negative", 0, a, t.autonomy_levels_m[a])
            assert near is not None and between is not None  # negative needs sigma_a only
            peaks.append((a, near, between))
        ok = all(max(n, b) < STALL_ALPHA for _, n, b in peaks)
        return Derivation(ok, (
            "under the stall rule the negative policy's alpha (the bell-shaped one's is at "
            f"most it) peaks, {within(t.stuck_nominal_radius)} of the target / within the "
            "offset from the perceived bolt, at "
            + ", ".join(f"L{a} {n:.3f}/{b:.3f}" for a, n, b in peaks)
            + f" (sigma_a {', '.join(_mm(self.sigma_a[a]) for a, _, _ in peaks)}); a stall "
            f"needs {STALL_ALPHA:g}; that no stall between the bolts holds the tip until the "
            "time limit is docs/world.md's argument, not derived here"))

    # -- the stall at a wrong bolt and the time limit, in control steps ------------------

    @property
    def step_travel(self) -> float:
        """The farthest the tip moves in one control step: |m_t| dt <= A' dt (|x_t| = A',
        |y_t| <= A'), plus the run's largest tracking error (its manifest's)."""
        return self.config.human.speed * self.config.dt + self.tracking_m

    def earliest_anchor_step(self) -> int:
        """The first step at which a stall's anchor can lie close enough to a bolt for the
        stall to end within stuck_nominal_radius of it: a stall ends W steps after its
        anchor with the tip still within stuck_radius of the anchor, so the anchor is within
        stuck_nominal_radius + stuck_radius of the bolt, and the tip starts at the nearest
        home-to-bolt distance."""
        t = self.config.trial
        reach = min(self.home_to_bolt_m) - t.stuck_nominal_radius - t.stuck_radius
        return max(0, math.ceil(reach / self.step_travel))

    def stall_deadline_step(self, intent: int) -> int:
        """The last anchor step of a stall that ends before re-inference: the wrong-target
        period is the steps before round(tau * rate), and the stall ends W steps later."""
        t = self.config.trial
        return t.steps(t.intent_levels_s[intent]) - 1 - t.steps(t.stuck_window)

    def latest_success_step(self, intent: int) -> int | None:
        """At autonomy L0, the last step by which every approach of this intent level has
        succeeded after re-inference; None when the run's Theta draws are unknown or reach
        90 degrees.

        From re-inference on, both inputs point at the true bolt (sigma_a = 0): x_t . u =
        A' cos theta_t >= A' cos max|Theta| and y_t = A' u while b >= A' / rate, so with
        |m_t| <= A' the distance b to the bolt obeys b' <= sqrt(b^2 - 2 A' dt cos b +
        (A' dt)^2) + the tracking error, from at most the farthest home-to-bolt distance
        plus the travel of the wrong-target period.
        """
        if self.theta_max is None or not self.home_to_bolt_m:
            return None
        c = math.cos(self.theta_max)
        t, cfg = self.config.trial, self.config
        if c <= 0:
            return None
        start = t.steps(t.intent_levels_s[intent])
        b = max(self.home_to_bolt_m) + start * self.step_travel
        delta = cfg.human.speed * cfg.dt
        k = start
        limit = t.steps(t.time_limit)
        while b > t.success_radius and k <= limit:
            b = math.sqrt(max(b * b - 2.0 * delta * c * b + delta * delta, 0.0)) + self.tracking_m
            k += 1
        return k

    def no_autonomy_cannot_fail(self, levels: list[int] | None = None) -> Derivation:
        """At autonomy L0 no approach at these intent levels (default: all but the top) can
        fail (docs/world.md), in control steps.

        Under the stall rule with stuck_nominal_radius <= success_radius: after
        re-inference the robot's target is the true bolt, reached (success) before a
        stall within the radius could end the approach; a stall at a wrong bolt needs its
        anchor by `stall_deadline_step`, after `earliest_anchor_step` for each level; and
        the time limit comes after `latest_success_step`.
        """
        t = self.config.trial
        if not self.stall_rule:
            return Derivation(False, f"trial.stuck_rule = {t.stuck_rule!r}")
        if not t.stuck_nominal_radius <= t.success_radius:
            return Derivation(False, f"stuck_nominal_radius {_mm(t.stuck_nominal_radius)} > "
                              f"the success radius {_mm(t.success_radius)}")
        if self.sigma_a[0] != 0:
            return Derivation(False, f"sigma_a = {_mm(self.sigma_a[0])} at autonomy L0")
        if levels is None:
            levels = list(range(len(t.intent_levels_s) - 1))
        if not levels or not self.home_to_bolt_m:
            return Derivation(False, "no intent level below the highest")
        stall = self._wrong_stall(levels)
        if not stall.holds:
            return stall
        timeout = self._no_timeout(levels)
        return Derivation(timeout.holds, f"{stall.reason}; {timeout.reason}")

    def wrong_stall_at(self, intent: int) -> Derivation:
        """Holds when no stall at a wrong bolt can end an approach of this intent level at
        autonomy L0 before re-inference (its anchor cannot come within reach in time)."""
        return self._wrong_stall([intent])

    def _wrong_stall(self, levels: list[int]) -> Derivation:
        t, dt = self.config.trial, self.config.dt
        first = self.earliest_anchor_step()
        top = max(levels, key=lambda i: t.intent_levels_s[i])
        last = self.stall_deadline_step(top)
        reach = min(self.home_to_bolt_m) - t.stuck_nominal_radius - t.stuck_radius
        return Derivation(first > last, (
            f"a stall at a wrong bolt needs its anchor within {_mm(t.stuck_nominal_radius)} + "
            f"the {_mm(t.stuck_radius)} stall ball of it, at the earliest at step "
            f"ceil(({_mm(min(self.home_to_bolt_m))} - {_mm(t.stuck_nominal_radius)} - "
            f"{_mm(t.stuck_radius)}) / {1000 * self.step_travel:.4g} mm) = {first} "
            f"({first * dt:.2f} s; (distance) / A' = {reach / self.config.human.speed:.2f} s), "
            f"{'after' if first > last else 'not after'} the last anchor step that ends "
            f"before re-inference at intent L{top}, {t.steps(t.intent_levels_s[top])} - 1 - "
            f"{t.steps(t.stuck_window)} = {last} ({last * dt:.2f} s)"))

    def _no_timeout(self, levels: list[int]) -> Derivation:
        t, dt = self.config.trial, self.config.dt
        top = max(levels, key=lambda i: t.intent_levels_s[i])
        latest = self.latest_success_step(top)
        limit = t.steps(t.time_limit)
        if latest is None:
            why = ("the run's Theta draws are unknown (no seed and sets)"
                   if self.theta_max is None else
                   f"max |Theta| = {math.degrees(self.theta_max):.1f} deg >= 90 deg")
            return Derivation(False, f"the time limit is not derived: {why}")
        assert self.theta_max is not None
        return Derivation(latest < limit, (
            f"after re-inference every approach succeeds by step {latest} ({latest * dt:.2f} "
            f"s; closing at least A' cos {math.degrees(self.theta_max):.1f} deg, the run's "
            f"largest |Theta|, per step), {'before' if latest < limit else 'not before'} the "
            f"time limit's step {limit}"))


# --------------------------------------------------------------------------- building one


@lru_cache(maxsize=8)
def _home_to_bolts(scene_json: str) -> tuple[float, ...]:
    """Distances from the home tip (forward kinematics of home_q) to the bolt heads."""
    from sbc_cli.config import config_from_dict
    from sbc_cli.scene.kinematics import chain_for
    from sbc_cli.scene.mico import bolt_layout

    scene = config_from_dict({"scene": json.loads(scene_json)}).scene
    tip, _, _ = chain_for(scene.tool_length).forward(np.asarray(scene.home_q, dtype=float))
    return tuple(float(x) for x in np.linalg.norm(bolt_layout(scene) - tip[0], axis=1))


def _geometry(config: Config, manifest: dict[str, Any]) -> tuple[float, ...]:
    try:
        bolts = np.asarray(manifest["bolts"], dtype=float).reshape(-1, 3)
        home = np.asarray(manifest["home_tip"], dtype=float).reshape(3)
        if len(bolts) and np.isfinite(bolts).all() and np.isfinite(home).all():
            return tuple(float(x) for x in np.linalg.norm(bolts - home, axis=1))
    except (KeyError, TypeError, ValueError):
        pass  # not a sweep's manifest: the config's own scene
    return _home_to_bolts(json.dumps(config.to_dict()["scene"], sort_keys=True))


def _from_manifest(config: Config, manifest: dict[str, Any]
                   ) -> tuple[tuple[float | None, ...], tuple[float, ...]] | None:
    cal = manifest.get("calibration")
    if not isinstance(cal, dict):
        return None
    try:
        sn = tuple(float(v) for v in cal["sigma_n"])
        sa = tuple(float(v) for v in cal["sigma_a"])
    except (KeyError, TypeError, ValueError):
        return None
    t = config.trial
    if len(sn) != len(t.intent_levels_s) or len(sa) != len(t.autonomy_levels_m):
        return None
    return sn, sa


def _from_table(config: Config, table: pd.DataFrame, column: str, level: str, n: int
                ) -> tuple[float | None, ...] | None:
    """One estimate per level: the median of the table's recorded values, None where absent."""
    if column not in table.columns or level not in table.columns:
        return None
    v = pd.to_numeric(table[column], errors="coerce")
    lv = pd.to_numeric(table[level], errors="coerce")
    med = v.groupby(lv).median()
    out = tuple(float(med[k]) if k in med.index and math.isfinite(med[k]) else None
                for k in range(n))
    return out if any(x is not None for x in out) else None


def _sigma_a_of_config(config: Config) -> tuple[float, ...]:
    """sigma_a by construction of the draws: every perceived bolt lies exactly one offset
    from the true one, so the calibration's mean squared distance is the offset squared
    (divided by 3 with the per-axis reading)."""
    div = math.sqrt(3.0) if config.estimate.reading == "per-axis" else 1.0
    return tuple(o / div for o in config.trial.autonomy_levels_m)


def world_for(config: Config, manifest: dict[str, Any] | None = None,
              table: pd.DataFrame | None = None) -> World:
    """The world of a run: estimates from its manifest's calibration, else from the table's
    recorded `sigma_n`/`sigma_a`, else sigma_a from the config (sigma_n then unknown)."""
    t = config.trial
    ni, na = len(t.intent_levels_s), len(t.autonomy_levels_m)
    manifest = manifest or {}
    got = _from_manifest(config, manifest)
    if got is not None:
        sn, sa, source = got[0], got[1], "the run's calibration (manifest)"
    else:
        tn = _from_table(config, table, "sigma_n", "intent_level", ni) \
            if table is not None else None
        ta = _from_table(config, table, "sigma_a", "autonomy_level", na) \
            if table is not None else None
        derived = _sigma_a_of_config(config)
        sa = tuple(x if x is not None else derived[k] for k, x in enumerate(ta)) \
            if ta is not None else derived
        sn = tn if tn is not None else (None,) * ni
        source = ("the logs' recorded estimates (metrics table)" if tn is not None else
                  "the config (sigma_a = the offset; sigma_n unknown: no calibration given)")
    return World(config=config, sigma_n=sn, sigma_a=sa, source=source,
                 home_to_bolt_m=_geometry(config, manifest),
                 theta_max=_theta_max(config, manifest, table),
                 tracking_m=_tracking(manifest))


def _draws(manifest: dict[str, Any], table: pd.DataFrame | None) -> tuple[int, int] | None:
    """The sweep's (seed, sets): the manifest's, else the table's one seed and its sets."""
    try:
        return int(manifest["seed"]), int(manifest["sets"])
    except (KeyError, TypeError, ValueError):
        pass
    if table is None or not {"seed", "set"} <= set(table.columns) or table.empty:
        return None
    seeds = pd.to_numeric(table["seed"], errors="coerce").dropna().unique()
    sets = pd.to_numeric(table["set"], errors="coerce").dropna()
    if len(seeds) != 1 or sets.empty:
        return None
    return int(seeds[0]), int(sets.max()) + 1


def _theta_max(config: Config, manifest: dict[str, Any], table: pd.DataFrame | None
               ) -> float | None:
    """The largest |Theta| of the run's sets at autonomy L0 (the sweep's own draws, made
    again from its seed: an input of the run, not a result), None when unknown."""
    from sbc_cli.sim.design import Condition, set_thetas

    got = _draws(manifest, table)
    if got is None:
        return None
    seed, sets = got
    conds = [Condition(i, 0) for i in range(len(config.trial.intent_levels_s))]
    return float(np.abs(set_thetas(config, seed, sets, conds)).max()) if sets > 0 else None


def _tracking(manifest: dict[str, Any]) -> float:
    """The run's largest per-step tracking error (m), 0 when its manifest has none."""
    try:
        v = float(manifest["tracking"]["max_m"])
    except (KeyError, TypeError, ValueError):
        return 0.0
    return v if math.isfinite(v) and v >= 0 else 0.0
