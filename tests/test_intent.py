"""Tests of sbc_cli.model.intent: known-answer cases, invariants, Fig. 1 demo."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from sbc_cli.model.intent import (
    DEFAULT_GAZE_MODEL,
    HAND_BETA,
    GazeModel,
    IntentTracker,
    filter_gaze,
    fuse_posteriors,
    fusion_demo,
    gaze_features,
    gaze_log_likelihood,
    gaze_posterior,
    hand_log_likelihood,
    hand_posterior,
    nominal_target,
    settle_index,
    synthesize_gaze,
)

DT = 0.05
# Three bolts 8 cm apart in a row (the scene's spacing), 30 cm in front of S.
TARGETS = np.array([[-0.08, 0.30, 0.0], [0.0, 0.30, 0.0], [0.08, 0.30, 0.0]])
START = np.zeros(3)


def straight(a: np.ndarray, b: np.ndarray, n: int) -> np.ndarray:
    """n points evenly from a to b."""
    return a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)


# --------------------------------------------------------------------------- hand


@pytest.mark.parametrize("k", [0, 1, 2])
def test_straight_trajectory_gives_its_target_the_highest_hand_posterior(k: int) -> None:
    tr = straight(START, START + 0.8 * (TARGETS[k] - START), 20)
    p = hand_posterior(tr, TARGETS)
    assert int(np.argmax(p)) == k
    assert p[k] > 0.5


def test_hand_log_likelihood_is_zero_for_the_straight_line_target() -> None:
    tr = straight(START, START + 0.5 * (TARGETS[1] - START), 11)
    ll = hand_log_likelihood(tr, TARGETS)
    assert ll[1] == pytest.approx(0.0, abs=1e-12)
    assert np.all(ll[[0, 2]] < 0)  # the triangle inequality: any other goal costs extra


def test_equidistant_trajectory_returns_the_prior() -> None:
    # Moving along +y keeps |c - T| - |S - T| equal for the mirror pair.
    targets = np.array([[-0.1, 0.3, 0.0], [0.1, 0.3, 0.0]])
    tr = straight(START, np.array([0.0, 0.2, 0.0]), 15)
    prior = np.array([0.3, 0.7])
    assert hand_posterior(tr, targets, prior) == pytest.approx(prior, abs=1e-12)


def test_hand_posterior_at_the_start_point_is_the_prior() -> None:
    prior = np.array([0.2, 0.5, 0.3])
    assert hand_posterior(START[None, :], TARGETS, prior) == pytest.approx(prior, abs=1e-15)
    assert hand_posterior(START[None, :], TARGETS) == pytest.approx(np.full(3, 1 / 3))


def test_path_length_cancels_in_the_posterior_but_not_in_the_likelihood() -> None:
    direct = straight(START, np.array([0.0, 0.1, 0.0]), 5)
    detour = np.vstack([START, [0.05, 0.05, 0.0], [0.0, 0.1, 0.0]])
    assert hand_posterior(direct, TARGETS) == pytest.approx(hand_posterior(detour, TARGETS))
    extra = np.linalg.norm([0.05, 0.05]) * 2 - 0.1
    diff = hand_log_likelihood(direct, TARGETS) - hand_log_likelihood(detour, TARGETS)
    assert diff == pytest.approx(np.full(3, HAND_BETA * extra))


def test_hand_posterior_is_stable_in_log_space() -> None:
    tr = straight(START, TARGETS[2], 30)
    p = hand_posterior(tr, TARGETS, beta=1e6)
    assert np.all(np.isfinite(p))
    assert p == pytest.approx([0.0, 0.0, 1.0])


def test_hand_posterior_respects_a_zero_prior() -> None:
    tr = straight(START, TARGETS[2], 30)
    p = hand_posterior(tr, TARGETS, prior=[1.0, 1.0, 0.0])
    assert p[2] == 0.0
    assert p.sum() == pytest.approx(1.0)


# --------------------------------------------------------------------------- eye


def test_filter_is_a_causal_moving_average() -> None:
    x = np.arange(6, dtype=float)[:, None] * np.ones((1, 3))
    f = filter_gaze(x, 3)
    assert f[:, 0] == pytest.approx([0.0, 0.5, 1.0, 2.0, 3.0, 4.0])
    assert filter_gaze(x, 1) == pytest.approx(x)


def test_filter_removes_high_frequency_jitter() -> None:
    rng = np.random.default_rng(0)
    jitter = rng.normal(0.0, 0.004, (400, 3))
    assert filter_gaze(jitter, 5).std() < 0.6 * jitter.std()


@pytest.mark.parametrize("k", [0, 1, 2])
def test_gaze_dwelling_on_a_target_gives_it_the_argmax(k: int) -> None:
    rng = np.random.default_rng(k)
    gaze = synthesize_gaze(rng, TARGETS, k, 60, DT, wander_prob=0.0)
    p = gaze_posterior(gaze, TARGETS, DT)
    assert int(np.argmax(p)) == k
    assert p[k] > 0.75


def test_gaze_features_of_a_steady_fixation() -> None:
    gaze = np.repeat(TARGETS[1][None, :], 20, axis=0)
    feats = gaze_features(gaze, TARGETS, DT, 3, memory_s=np.inf)
    assert feats.dwell[1] == pytest.approx(20 * DT)
    assert feats.speed[1] == pytest.approx(0.0, abs=1e-12)
    assert feats.concentration[1] == pytest.approx(0.0)
    assert np.all(feats.pupil == 0.0)  # no pupil data: uninformative
    # The neighbour 8 cm away: tiny dwell, concentration close to 8 cm.
    assert feats.dwell[0] < 0.01 * feats.dwell[1]
    assert feats.concentration[0] == pytest.approx(0.08)


def test_log_likelihood_is_the_documented_log_linear_model_of_the_features() -> None:
    rng = np.random.default_rng(3)
    gaze = synthesize_gaze(rng, TARGETS, 2, 60, DT, distractor_id=0)
    pupil = 4.0 + 0.2 * rng.standard_normal(60)
    m = DEFAULT_GAZE_MODEL
    f = gaze_features(gaze, TARGETS, DT, m.window, pupil=pupil, memory_s=m.memory_s)
    expected = f.dwell * (
        m.w_dwell
        - m.w_speed * f.speed / m.speed_ref
        + m.w_pupil * f.pupil
        - m.w_conc * (f.concentration / m.radius) ** 2
    )
    assert gaze_log_likelihood(gaze, TARGETS, DT, pupil) == pytest.approx(expected, rel=1e-9)


def test_constant_pupil_is_uninformative() -> None:
    rng = np.random.default_rng(4)
    gaze = synthesize_gaze(rng, TARGETS, 0, 50, DT)
    p_none = gaze_posterior(gaze, TARGETS, DT)
    p_flat = gaze_posterior(gaze, TARGETS, DT, pupil=np.full(50, 3.5))
    assert p_flat == pytest.approx(p_none, abs=1e-12)


def test_pupil_dilation_on_a_target_raises_its_posterior() -> None:
    # Equal dwell on targets 0 and 2; the pupil dilates only while on 2.
    gaze = np.vstack([np.repeat(TARGETS[[0]], 20, 0), np.repeat(TARGETS[[2]], 20, 0)])
    pupil = np.concatenate([np.full(20, 3.0), np.full(20, 3.6)])
    flat = GazeModel(memory_s=np.inf)
    p_none = gaze_posterior(gaze, TARGETS, DT, params=flat)
    p_pupil = gaze_posterior(gaze, TARGETS, DT, pupil=pupil, params=flat)
    assert p_pupil[2] > p_none[2]
    assert gaze_features(gaze, TARGETS, DT, 3, pupil=pupil).pupil[2] > 0


def test_a_saccade_sweeping_past_a_target_is_not_a_dwell() -> None:
    # Fixate 0, sweep across 1 in one step-per-sample, fixate 2 as long as 0.
    sweep = straight(TARGETS[0], TARGETS[2], 9)[1:-1]
    gaze = np.vstack([np.repeat(TARGETS[[0]], 15, 0), sweep, np.repeat(TARGETS[[2]], 15, 0)])
    f = gaze_features(gaze, TARGETS, DT, 3)
    assert f.speed[1] > DEFAULT_GAZE_MODEL.speed_ref
    p = gaze_posterior(gaze, TARGETS, DT)
    assert p[1] < min(p[0], p[2])


def test_memory_lets_late_fixations_override_early_glances() -> None:
    gaze = np.vstack([np.repeat(TARGETS[[0]], 30, 0), np.repeat(TARGETS[[1]], 30, 0)])
    assert int(np.argmax(gaze_posterior(gaze, TARGETS, DT))) == 1
    # Without forgetting the two 1.5 s dwells tie (up to the filter's ramp).
    p_inf = gaze_posterior(gaze, TARGETS, DT, params=GazeModel(memory_s=np.inf))
    assert abs(p_inf[0] - p_inf[1]) < 0.5


def test_gaze_far_from_every_target_gives_the_prior() -> None:
    gaze = np.tile([5.0, 5.0, 5.0], (20, 1))
    prior = np.array([0.5, 0.25, 0.25])
    assert gaze_posterior(gaze, TARGETS, DT, prior=prior) == pytest.approx(prior)


# --------------------------------------------------------------------------- fusion


def test_fusion_of_a_confident_and_a_uniform_posterior_is_the_confident_one() -> None:
    confident = np.array([0.05, 0.9, 0.05])
    uniform = np.full(3, 1 / 3)
    assert fuse_posteriors(confident, uniform) == pytest.approx(confident)
    assert fuse_posteriors(uniform, confident) == pytest.approx(confident)
    assert nominal_target(confident, uniform) == 1


def test_fusion_is_the_normalised_product() -> None:
    e = np.array([0.6, 0.3, 0.1])
    h = np.array([0.1, 0.5, 0.4])
    prod = e * h
    assert fuse_posteriors(e, h) == pytest.approx(prod / prod.sum())
    assert nominal_target(e, h) == 1  # neither modality's argmax... e says 0, h says 1


def test_fusion_counts_a_shared_prior_once() -> None:
    prior = np.array([0.5, 0.3, 0.2])
    assert fuse_posteriors(prior, prior, prior) == pytest.approx(prior)


def test_fusion_broadcasts_over_histories_and_rejects_disjoint_supports() -> None:
    e = np.array([[1.0, 0.0, 0.0], [0.2, 0.3, 0.5]])
    h = np.array([[0.5, 0.5, 0.0], [0.2, 0.3, 0.5]])
    out = fuse_posteriors(e, h)
    assert out.shape == (2, 3)
    assert out[0] == pytest.approx([1.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="disjoint"):
        fuse_posteriors([1.0, 0.0], [0.0, 1.0])


# --------------------------------------------------------------------------- invariants

coords = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)


@st.composite
def scenes(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    k = draw(st.integers(1, 5))
    n = draw(st.integers(1, 30))
    targets = draw(arrays(np.float64, (k, 3), elements=coords))
    path = draw(arrays(np.float64, (n, 3), elements=coords))
    prior = draw(
        st.none() | arrays(np.float64, (k,), elements=st.floats(0.01, 1.0, allow_nan=False))
    )
    return targets, path, path, prior


def assert_distribution(p: np.ndarray, k: int) -> None:
    assert p.shape == (k,)
    assert np.all(np.isfinite(p))
    assert np.all(p >= 0)
    assert p.sum() == pytest.approx(1.0)


@settings(max_examples=60, deadline=None)
@given(scenes(), st.floats(0.0, 1e4))
def test_hand_posterior_is_a_distribution(scene: tuple, beta: float) -> None:
    targets, path, _, prior = scene
    assert_distribution(hand_posterior(path, targets, prior, beta), len(targets))


@settings(max_examples=60, deadline=None)
@given(scenes(), st.integers(1, 6), st.booleans())
def test_gaze_posterior_is_a_distribution(scene: tuple, window: int, with_pupil: bool) -> None:
    targets, _, gaze, prior = scene
    pupil = np.linspace(3.0, 4.0, len(gaze)) ** 2 if with_pupil else None
    p = gaze_posterior(gaze, targets, DT, prior, pupil, GazeModel(window=window))
    assert_distribution(p, len(targets))
    f = gaze_features(gaze, targets, DT, window, pupil=pupil)
    assert np.all(f.dwell >= 0) and np.all(f.speed >= 0) and np.all(f.concentration >= 0)


@settings(max_examples=60, deadline=None)
@given(
    arrays(np.float64, (2, 4), elements=st.floats(0.0, 1.0, allow_nan=False)).filter(
        lambda a: bool(np.all((a[0] * a[1]).sum() > 1e-300))
    )
)
def test_fused_posterior_is_a_distribution(pair: np.ndarray) -> None:
    p = fuse_posteriors(pair[0], pair[1])
    assert_distribution(p, 4)
    assert nominal_target(pair[0], pair[1]) == int(np.argmax(pair[0] * pair[1]))


# --------------------------------------------------------------------------- tracker


def synthetic_approach(
    seed: int, true_id: int, distractor_id: int | None
) -> tuple[np.ndarray, np.ndarray]:
    """A curved 8 s approach to true_id and gaze with early distractor glances."""
    rng = np.random.default_rng(seed)
    goal = TARGETS[true_id]
    s = np.linspace(0.0, 1.0, 160)[:, None]
    bow = np.array([0.05, 0.0, 0.0]) * np.sin(np.pi * s)  # a 5 cm sideways bow
    traj = START + s * (goal - START) + bow
    gaze = synthesize_gaze(rng, TARGETS, true_id, len(traj), DT, distractor_id)
    return traj, gaze


@pytest.mark.parametrize(("true_id", "distractor_id"), [(0, 2), (1, 0), (2, 1)])
def test_tracker_converges_to_the_true_target(true_id: int, distractor_id: int) -> None:
    traj, gaze = synthetic_approach(10 + true_id, true_id, distractor_id)
    tracker = IntentTracker(TARGETS, DT)
    ids = [tracker.update(c, g) for c, g in zip(traj, gaze, strict=True)]
    assert ids[-1] == true_id
    assert all(i == true_id for i in ids[-40:])  # settled for the last 2 s
    assert tracker.p_fused[true_id] > 0.99
    assert tracker.steps == len(traj)


def test_tracker_matches_the_batch_functions() -> None:
    traj, gaze = synthetic_approach(5, 1, 2)
    pupil = 3.0 + 0.3 * np.random.default_rng(6).random(len(traj))
    prior = np.array([0.2, 0.3, 0.5])
    tracker = IntentTracker(TARGETS, DT, prior=prior)
    for i in range(len(traj)):
        tracker.update(traj[i], gaze[i], pupil[i])
        if i in (0, 1, 2, 7, 50, len(traj) - 1):
            n = i + 1
            pe = gaze_posterior(gaze[:n], TARGETS, DT, prior, pupil[:n])
            ph = hand_posterior(traj[:n], TARGETS, prior)
            assert tracker.p_eye == pytest.approx(pe, rel=1e-7, abs=1e-12)
            assert tracker.p_hand == pytest.approx(ph, rel=1e-9, abs=1e-15)
            assert tracker.p_fused == pytest.approx(fuse_posteriors(pe, ph, prior), abs=1e-9)
            f = gaze_features(gaze[:n], TARGETS, DT, 3, pupil=pupil[:n])
            assert tracker.features.dwell == pytest.approx(f.dwell, rel=1e-9, abs=1e-15)
            assert tracker.features.pupil == pytest.approx(f.pupil, rel=1e-6, abs=1e-9)


def test_tracker_starts_at_the_prior_and_tolerates_lost_gaze() -> None:
    prior = np.array([0.6, 0.2, 0.2])
    tracker = IntentTracker(TARGETS, DT, prior=prior)
    assert tracker.p_eye == pytest.approx(prior)
    assert tracker.p_hand == pytest.approx(prior)
    assert tracker.update(START, None) == 0
    for c in straight(START, TARGETS[2], 40)[1:]:
        tracker.update(c, None)
    assert tracker.p_eye == pytest.approx(prior)  # no gaze: no eye evidence
    assert tracker.nominal == 2


# --------------------------------------------------------------------------- determinism


def test_synthesis_and_demo_are_deterministic_per_seed() -> None:
    a = synthesize_gaze(np.random.default_rng(7), TARGETS, 1, 80, DT, 0)
    b = synthesize_gaze(np.random.default_rng(7), TARGETS, 1, 80, DT, 0)
    c = synthesize_gaze(np.random.default_rng(8), TARGETS, 1, 80, DT, 0)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    d1, d2 = fusion_demo(np.random.default_rng(1)), fusion_demo(np.random.default_rng(1))
    for name in ("gaze", "trajectory", "p_eye", "p_hand", "p_fused", "argmax_fused"):
        assert np.array_equal(getattr(d1, name), getattr(d2, name))


def test_synthesized_gaze_glances_at_the_distractor_first() -> None:
    gaze = synthesize_gaze(np.random.default_rng(2), TARGETS, 2, 100, DT, 0, wander_prob=0.0)
    dist = np.linalg.norm(gaze[:, None, :] - TARGETS[None, :, :], axis=2)
    nearest = np.argmin(dist, axis=1)
    assert np.all(nearest[:20] == 0)  # the first 1 s
    assert np.mean(nearest[40:] == 2) > 0.95


# --------------------------------------------------------------------------- Fig. 1


def test_settle_index() -> None:
    assert settle_index([0, 2, 1, 1], 1) == 2
    assert settle_index([1, 1], 1) == 0
    assert settle_index([1, 0], 1) is None


def longest_run(mask: np.ndarray) -> int:
    """Length of the longest run of True."""
    best = run = 0
    for m in mask:
        run = run + 1 if m else 0
        best = max(best, run)
    return best


@pytest.mark.parametrize("seed", range(8))
def test_fusion_demo_shows_the_complementary_advantage(seed: int) -> None:
    d = fusion_demo(np.random.default_rng(seed))
    n = len(d.t)
    for p in (d.p_eye, d.p_hand, d.p_fused):
        assert p.shape == (n, 3)
        assert p.sum(axis=1) == pytest.approx(np.ones(n))
    # Recompute every claim from the posteriors, not from the stored labels.
    eye, hand, fused = (np.argmax(p, axis=1) for p in (d.p_eye, d.p_hand, d.p_fused))
    assert np.array_equal(eye, d.argmax_eye) and np.array_equal(fused, d.argmax_fused)
    half_second = int(round(0.5 / d.dt))
    # Eye alone is confidently wrong (T_e) for a while; so is the hand (T_h).
    eye_wrong = (eye == d.eye_decoy_id) & (d.p_eye[:, d.eye_decoy_id] > 0.5)
    hand_wrong = (hand == d.hand_decoy_id) & (d.p_hand[:, d.hand_decoy_id] > 0.5)
    assert longest_run(eye_wrong) >= half_second
    assert longest_run(hand_wrong) >= half_second
    # Each ends right, and the fusion settles on the true target before either.
    s_eye, s_hand, s_fused = (settle_index(a, d.true_id) for a in (eye, hand, fused))
    assert s_eye is not None and s_hand is not None and s_fused is not None
    assert (s_eye, s_hand, s_fused) == (d.eye_settle, d.hand_settle, d.fused_settle)
    assert s_fused < s_eye and s_fused < s_hand
    # The hand path starts at S, passes by T_h (within 4 cm) and ends at the true target.
    assert np.linalg.norm(d.trajectory[0]) < 1e-12
    assert np.min(np.linalg.norm(d.trajectory - d.targets[d.hand_decoy_id], axis=1)) < 0.04
    assert np.linalg.norm(d.trajectory[-1] - d.targets[d.true_id]) < 1e-9


# --------------------------------------------------------------------------- validation


def test_bad_inputs_are_rejected() -> None:
    with pytest.raises(ValueError, match="targets"):
        hand_posterior(np.zeros((3, 3)), np.zeros((0, 3)))
    with pytest.raises(ValueError, match="coordinates"):
        hand_posterior(np.zeros((3, 2)), TARGETS)
    with pytest.raises(ValueError, match="prior"):
        gaze_posterior(np.zeros((3, 3)), TARGETS, DT, prior=[1.0, -1.0, 1.0])
    with pytest.raises(ValueError, match="dt"):
        gaze_posterior(np.zeros((3, 3)), TARGETS, 0.0)
    with pytest.raises(ValueError, match="pupil"):
        gaze_posterior(np.zeros((3, 3)), TARGETS, DT, pupil=np.ones(2))
    with pytest.raises(ValueError, match="window"):
        GazeModel(window=0)
    with pytest.raises(ValueError, match="memory_s"):
        GazeModel(memory_s=0.0)
    with pytest.raises(ValueError, match="true_id"):
        synthesize_gaze(np.random.default_rng(0), TARGETS, 3, 10, DT)
    with pytest.raises(ValueError, match="finite"):
        hand_posterior(np.array([[0.0, np.nan, 0.0]]), TARGETS)
