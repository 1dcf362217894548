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
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
import pandas as pd

from sbc_cli.config import Config
from sbc_cli.model.policies import BUILTIN_POLICIES, Estimates

__all__ = ["STALL_ALPHA", "Derivation", "World", "within", "world_for"]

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

    @property
    def stall_rule(self) -> bool:
        return self.config.trial.stuck_rule == "stall"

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
            f"needs {STALL_ALPHA:g}"))

    def no_autonomy_cannot_fail(self) -> Derivation:
        """At autonomy L0 no approach below the top intent level can fail (docs/world.md).

        Under the stall rule with stuck_nominal_radius <= success_radius: after
        re-inference the robot's target is the true bolt, reached (success)
        before a stall within the radius could end the approach; a stall at the
        wrong bolt needs the tip within the radius of it by tau - W, and |m_t| <=
        A' puts the earliest arrival after that for every lower intent level.
        """
        t, cfg = self.config.trial, self.config
        if not self.stall_rule:
            return Derivation(False, f"trial.stuck_rule = {t.stuck_rule!r}")
        if not t.stuck_nominal_radius <= t.success_radius:
            return Derivation(False, f"stuck_nominal_radius {_mm(t.stuck_nominal_radius)} > "
                              f"the success radius {_mm(t.success_radius)}")
        if self.sigma_a[0] != 0:
            return Derivation(False, f"sigma_a = {_mm(self.sigma_a[0])} at autonomy L0")
        lower = t.intent_levels_s[:-1]
        if not lower or not self.home_to_bolt_m:
            return Derivation(False, "no intent level below the highest")
        nearest = min(self.home_to_bolt_m)
        arrival = (nearest - t.stuck_nominal_radius) / cfg.human.speed
        deadline = max(lower) - t.stuck_window
        return Derivation(arrival > deadline, (
            f"the earliest arrival within {_mm(t.stuck_nominal_radius)} of a wrong bolt is "
            f"({_mm(nearest)} - {_mm(t.stuck_nominal_radius)}) / A' = {arrival:.2f} s, "
            f"{'after' if arrival > deadline else 'not after'} tau - W = {max(lower):g} - "
            f"{t.stuck_window:g} = {deadline:g} s at intent L{len(lower) - 1}"))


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
                 home_to_bolt_m=_geometry(config, manifest))
