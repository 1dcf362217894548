"""Intent inference of docs/model.md §3: eye modality, hand modality and their fusion.

This module owns the framework's front end: the gaze features and the
eye-modality posterior p(T|E) (paper eq. IIEM), the maximum-entropy
hand-modality posterior p(T|L_{S->c}) (eq. IIHM, Dragan & Srinivasa 2013),
their Bayesian fusion into the nominal target (eq. IF), an online tracker
with bounded memory, gaze synthesis for simulations, and the data of the
paper's Fig. 1. Everything is pure numpy; randomness only comes from an
explicit `numpy.random.Generator`. It must not do I/O, plot, or know about
the scene, the simulator or the logs: targets and positions arrive as plain
arrays in metres (any frame, as long as gaze, tip and targets share it).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "GazeModel",
    "GazeFeatures",
    "DEFAULT_GAZE_MODEL",
    "HAND_BETA",
    "filter_gaze",
    "gaze_features",
    "gaze_log_likelihood",
    "gaze_posterior",
    "hand_log_likelihood",
    "hand_posterior",
    "fuse_posteriors",
    "nominal_target",
    "synthesize_gaze",
    "IntentTracker",
    "FusionDemo",
    "fusion_demo",
    "settle_index",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

HAND_BETA = 50.0
"""Rationality of the hand model (1/m). Our choice: one e-fold per 2 cm of
detour. Reaching a bolt's neighbour (8 cm spacing, docs/model.md §4 scene) *through*
the bolt costs about 7 cm of detour, a likelihood ratio of e^-3.5 ~ 0.03,
while the ~0.5 cm excess path of the simulated human's curved approach
(SS2, mu_theta = 20 deg) costs only e^-0.25 for the true target."""

_PUPIL_Z_CLIP = 3.0
"""Pupil z-scores are clipped to +-3 so one artefact (a blink edge) cannot
dominate; our choice."""


@dataclass(frozen=True)
class GazeModel:
    """Dwell-weighted log-linear gaze likelihood, paper eq. IIEM.

    Each filtered gaze sample t contributes to target k the evidence

        e_tk = dt * w_tk * (w_dwell - w_speed * v_t / speed_ref
                            + w_pupil * z_t - w_conc * d_tk^2 / radius^2)

    with d_tk the distance of the filtered gaze to target k,
    w_tk = exp(-d_tk^2 / (2 radius^2)) the soft "near the target" weight,
    v_t the filtered gaze speed and z_t the pupil z-score. Summed over t,
    each sample discounted by exp(-age / memory_s), this is exactly the
    log-linear model of the four features of `GazeFeatures`:

        log p(E|T=k) = dwell_k * (w_dwell - w_speed * speed_k / speed_ref
                                  + w_pupil * pupil_k
                                  - w_conc * (concentration_k / radius)^2)

    so evidence grows with time looked at, is cancelled while the gaze only
    sweeps past (saccade), turns negative for gaze that hovers between
    targets, and fades once the eyes have moved on (the paper's E is the gaze
    "measured since eyes dwelling"). Defaults are our choices, each with its
    reason below.
    """

    # Moving-average length in samples. 3 samples = 0.15 s at the paper's
    # 20 Hz: shorter than a fixation (200-300 ms), so fixations survive,
    # long enough to average out tremor and microsaccade jitter.
    window: int = 3
    # Kernel radius (m). Half the 8 cm bolt spacing is 4 cm; at 2.5 cm the
    # neighbouring bolt (3.2 radii away) gets weight 0.6 %, and 2.5 cm is
    # 2.5x a typical 1 deg eye-tracker accuracy at 60 cm viewing distance.
    radius: float = 0.025
    # Log-odds per second of on-target dwell: 1 s of fixation gives e^4 ~ 55:1,
    # 0.25 s (one fixation) e^1; a few fixations decide, one glance does not.
    w_dwell: float = 4.0
    # Equal to w_dwell so a sample moving at speed_ref carries no evidence.
    w_speed: float = 4.0
    # Saccade speed threshold (m/s): the common I-VT threshold of 30 deg/s
    # is 0.31 m/s on a surface 60 cm away.
    speed_ref: float = 0.3
    # Per second of dwell per pupil SD. A quarter of w_dwell: task-evoked
    # dilation is a weak, slow cue confounded by luminance.
    w_pupil: float = 1.0
    # Half of w_dwell, so e_tk changes sign at d = sqrt(2) * radius = 3.5 cm,
    # just inside half the bolt spacing: gaze between two bolts is evidence
    # for neither.
    w_conc: float = 2.0
    # Forgetting time constant (s); inf keeps every sample forever. 2 s: the
    # eyes lead the hand by about a second, so gaze older than a couple of
    # seconds says where the person looked, not where the hand is going; a
    # steady fixation saturates at about w_dwell * memory_s = 8 nats.
    memory_s: float = 2.0

    def __post_init__(self) -> None:
        """Reject parameters the model cannot use."""
        if self.window < 1:
            raise ValueError(f"GazeModel.window must be >= 1, got {self.window}")
        if not self.radius > 0:
            raise ValueError(f"GazeModel.radius must be > 0, got {self.radius}")
        if not self.speed_ref > 0:
            raise ValueError(f"GazeModel.speed_ref must be > 0, got {self.speed_ref}")
        if not self.memory_s > 0:
            raise ValueError(
                f"GazeModel.memory_s must be > 0 (inf: no forgetting), got {self.memory_s}"
            )
        for name in ("w_dwell", "w_speed", "w_pupil", "w_conc"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"GazeModel.{name} must be finite and >= 0, got {value}")


DEFAULT_GAZE_MODEL = GazeModel()


@dataclass(frozen=True, eq=False)
class GazeFeatures:
    """Per-target gaze features after the sliding-window filter, paper eq. IIEM."""

    dwell: FloatArray
    """Soft dwell time near each target (s): dt * sum_t w_tk (age-discounted)."""
    speed: FloatArray
    """Dwell-weighted mean filtered gaze speed near each target (m/s); 0 if never near."""
    pupil: FloatArray
    """Dwell-weighted mean pupil z-score near each target; 0 without pupil data."""
    concentration: FloatArray
    """Dwell-weighted RMS distance of the filtered gaze from each target (m)."""


# --------------------------------------------------------------------------- helpers


def _points(x: ArrayLike, name: str, dim: int | None = None) -> FloatArray:
    """(N, D) finite float array with N >= 1 (and D == dim if given)."""
    a = np.asarray(x, dtype=float)
    if a.ndim != 2 or a.shape[0] < 1 or a.shape[1] < 1:
        raise ValueError(f"{name} must be an (N, 3) array with N >= 1, got shape {a.shape}")
    if dim is not None and a.shape[1] != dim:
        raise ValueError(f"{name} has {a.shape[1]} coordinates, targets have {dim}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite")
    return a


def _point(x: ArrayLike, name: str, dim: int) -> FloatArray:
    """One finite point of `dim` coordinates."""
    a = np.asarray(x, dtype=float).reshape(-1)
    if a.shape != (dim,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be a finite point of {dim} coordinates")
    return a


def _positive(x: float, name: str) -> float:
    """A finite number > 0."""
    v = float(x)
    if not (np.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be finite and > 0, got {x}")
    return v


def _log_prior(prior: ArrayLike | None, k: int) -> FloatArray:
    """Log of the normalised prior over k targets (uniform when None)."""
    if prior is None:
        return np.full(k, -np.log(k))
    p = np.asarray(prior, dtype=float)
    if p.shape != (k,):
        raise ValueError(f"prior must have shape ({k},), got {p.shape}")
    if not np.all(np.isfinite(p)) or np.any(p < 0) or not p.sum() > 0:
        raise ValueError("prior must be finite, non-negative and not all zero")
    with np.errstate(divide="ignore"):
        result: FloatArray = np.log(p / p.sum())
        return result


def _normalise_log(logp: FloatArray) -> FloatArray:
    """exp(logp) normalised along the last axis, stable (log-sum-exp)."""
    m = np.max(logp, axis=-1, keepdims=True)
    if not np.all(np.isfinite(m)):
        raise ValueError("no target has non-zero probability (disjoint supports?)")
    p = np.exp(logp - m)
    out: FloatArray = p / p.sum(axis=-1, keepdims=True)
    return out


# --------------------------------------------------------------------------- eye


def filter_gaze(gaze: ArrayLike, window: int) -> FloatArray:
    """Causal moving-average filter of the gaze, paper §IIEM's sliding window.

    Sample t is the mean of raw samples max(0, t-window+1)..t, so the filter
    needs no future data and the online tracker reproduces it exactly.
    """
    if int(window) < 1:
        raise ValueError(f"window must be >= 1, got {window}")
    g = np.asarray(gaze, dtype=float)
    squeeze = g.ndim == 1
    g2 = g.reshape(len(g), -1)
    n = g2.shape[0]
    c = np.vstack([np.zeros((1, g2.shape[1])), np.cumsum(g2, axis=0)])
    idx = np.arange(n)
    lo = np.maximum(idx - int(window) + 1, 0)
    out: FloatArray = (c[idx + 1] - c[lo]) / (idx + 1 - lo)[:, None]
    return out[:, 0] if squeeze else out


def _pupil_z(pupil_filtered: FloatArray) -> FloatArray:
    """Causal pupil z-score against the expanding mean and SD, clipped to +-3."""
    q = pupil_filtered - pupil_filtered[0]  # shift for a stable running variance
    n = np.arange(1, len(q) + 1, dtype=float)
    mean = np.cumsum(q) / n
    var = np.maximum(np.cumsum(q * q) / n - mean * mean, 0.0)
    sd = np.sqrt(var)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(sd > 1e-12, (q - mean) / np.where(sd > 1e-12, sd, 1.0), 0.0)
    return np.clip(z, -_PUPIL_Z_CLIP, _PUPIL_Z_CLIP)


def _decay(dt: float, memory_s: float) -> float:
    """Per-sample discount exp(-dt / memory_s) (1 for no forgetting)."""
    return 1.0 if np.isinf(memory_s) else float(np.exp(-dt / memory_s))


def _gaze_sums(
    gaze: ArrayLike,
    targets: ArrayLike,
    dt: float,
    window: int,
    radius: float,
    pupil: ArrayLike | None,
    memory_s: float,
) -> FloatArray:
    """(6, K) discounted sums [1, w, w v, w z, w d^2, d^2] over the filtered samples."""
    tg = _points(targets, "targets")
    g = _points(gaze, "gaze", tg.shape[1])
    dt = _positive(dt, "dt")
    radius = _positive(radius, "radius")
    f = filter_gaze(g, window)
    v = np.zeros(len(f))
    v[1:] = np.linalg.norm(np.diff(f, axis=0), axis=1) / dt
    if pupil is None:
        z = np.zeros(len(f))
    else:
        p = np.asarray(pupil, dtype=float)
        if p.shape != (len(g),) or not np.all(np.isfinite(p)):
            raise ValueError(f"pupil must be a finite ({len(g)},) array, got shape {p.shape}")
        z = _pupil_z(filter_gaze(p, window))
    d2 = np.sum((f[:, None, :] - tg[None, :, :]) ** 2, axis=2)  # (N, K)
    w = np.exp(-d2 / (2.0 * radius * radius))
    if not memory_s > 0:
        raise ValueError(f"memory_s must be > 0 (inf: no forgetting), got {memory_s}")
    age = np.arange(len(f) - 1, -1, -1, dtype=float)
    a = _decay(dt, memory_s) ** age  # (N,), the newest sample has weight 1
    aw = a[:, None] * w
    return np.stack(
        [
            np.broadcast_to(a.sum(), w.shape[1:]),
            aw.sum(0),
            (aw * v[:, None]).sum(0),
            (aw * z[:, None]).sum(0),
            (aw * d2).sum(0),
            (a[:, None] * d2).sum(0),
        ]
    )


def _features_from_sums(s: FloatArray, dt: float) -> GazeFeatures:
    """GazeFeatures from the (6, K) sums of samples `dt` apart."""
    sn, sw, swv, swz, swd2, sd2 = s
    near = sw > 0
    safe = np.where(near, sw, 1.0)
    rms_all = np.sqrt(sd2 / np.where(sn > 0, sn, 1.0))
    return GazeFeatures(
        dwell=dt * sw,
        speed=np.where(near, swv / safe, 0.0),
        pupil=np.where(near, swz / safe, 0.0),
        concentration=np.where(near, np.sqrt(swd2 / safe), rms_all),
    )


def _score_from_sums(s: FloatArray, m: GazeModel, dt: float) -> FloatArray:
    """log p(E|T) of the GazeModel from the (6, K) sums."""
    _, sw, swv, swz, swd2, _ = s
    out: FloatArray = dt * (
        m.w_dwell * sw
        - m.w_speed / m.speed_ref * swv
        + m.w_pupil * swz
        - m.w_conc / (m.radius * m.radius) * swd2
    )
    return out


def gaze_features(
    gaze: ArrayLike,
    targets: ArrayLike,
    dt: float,
    window: int,
    *,
    pupil: ArrayLike | None = None,
    radius: float = DEFAULT_GAZE_MODEL.radius,
    memory_s: float = DEFAULT_GAZE_MODEL.memory_s,
) -> GazeFeatures:
    """Per-target dwell, speed, pupil and concentration features, paper eq. IIEM.

    `gaze` is (N, 3), `targets` (K, 3), `pupil` an optional (N,) diameter
    series (any unit; it is z-scored against its own running baseline, and
    absent means uninformative: all zeros). For a target the gaze never came
    near (dwell underflows to 0) the concentration is the plain RMS distance.
    Samples are discounted by exp(-age / memory_s) as in `GazeModel`.
    """
    s = _gaze_sums(gaze, targets, dt, window, radius, pupil, memory_s)
    return _features_from_sums(s, float(dt))


def gaze_log_likelihood(
    gaze: ArrayLike,
    targets: ArrayLike,
    dt: float,
    pupil: ArrayLike | None = None,
    params: GazeModel = DEFAULT_GAZE_MODEL,
) -> FloatArray:
    """Unnormalised log p(E|T) of the GazeModel, paper eq. IIEM."""
    s = _gaze_sums(gaze, targets, dt, params.window, params.radius, pupil, params.memory_s)
    return _score_from_sums(s, params, float(dt))


def gaze_posterior(
    gaze: ArrayLike,
    targets: ArrayLike,
    dt: float,
    prior: ArrayLike | None = None,
    pupil: ArrayLike | None = None,
    params: GazeModel = DEFAULT_GAZE_MODEL,
) -> FloatArray:
    """Eye-modality posterior p(T|E), paper eq. IIEM."""
    ll = gaze_log_likelihood(gaze, targets, dt, pupil, params)
    return _normalise_log(ll + _log_prior(prior, len(ll)))


# --------------------------------------------------------------------------- hand


def _hand_terms(
    start: FloatArray, current: FloatArray, path: float, targets: FloatArray, beta: float
) -> FloatArray:
    """-beta*(C(S->c) + C*(c->T)) + beta*C*(S->T) for every target."""
    to_goal = np.linalg.norm(targets - current, axis=1)
    from_start = np.linalg.norm(targets - start, axis=1)
    out: FloatArray = -beta * (path + to_goal) + beta * from_start
    return out


def hand_log_likelihood(
    trajectory: ArrayLike, targets: ArrayLike, beta: float = HAND_BETA
) -> FloatArray:
    """Unnormalised log p(L_{S->c}|T) with path-length cost, paper eq. IIHM.

    C(S->c) is the travelled polyline length and C*(a->b) the straight-line
    distance. C(S->c) is common to all targets, so it cancels in the
    posterior; it is kept so the value is the paper's likelihood ratio.
    """
    tg = _points(targets, "targets")
    tr = _points(trajectory, "trajectory", tg.shape[1])
    if not (np.isfinite(beta) and beta >= 0):
        raise ValueError(f"beta must be finite and >= 0, got {beta}")
    path = float(np.linalg.norm(np.diff(tr, axis=0), axis=1).sum())
    return _hand_terms(tr[0], tr[-1], path, tg, float(beta))


def hand_posterior(
    trajectory: ArrayLike,
    targets: ArrayLike,
    prior: ArrayLike | None = None,
    beta: float = HAND_BETA,
) -> FloatArray:
    """Hand-modality posterior p(T|L_{S->c}), paper eq. IIHM (Dragan & Srinivasa 2013)."""
    ll = hand_log_likelihood(trajectory, targets, beta)
    return _normalise_log(ll + _log_prior(prior, len(ll)))


# --------------------------------------------------------------------------- fusion


def fuse_posteriors(p_e: ArrayLike, p_h: ArrayLike, prior: ArrayLike | None = None) -> FloatArray:
    """Fused posterior, normalised p(T|E) p(T|L), paper eq. IF.

    Works along the last axis, so (steps, K) histories fuse in one call. If
    both posteriors were computed with the same non-uniform prior, pass it:
    it is divided out once so it is not counted twice (p(T|E,L) ∝
    p(T|E) p(T|L) / p(T) for conditionally independent modalities); with the
    default uniform prior this is exactly the paper's product.
    """
    e = np.asarray(p_e, dtype=float)
    h = np.asarray(p_h, dtype=float)
    if e.shape != h.shape or e.ndim < 1:
        raise ValueError(f"posteriors must have the same shape, got {e.shape} and {h.shape}")
    if not (np.all(np.isfinite(e)) and np.all(np.isfinite(h))) or np.any(e < 0) or np.any(h < 0):
        raise ValueError("posteriors must be finite and non-negative")
    with np.errstate(divide="ignore"):
        logp = np.log(e) + np.log(h)
    if prior is not None:
        lp = _log_prior(prior, e.shape[-1])
        logp = logp - np.where(np.isfinite(lp), lp, 0.0)
    return _normalise_log(logp)


def nominal_target(p_e: ArrayLike, p_h: ArrayLike, prior: ArrayLike | None = None) -> int:
    """Nominal target T_n = argmax p(T|E) p(T|L), paper eq. IF (ties: lowest index)."""
    fused = fuse_posteriors(p_e, p_h, prior)
    if fused.ndim != 1:
        raise ValueError("nominal_target takes one (K,) posterior per modality")
    return int(np.argmax(fused))


# --------------------------------------------------------------------------- synthesis


def synthesize_gaze(
    rng: np.random.Generator,
    targets: ArrayLike,
    true_id: int,
    n: int,
    dt: float,
    distractor_id: int | None = None,
    *,
    glance_s: float = 1.0,
    fixation_s: float = 0.3,
    fixation_sigma: float = 0.008,
    jitter_sigma: float = 0.004,
    wander_prob: float = 0.1,
    wander_margin: float = 0.05,
) -> FloatArray:
    """Synthetic gaze points (n, 3): fixations on the true target, for paper Fig. 1 / eq. IIEM.

    Gaze is a sequence of fixations joined by instantaneous saccades. A
    fixation lasts Gamma(shape 4, mean `fixation_s`) seconds (at least one
    sample) and sits at its target plus a per-fixation offset
    N(0, fixation_sigma^2) (tracker inaccuracy); every sample adds jitter
    N(0, jitter_sigma^2) (tremor, microsaccades: what the filter removes).
    While t < `glance_s` and a `distractor_id` is given, fixations land on
    the distractor (the early glances of Fig. 1); afterwards each fixation
    lands, with probability `wander_prob`, on a uniform point of the targets'
    bounding box grown by `wander_margin` (visual exploration), else on the
    true target.
    """
    tg = _points(targets, "targets")
    k, dim = tg.shape
    if not 0 <= true_id < k:
        raise ValueError(f"true_id {true_id} is not a target index (0..{k - 1})")
    if distractor_id is not None and not 0 <= distractor_id < k:
        raise ValueError(f"distractor_id {distractor_id} is not a target index (0..{k - 1})")
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    dt = _positive(dt, "dt")
    fixation_s = _positive(fixation_s, "fixation_s")
    if not 0.0 <= wander_prob <= 1.0:
        raise ValueError(f"wander_prob must be in [0, 1], got {wander_prob}")
    lo = tg.min(axis=0) - wander_margin
    hi = tg.max(axis=0) + wander_margin
    out = np.empty((n, dim))
    i = 0
    while i < n:
        if distractor_id is not None and i * dt < glance_s:
            centre = tg[distractor_id]
        elif rng.random() < wander_prob:
            centre = rng.uniform(lo, hi)
        else:
            centre = tg[true_id]
        length = max(1, int(round(rng.gamma(4.0, fixation_s / 4.0) / dt)))
        m = min(length, n - i)
        offset = rng.normal(0.0, fixation_sigma, dim)
        out[i : i + m] = centre + offset + rng.normal(0.0, jitter_sigma, (m, dim))
        i += m
    return out


# --------------------------------------------------------------------------- online


class IntentTracker:
    """Online eye-hand intent inference, paper eqs. IIEM, IIHM and IF.

    Bounded memory: the last `gaze_model.window` raw gaze (and pupil)
    samples for the moving average, the previous filtered gaze point, six
    discounted running sums per target (the sufficient statistics of
    `GazeModel`; discounting is a multiply per step), a
    running pupil mean/variance (Welford), and for the hand only the start
    point, the current tip and the running path length. After the same
    samples it returns what the batch functions return on the full history
    (up to rounding).
    """

    def __init__(
        self,
        targets: ArrayLike,
        dt: float,
        gaze_model: GazeModel = DEFAULT_GAZE_MODEL,
        beta: float = HAND_BETA,
        prior: ArrayLike | None = None,
    ) -> None:
        """Track intent over `targets` (K, 3) sampled every `dt` seconds."""
        self._targets = _points(targets, "targets")
        self._dt = _positive(dt, "dt")
        if not (np.isfinite(beta) and beta >= 0):
            raise ValueError(f"beta must be finite and >= 0, got {beta}")
        self._model = gaze_model
        self._beta = float(beta)
        k = len(self._targets)
        self._log_prior = _log_prior(prior, k)
        self._prior = None if prior is None else np.exp(self._log_prior)
        self._gaze_buf: deque[FloatArray] = deque(maxlen=gaze_model.window)
        self._pupil_buf: deque[float] = deque(maxlen=gaze_model.window)
        self._prev_filtered: FloatArray | None = None
        self._steps_since_gaze = 0
        self._pupil_n = 0
        self._pupil_mean = 0.0
        self._pupil_m2 = 0.0
        self._sums = np.zeros((6, k))
        self._decay = _decay(self._dt, gaze_model.memory_s)
        self._start: FloatArray | None = None
        self._tip: FloatArray | None = None
        self._path = 0.0
        self._steps = 0

    @property
    def steps(self) -> int:
        """Number of updates so far."""
        return self._steps

    @property
    def features(self) -> GazeFeatures:
        """Gaze features of all gaze samples so far, paper eq. IIEM."""
        return _features_from_sums(self._sums, self._dt)

    @property
    def p_eye(self) -> FloatArray:
        """Current eye posterior p(T|E), paper eq. IIEM."""
        return _normalise_log(_score_from_sums(self._sums, self._model, self._dt) + self._log_prior)

    @property
    def p_hand(self) -> FloatArray:
        """Current hand posterior p(T|L_{S->c}), paper eq. IIHM (the prior before any motion)."""
        if self._start is None or self._tip is None:
            return _normalise_log(self._log_prior.copy())
        ll = _hand_terms(self._start, self._tip, self._path, self._targets, self._beta)
        return _normalise_log(ll + self._log_prior)

    @property
    def p_fused(self) -> FloatArray:
        """Current fused posterior, paper eq. IF (prior counted once)."""
        return fuse_posteriors(self.p_eye, self.p_hand, self._prior)

    @property
    def nominal(self) -> int:
        """Current nominal target T_n, paper eq. IF."""
        return int(np.argmax(self.p_fused))

    def update(
        self,
        tip_position: ArrayLike,
        gaze_point: ArrayLike | None,
        pupil: float | None = None,
    ) -> int:
        """Add one time step and return the nominal target id, paper eq. IF.

        `gaze_point=None` is a lost sample (blink, tracking loss): the eye
        evidence is left unchanged and the next speed spans the gap.
        `pupil=None` counts as z = 0 and leaves the pupil baseline alone.
        """
        dim = self._targets.shape[1]
        tip = _point(tip_position, "tip_position", dim)
        if self._start is None:
            self._start = tip
        elif self._tip is not None:
            self._path += float(np.linalg.norm(tip - self._tip))
        self._tip = tip
        self._steps_since_gaze += 1
        if gaze_point is not None:
            self._add_gaze(_point(gaze_point, "gaze_point", dim), pupil)
        self._steps += 1
        return self.nominal

    def _add_gaze(self, g: FloatArray, pupil: float | None) -> None:
        """Fold one gaze sample into the running sums."""
        m, dt = self._model, self._dt
        self._gaze_buf.append(g)
        f = np.mean(np.stack(self._gaze_buf), axis=0)
        if self._prev_filtered is None:
            v = 0.0
        else:
            v = float(np.linalg.norm(f - self._prev_filtered)) / (dt * self._steps_since_gaze)
        self._prev_filtered = f
        self._sums *= self._decay**self._steps_since_gaze
        self._steps_since_gaze = 0
        z = 0.0
        if pupil is not None:
            p = float(pupil)
            if not np.isfinite(p):
                raise ValueError("pupil must be finite")
            self._pupil_buf.append(p)
            fp = float(np.mean(self._pupil_buf))
            self._pupil_n += 1
            delta = fp - self._pupil_mean
            self._pupil_mean += delta / self._pupil_n
            self._pupil_m2 += delta * (fp - self._pupil_mean)
            sd = np.sqrt(max(self._pupil_m2 / self._pupil_n, 0.0))
            if sd > 1e-12:
                z = float(np.clip((fp - self._pupil_mean) / sd, -_PUPIL_Z_CLIP, _PUPIL_Z_CLIP))
        d2 = np.sum((self._targets - f) ** 2, axis=1)
        w = np.exp(-d2 / (2.0 * m.radius * m.radius))
        self._sums += np.stack([np.ones_like(w), w, w * v, w * z, w * d2, d2])


# --------------------------------------------------------------------------- Fig. 1


def settle_index(argmaxes: ArrayLike, true_id: int) -> int | None:
    """First step from which the argmax is the true target to the end (None if never)."""
    a = np.asarray(argmaxes)
    wrong = np.flatnonzero(a != true_id)
    if len(wrong) == 0:
        return 0
    last = int(wrong[-1])
    return None if last == len(a) - 1 else last + 1


@dataclass(frozen=True, eq=False)
class FusionDemo:
    """Everything the paper's Fig. 1 (eye-hand fusion demo) draws, paper eq. IF."""

    targets: FloatArray
    """(3, 3) target positions (m); all on z = 0 so the figure is a plan view."""
    true_id: int
    eye_decoy_id: int
    """T_e: the target the early glances land on."""
    hand_decoy_id: int
    """T_h: the target the hand passes by."""
    dt: float
    t: FloatArray
    """(n,) time of each step (s)."""
    gaze: FloatArray
    """(n, 3) measured (raw) gaze points."""
    gaze_filtered: FloatArray
    """(n, 3) gaze after the sliding-window filter."""
    trajectory: FloatArray
    """(n, 3) end-effector positions; trajectory[0] is the start S."""
    p_eye: FloatArray
    """(n, 3) p(T|E) after each step."""
    p_hand: FloatArray
    """(n, 3) p(T|L_{S->c}) after each step."""
    p_fused: FloatArray
    """(n, 3) fused posterior after each step."""
    argmax_eye: IntArray
    argmax_hand: IntArray
    argmax_fused: IntArray
    eye_settle: int | None
    """First step from which the eye alone keeps the true target (None: never)."""
    hand_settle: int | None
    """First step from which the hand alone keeps the true target (None: never)."""
    fused_settle: int | None
    """First step from which the fusion keeps the true target (None: never)."""


def _demo_hand_path(waypoints: FloatArray, speed: float, dt: float, smooth: int) -> FloatArray:
    """Constant-speed polyline through `waypoints`, corners rounded by a moving average."""
    seg = np.linalg.norm(np.diff(waypoints, axis=0), axis=1)
    s_knots = np.concatenate([[0.0], np.cumsum(seg)])
    s = np.arange(0.0, s_knots[-1], speed * dt)
    s = np.append(s, s_knots[-1])
    path = np.stack([np.interp(s, s_knots, waypoints[:, j]) for j in range(3)], axis=1)
    # Centred moving average over an odd reflection at both ends: straight
    # end segments are reproduced exactly, so S and the goal stay in place.
    head = 2.0 * path[0] - path[smooth:0:-1]
    tail = 2.0 * path[-1] - path[-2 : -smooth - 2 : -1]
    pad = np.concatenate([head, path, tail])
    kernel = np.ones(2 * smooth + 1) / (2 * smooth + 1)
    out: FloatArray = np.stack(
        [np.convolve(pad[:, j], kernel, mode="valid") for j in range(3)], axis=1
    )
    return out


def fusion_demo(rng: np.random.Generator) -> FusionDemo:
    """Eye-hand fusion demonstration of the paper's Fig. 1, paper eq. IF.

    Plan-view scene (our construction): start S at the origin, the true
    target 0.30 m ahead, T_h off to the right at mid distance and T_e to the
    upper left. The hand heads for a point 3 cm beside T_h, passes it and
    turns to the true target (0.05 m/s, 20 Hz as the paper's human input).
    The eyes glance at T_e for the first 1.5 s (a fixation begun before then
    runs its course), then fixate the true target (`synthesize_gaze` with
    wandering off, so every wrong call is a decoy's); `rng` drives only the
    gaze, the hand path is fixed. Posteriors come from `IntentTracker` with
    the default models.
    """
    dt = 0.05
    true_id, eye_decoy, hand_decoy = 1, 0, 2
    targets = np.array([[-0.10, 0.26, 0.0], [0.0, 0.30, 0.0], [0.09, 0.16, 0.0]])
    start = np.zeros(3)
    beside_th = targets[hand_decoy] + np.array([-0.03, 0.0, 0.0])
    waypoints = np.stack([start, beside_th, targets[true_id]])
    trajectory = _demo_hand_path(waypoints, speed=0.05, dt=dt, smooth=6)
    n = len(trajectory)
    gaze = synthesize_gaze(
        rng, targets, true_id, n, dt, distractor_id=eye_decoy, glance_s=1.5, wander_prob=0.0
    )
    gaze[:, 2] = 0.0  # plan view: gaze lands on the work surface
    tracker = IntentTracker(targets, dt)
    p_eye = np.empty((n, 3))
    p_hand = np.empty((n, 3))
    p_fused = np.empty((n, 3))
    for i in range(n):
        tracker.update(trajectory[i], gaze[i])
        p_eye[i], p_hand[i], p_fused[i] = tracker.p_eye, tracker.p_hand, tracker.p_fused
    a_e, a_h, a_f = (np.argmax(p, axis=1).astype(np.int64) for p in (p_eye, p_hand, p_fused))
    return FusionDemo(
        targets=targets,
        true_id=true_id,
        eye_decoy_id=eye_decoy,
        hand_decoy_id=hand_decoy,
        dt=dt,
        t=np.arange(n, dtype=np.float64) * dt,
        gaze=gaze,
        gaze_filtered=filter_gaze(gaze, DEFAULT_GAZE_MODEL.window),
        trajectory=trajectory,
        p_eye=p_eye,
        p_hand=p_hand,
        p_fused=p_fused,
        argmax_eye=a_e,
        argmax_hand=a_h,
        argmax_fused=a_f,
        eye_settle=settle_index(a_e, true_id),
        hand_settle=settle_index(a_h, true_id),
        fused_settle=settle_index(a_f, true_id),
    )
