"""The arbitration model (docs/model.md §1) and uncertainty functions (docs/model.md §2)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.special import erfinv

from sbc_cli.config import Config, ModelConfig, config_from_dict, load_config
from sbc_cli.errors import ConfigError, PolicyError
from sbc_cli.model.arbitration import blend, conf_au, conf_in, intent_regulation
from sbc_cli.model.policies import (
    BUILTIN_POLICIES,
    Estimates,
    bell,
    evaluate_policy,
    negative,
    positive,
    resolve_policy,
)
from sbc_cli.model.uncertainty import (
    convolve_autonomy,
    encounter_probability,
    fuse_modalities,
    isotropic,
)

D, E, G = 0.2, 0.05, 0.45


def test_conf_in_hand_values():
    # sigma_n = 0.1: a = 1 - 0.01/0.05 = 0.8; d = 0.1: erf(0.5 / 0.8) = erf(0.625)
    assert intent_regulation(0.1, D, E) == pytest.approx(0.8)
    assert conf_in(0.1, 0.1, D, E) == pytest.approx(math.erf(0.625))
    assert conf_in(0.0, 0.1, D, E) == pytest.approx(math.erf(1.25))
    assert conf_in(D, 0.1, D, E) == pytest.approx(0.0)
    assert conf_in(D + 1e-9, 0.1, D, E) == 0.0
    assert conf_in(0.5, 0.1, D, E) == 0.0


def test_conf_in_smaller_sigma_rises_faster():
    d = np.linspace(0.01, 0.19, 19)
    low, high = conf_in(d, 0.02, D, E), conf_in(d, 0.15, D, E)
    assert np.all(low > high)
    assert np.all(np.diff(low) < 0)  # grows as the robot nears the target


def test_conf_in_rejects_nonpositive_a():
    with pytest.raises(ValueError):
        conf_in(0.1, 0.0, D, 0.04)  # (0 - 0.2)^2 = 0.04 = E


def test_conf_au_hand_values():
    k = float(erfinv(G))
    assert conf_au(0.02, 0.02, D, G) == pytest.approx(G)  # the stated property
    assert conf_au(0.04, 0.02, D, G) == pytest.approx(math.erf(2 * k))
    assert conf_au(0.0, 0.02, D, G) == 0.0
    assert conf_au(D + 0.01, 0.02, D, G) == 0.0
    d = np.linspace(0.001, 0.019, 10)
    assert np.all(conf_au(d, 0.02, D, G) < G)  # below Gamma within sigma_a


def test_conf_au_limits():
    d = np.array([0.0, 0.001, 0.1, D])
    assert conf_au(d, 0.0, D, G).tolist() == [0.0, 1.0, 1.0, 1.0]  # perfect robot
    assert np.allclose(conf_au(d, 1e-9, D, G)[1:], 1.0)
    assert np.allclose(conf_au(d, 1e9, D, G), 0.0, atol=1e-9)  # sigma_a -> inf


def test_policies_are_the_factors_of_the_bell():
    est, model = Estimates(0.05, 0.04), ModelConfig()
    d = np.linspace(0, 0.3, 31)
    assert np.allclose(positive(d, est, model), conf_in(d, 0.05, D, E))
    assert np.allclose(negative(d, est, model), conf_au(d, 0.04, D, G))
    assert np.allclose(bell(d, est, model), conf_in(d, 0.05, D, E) * conf_au(d, 0.04, D, G))
    # no autonomy uncertainty: the positive and bell-shaped policies coincide for d > 0
    est0 = Estimates(0.05, 0.0)
    assert np.allclose(positive(d[1:], est0, model), bell(d[1:], est0, model))
    # the bell is zero at the target and outside D, positive in between
    b = bell(d, est, model)
    assert b[0] == 0 and b[-1] == 0 and np.all(b[1:20] > 0)


def test_blend():
    x, y = np.array([1.0, 0, 0]), np.array([0, 2.0, 0])
    assert np.allclose(blend(x, y, 0.25), [0.75, 0.5, 0])
    xs, ys = np.tile(x, (3, 1)), np.tile(y, (3, 1))
    assert np.allclose(blend(xs, ys, np.array([0, 0.5, 1]))[:, 1], [0, 1, 2])


@given(st.floats(0, 0.5), st.floats(0, 0.19), st.floats(0, 0.2))
def test_alpha_in_unit_interval(d, sigma_n, sigma_a):
    est = Estimates(sigma_n, sigma_a)
    for policy in BUILTIN_POLICIES.values():
        a = float(policy(np.asarray(d), est, ModelConfig()))
        assert 0.0 <= a <= 1.0


def test_resolve_policy_builtin_and_module_function():
    assert resolve_policy("bell") is bell
    assert resolve_policy("sbc_cli.model.policies:negative") is negative
    with pytest.raises(PolicyError):
        resolve_policy("nope")
    with pytest.raises(PolicyError):
        resolve_policy("no_such_module_xyz:f")
    with pytest.raises(PolicyError):
        resolve_policy("sbc_cli.model.policies:missing")


def test_evaluate_policy_checks_range():
    def bad(d, est, model):
        return np.full_like(d, 1.5)

    with pytest.raises(PolicyError):
        evaluate_policy(bad, np.array([0.1]), Estimates(0, 0), ModelConfig())


def test_fusion_and_convolution():
    # CIIU4: 0.03^2 * 0.04^2 / (0.03^2 + 0.04^2) = 0.024^2
    assert fuse_modalities(0.03, 0.04) == pytest.approx(0.024)
    assert fuse_modalities(0.0, 0.04) == 0.0  # a perfect modality dominates
    assert convolve_autonomy(0.03, 0.04) == pytest.approx(0.05)  # CAU8
    assert isotropic([0.01, 0.02, 0.02]) == pytest.approx(math.sqrt(0.0009 / 3))


def test_encounter_probability_against_monte_carlo():
    rng = np.random.default_rng(7)
    sigma = 0.03
    radii = np.linalg.norm(rng.normal(0, sigma, size=(400_000, 3)), axis=1)
    for R in (0.0, 0.01, 0.03, 0.05, 0.08):
        mc = float(np.mean(radii > R))
        assert encounter_probability(R, sigma) == pytest.approx(mc, abs=3e-3)
    r = np.linspace(0, 0.2, 50)
    p = encounter_probability(r, sigma)
    assert p[0] == pytest.approx(1.0) and np.all(np.diff(p) <= 1e-12)


def test_config_rejects_bad_values(tmp_path):
    with pytest.raises(ConfigError, match="unknown key"):
        config_from_dict({"model": {"Dx": 1}})
    with pytest.raises(ConfigError, match="gamma"):
        config_from_dict({"model": {"gamma": 1.5}})
    p = tmp_path / "c.toml"
    p.write_text("[model]\nD = 'wide'\n")
    with pytest.raises(ConfigError, match="c.toml"):
        load_config(p)
    with pytest.raises(ConfigError, match="no such config"):
        load_config(tmp_path / "missing.toml")


def test_config_rejects_E_below_bound():
    cfg = config_from_dict({"model": {"E": 0.01}})
    cfg.check_sigma_n(0.15)  # (0.15 - 0.2)^2 = 0.0025 < 0.01
    with pytest.raises(ConfigError, match="must exceed"):
        cfg.check_sigma_n(0.0)  # 0.04 >= 0.01


def test_config_roundtrip_and_digest():
    cfg = Config()
    again = config_from_dict(cfg.to_dict())
    assert again == cfg and again.digest() == cfg.digest()
    other = config_from_dict({"trial": {"success_radius": 0.02}})
    assert other.digest() != cfg.digest()


def test_resolve_policy_from_entry_point(monkeypatch):
    from importlib.metadata import EntryPoint

    import sbc_cli.model.policies as policies

    eps = [EntryPoint("neg2", "sbc_cli.model.policies:negative", "sbc.policies"),
           EntryPoint("broken", "no_such_module_xyz:f", "sbc.policies")]
    monkeypatch.setattr(policies, "entry_points",
                        lambda group: [e for e in eps if e.group == group])
    assert resolve_policy("neg2") is negative
    with pytest.raises(PolicyError, match="entry point failed to load"):
        resolve_policy("broken")
