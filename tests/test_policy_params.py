"""Policies with parameters: ``module:function?key=value&...`` (docs/policies.md)."""

from __future__ import annotations

import sys
import textwrap

import numpy as np
import pytest
from click.testing import CliRunner

from sbc_cli.cli import main
from sbc_cli.config import Config
from sbc_cli.errors import PolicyError
from sbc_cli.model.policies import (
    Estimates,
    canonical_policy_name,
    evaluate_policy,
    resolve_policy,
    split_policy_spec,
    takes_array_estimates,
)

POLICY_MODULE = textwrap.dedent('''
    import numpy as np

    def sigmoid(d, est, model, k=4.0, d0=0.1, flip=False, label="s"):
        """alpha = 1 / (1 + exp(k (d - d0) / d0)) inside D."""
        d = np.asarray(d, dtype=float)
        a = 1.0 / (1.0 + np.exp(k * (d - d0) / d0))
        a = 1.0 - a if flip else a
        return np.where(d <= model.D, a, 0.0)

    def loose(d, est, model, **kw):
        return np.full(np.shape(d), float(kw.get("level", 0.5)))
    ''')


@pytest.fixture
def user_module(tmp_path, monkeypatch):
    (tmp_path / "paramlab.py").write_text(POLICY_MODULE)
    monkeypatch.syspath_prepend(str(tmp_path))
    yield "paramlab"
    sys.modules.pop("paramlab", None)


def test_split_and_reject_malformed_queries():
    assert split_policy_spec("m:f?k=4&d0=0.1") == ("m:f", {"k": "4", "d0": "0.1"})
    assert split_policy_spec("bell") == ("bell", {})
    for bad in ("m:f?", "?k=1", "m:f?k", "m:f?k=", "m:f?1k=2", "m:f?k=1&k=2", "m:f?k=1&"):
        with pytest.raises(PolicyError):
            split_policy_spec(bad)


def test_parameters_are_bound_converted_and_checked(user_module):
    model = Config().model
    d = np.array([0.05, 0.1, 0.15])
    est = Estimates(0.05, 0.02)
    p = resolve_policy(f"{user_module}:sigmoid?k=8&d0=0.1")
    got = evaluate_policy(p, d, est, model)
    assert np.allclose(got, 1 / (1 + np.exp(8 * (d - 0.1) / 0.1)))
    assert not np.allclose(got, evaluate_policy(resolve_policy(f"{user_module}:sigmoid"), d,
                                                est, model))
    # converted to the default's type: an int for a float default, a bool word, text
    assert p.params == {"k": 8.0, "d0": 0.1} and isinstance(p.params["k"], float)
    flipped = resolve_policy(f"{user_module}:sigmoid?flip=true&label=x")
    assert flipped.params == {"flip": True, "label": "x"}
    # the same name gives the same callable (a stable group for the engine)
    assert resolve_policy(f"{user_module}:sigmoid?k=8&d0=0.1") is p
    # **kwargs take anything, typed from the text
    assert resolve_policy(f"{user_module}:loose?level=0.25").params == {"level": 0.25}


def test_bad_parameters_are_usage_errors_naming_the_policy(user_module):
    with pytest.raises(PolicyError, match="accepts k, d0, flip, label"):
        resolve_policy(f"{user_module}:sigmoid?kk=1")
    with pytest.raises(PolicyError, match="flip='yes'"):
        resolve_policy(f"{user_module}:sigmoid?flip=yes")
    with pytest.raises(PolicyError, match="k='four'"):
        resolve_policy(f"{user_module}:sigmoid?k=four")
    with pytest.raises(PolicyError, match="not finite"):
        resolve_policy(f"{user_module}:sigmoid?k=nan")
    with pytest.raises(PolicyError, match="no parameters"):
        resolve_policy("bell?k=1")


def test_canonical_name_makes_two_spellings_one_policy(user_module):
    a = canonical_policy_name(f"{user_module}:sigmoid?k=8&d0=0.1")
    b = canonical_policy_name(f"{user_module}:sigmoid?d0=0.10&k=8.0")
    assert a == b == f"{user_module}:sigmoid?d0=0.1&k=8.0"
    assert canonical_policy_name("bell") == "bell"
    assert not takes_array_estimates(resolve_policy(f"{user_module}:sigmoid?k=2"))


def test_two_settings_of_one_policy_run_side_by_side(user_module, tmp_path):
    out = tmp_path / "run"
    args = ["simulate", "--out", str(out), "--sets", "1", "--intent-levels", "0",
            "--autonomy-levels", "1", "--policy", "bell",
            "--policy", f"{user_module}:sigmoid?k=2", "--policy", f"{user_module}:sigmoid?k=8"]
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 0, res.output
    logs = sorted(p.name for p in (out / "logs").rglob("*.mcap"))
    assert len(logs) == 3
    assert any("k_2" in n for n in logs) and any("k_8" in n for n in logs)
    res = CliRunner().invoke(main, ["metrics", str(out), "--out", str(tmp_path / "m.csv")])
    assert res.exit_code == 0, res.output
    import pandas as pd

    df = pd.read_csv(tmp_path / "m.csv")
    assert set(df["policy"]) == {"bell", f"{user_module}:sigmoid?k=2",
                                 f"{user_module}:sigmoid?k=8"}
    # the same spelling twice, or two spellings of one setting, is refused (exit 2)
    dup = ["simulate", "--out", str(tmp_path / "dup"), "--sets", "1", "--intent-levels", "0",
           "--autonomy-levels", "0", "--policy", f"{user_module}:sigmoid?k=2",
           "--policy", f"{user_module}:sigmoid?k=2.0"]
    res = CliRunner().invoke(main, dup)
    assert res.exit_code == 2 and "listed twice" in res.output


def test_policies_from_a_toml_table(user_module, tmp_path):
    from sbc_cli.model.policies import policies_from_toml

    f = tmp_path / "p.toml"
    f.write_text(f'[[policy]]\nfunction = "{user_module}:sigmoid"\nk = 8\nd0 = 0.05\n\n'
                 f'[[policy]]\nfunction = "{user_module}:sigmoid"\nflip = true\n')
    names = policies_from_toml(f)
    assert names == [f"{user_module}:sigmoid?d0=0.05&k=8.0", f"{user_module}:sigmoid?flip=true"]
    assert resolve_policy(names[0]).params == {"k": 8.0, "d0": 0.05}
    for bad in ('[[policy]]\nk = 1\n', f'[[policy]]\nfunction = "{user_module}:sigmoid?k=1"\n',
                f'[[policy]]\nfunction = "{user_module}:sigmoid"\nkk = 1\n',
                f'[[policy]]\nfunction = "{user_module}:sigmoid"\nk = [1, 2]\n',
                'policy = 3\n', 'not toml = = ='):
        f.write_text(bad)
        with pytest.raises(PolicyError):
            policies_from_toml(f)
    with pytest.raises(PolicyError, match="cannot read"):
        policies_from_toml(tmp_path / "missing.toml")
