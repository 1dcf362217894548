"""Arbitration policies as plug-ins: the built-in three and user policies.

A policy is any callable ``policy(d, estimates, model) -> alpha`` where ``d``
is an array of distances to the nominal target (m), ``estimates`` the
`Estimates` the robot holds, and ``model`` the `ModelConfig`; it returns
alpha in [0, 1] with the shape of ``d``. Users add one without editing the
package, either as ``module:function`` on the command line or through the
``sbc.policies`` entry-point group. This module resolves names; it must not
know about the scene, the logs or the sweep.
"""

from __future__ import annotations

import functools
import importlib
import inspect
from collections.abc import Callable
from dataclasses import dataclass
from importlib.metadata import entry_points
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sbc_cli.config import ModelConfig
from sbc_cli.errors import PolicyError, PolicyFailedError
from sbc_cli.model.arbitration import conf_au, conf_in
from sbc_cli.model.names import REFERENCE_POLICY

__all__ = [
    "Estimates",
    "Policy",
    "BUILTIN_POLICIES",
    "POLICY_COLORS",
    "POLICY_LABELS",
    "REFERENCE_POLICY",
    "positive",
    "negative",
    "bell",
    "resolve_policy",
    "split_policy_spec",
    "policy_spec",
    "canonical_policy_name",
    "policies_from_toml",
    "BoundPolicy",
    "evaluate_policy",
    "takes_array_estimates",
    "ARRAY_ESTIMATES",
]


@dataclass(frozen=True)
class Estimates:
    """The robot's uncertainty estimates (docs/model.md §2), standard deviations in metres."""

    sigma_n: float
    sigma_a: float


Policy = Callable[[NDArray[np.float64], Estimates, ModelConfig], ArrayLike]


def positive(d: NDArray[np.float64], est: Estimates, model: ModelConfig) -> NDArray[np.float64]:
    """Positive policy (docs/model.md §1): alpha = conf_in(d)."""
    return conf_in(d, est.sigma_n, model.D, model.E)


def negative(d: NDArray[np.float64], est: Estimates, model: ModelConfig) -> NDArray[np.float64]:
    """Negative policy (docs/model.md §1): alpha = conf_au(d)."""
    return conf_au(d, est.sigma_a, model.D, model.gamma)


def bell(d: NDArray[np.float64], est: Estimates, model: ModelConfig) -> NDArray[np.float64]:
    """Bell-shaped policy, paper eq. FSA1: alpha = conf_in(d) * conf_au(d)."""
    return positive(d, est, model) * negative(d, est, model)


BUILTIN_POLICIES: dict[str, Policy] = {"positive": positive, "negative": negative, "bell": bell}
"""The paper's three policies, in the paper's order."""

ARRAY_ESTIMATES = "array_estimates"
"""A policy with this attribute set true accepts `Estimates` whose sigma_n and sigma_a are
arrays shaped like d (one value per row), so one call serves approaches with different
estimates (docs/policies.md)."""

for _policy in BUILTIN_POLICIES.values():
    setattr(_policy, ARRAY_ESTIMATES, True)


def takes_array_estimates(policy: Policy) -> bool:
    """Whether `policy` declared that it accepts per-row estimates."""
    return bool(getattr(policy, ARRAY_ESTIMATES, False))

POLICY_COLORS = {"positive": "#2ca02c", "negative": "#1f77b4", "bell": "#d62728"}
"""The paper's colours: positive green, negative blue, bell-shaped red."""

POLICY_LABELS = {"positive": "positive", "negative": "negative", "bell": "bell-shaped"}


def resolve_policy(name: str) -> Policy:
    """Find a policy by built-in name, entry-point name, or ``module:function``.

    A name may carry keyword arguments for the function as a query,
    ``module:function?k=4&d0=0.1`` (docs/policies.md): they are checked
    against the function's signature and bound, and the same name always
    gives the same (cached) callable, so every worker resolves it alike.
    """
    base, params = split_policy_spec(name)
    if not params:
        return _resolve_base(name)
    return _bound(name, base, tuple(sorted(params.items())))


def split_policy_spec(name: str) -> tuple[str, dict[str, str]]:
    """``"mod:f?k=4&d0=0.1"`` -> ``("mod:f", {"k": "4", "d0": "0.1"})``; raises PolicyError."""
    base, sep, query = name.partition("?")
    if not sep:
        return name, {}
    if not base or not query:
        raise PolicyError(f"policy {name!r}: expected NAME?key=value&key=value")
    params: dict[str, str] = {}
    for item in query.split("&"):
        key, eq, value = item.partition("=")
        if not eq or not key.isidentifier() or not value:
            raise PolicyError(f"policy {name!r}: parameter {item!r} is not key=value "
                              "(key a Python identifier, value not empty)")
        if key in params:
            raise PolicyError(f"policy {name!r}: parameter {key!r} given twice")
        params[key] = value
    return base, params


def policy_spec(base: str, params: dict[str, object]) -> str:
    """The canonical name of a policy with parameters (sorted keys, Python literals)."""
    if not params:
        return base
    return base + "?" + "&".join(f"{k}={_literal(v)}" for k, v in sorted(params.items()))


def _literal(v: object) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    return repr(v) if isinstance(v, float) else str(v)


def policies_from_toml(path: str | Path) -> list[str]:
    """The policy names of a TOML file's `[[policy]]` tables (docs/policies.md).

    Each table has `function` (a name as on the command line, without a
    query) and its parameters as keys; the result is the canonical name with
    the parameters as a query, checked like any other name.

    Raises:
        PolicyError: the file is unreadable, not TOML, or a table is malformed.
    """
    from sbc_cli.config import tomllib

    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except OSError as e:
        raise PolicyError(f"{p}: cannot read ({e.strerror or e})") from None
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
        raise PolicyError(f"{p}: not a TOML file ({e})") from None
    tables = data.get("policy")
    if not isinstance(tables, list) or not tables or set(data) - {"policy"}:
        raise PolicyError(f"{p}: expected one or more [[policy]] tables and nothing else")
    names = []
    for k, table in enumerate(tables, start=1):
        func = table.get("function") if isinstance(table, dict) else None
        if not isinstance(func, str) or not func or "?" in func:
            raise PolicyError(f"{p}: [[policy]] {k} needs function = \"module:function\" "
                              "(no query; give the parameters as keys)")
        params = {key: v for key, v in table.items() if key != "function"}
        bad = [key for key, v in params.items() if not isinstance(v, (bool, int, float, str))]
        if bad:
            raise PolicyError(f"{p}: [[policy]] {k}: {', '.join(bad)} must be a number, a "
                              "boolean or a string")
        name = policy_spec(func, params)
        resolve_policy(name)
        names.append(canonical_policy_name(name))
    return names


def canonical_policy_name(name: str) -> str:
    """The name with its parameters converted and sorted, so two spellings compare equal."""
    policy = resolve_policy(name)
    if isinstance(policy, BoundPolicy):
        return policy_spec(split_policy_spec(name)[0], policy.params)
    return name


class BoundPolicy:
    """A policy function with keyword arguments bound by its name's query."""

    def __init__(self, name: str, func: Policy, params: dict[str, object]):
        self.name, self.func, self.params = name, func, params
        if takes_array_estimates(func):
            setattr(self, ARRAY_ESTIMATES, True)

    def __call__(self, d: NDArray[np.float64], est: Estimates, model: ModelConfig) -> ArrayLike:
        return self.func(d, est, model, **self.params)  # type: ignore[call-arg]


@functools.lru_cache(maxsize=256)
def _bound(name: str, base: str, items: tuple[tuple[str, str], ...]) -> Policy:
    func = _resolve_base(base)
    try:
        sig = inspect.signature(func)
    except (TypeError, ValueError):
        raise PolicyError(f"policy {name!r}: its signature cannot be read, so it takes no "
                          "parameters") from None
    params = {k: _convert(name, k, v, sig) for k, v in items}
    try:
        sig.bind(None, None, None, **params)
    except TypeError as e:
        accepted = [p for p in list(sig.parameters)[3:]]
        raise PolicyError(f"policy {name!r}: {e} (it accepts "
                          f"{', '.join(accepted) or 'no parameters'})") from None
    return BoundPolicy(name, func, params)


def _convert(name: str, key: str, text: str, sig: inspect.Signature) -> object:
    """The value of one parameter: of its default's type, else int, float, bool or text."""
    p = sig.parameters.get(key)
    default = None if p is None or p.default is inspect.Parameter.empty else p.default
    words = {"true": True, "false": False}
    try:
        if isinstance(default, bool):
            if text.lower() not in words:
                raise ValueError("expected true or false")
            return words[text.lower()]
        if isinstance(default, int):
            return int(text)
        if isinstance(default, float):
            value = float(text)
            if not np.isfinite(value):
                raise ValueError("not finite")
            return value
        if isinstance(default, str):
            return text
    except ValueError as e:
        raise PolicyError(f"policy {name!r}: parameter {key}={text!r}: {e}") from None
    if text.lower() in words:
        return words[text.lower()]
    for kind in (int, float):
        try:
            value = kind(text)
        except ValueError:
            continue
        if kind is float and not np.isfinite(value):
            raise PolicyError(f"policy {name!r}: parameter {key}={text!r} is not finite")
        return value
    return text


def _resolve_base(name: str) -> Policy:
    if name in BUILTIN_POLICIES:
        return BUILTIN_POLICIES[name]
    for ep in entry_points(group="sbc.policies"):
        if ep.name == name:
            try:
                obj = ep.load()
            except Exception as e:  # a broken plug-in must not crash the CLI
                raise PolicyError(f"policy {name!r}: entry point failed to load: {e}") from None
            return _checked(name, obj)
    if ":" in name:
        module_name, _, attr = name.partition(":")
        try:
            module = importlib.import_module(module_name)
        except Exception as e:
            raise PolicyError(f"policy {name!r}: cannot import {module_name!r}: {e}") from None
        obj = module
        for part in attr.split("."):
            if not hasattr(obj, part):
                raise PolicyError(f"policy {name!r}: {module_name!r} has no attribute {attr!r}")
            obj = getattr(obj, part)
        return _checked(name, obj)
    known = ", ".join(BUILTIN_POLICIES)
    raise PolicyError(
        f"unknown policy {name!r}: use one of {known}, an 'sbc.policies' entry point, "
        "or module:function"
    )


def _checked(name: str, obj: object) -> Policy:
    if not callable(obj):
        raise PolicyError(f"policy {name!r} is not callable")
    return obj  # type: ignore[return-value]


def evaluate_policy(policy: Policy, d: ArrayLike, est: Estimates, model: ModelConfig,
                    name: str = "policy") -> NDArray[np.float64]:
    """Call a policy and check its answer: finite, in [0, 1], shaped like d."""
    dd = np.asarray(d, dtype=float)
    try:
        alpha = np.asarray(policy(dd, est, model), dtype=float)
    except Exception as e:  # a user's policy failing is its failure, named, not sbc's bug
        raise PolicyFailedError(f"policy {name!r} raised {type(e).__name__}: {e}") from e
    if alpha.shape != dd.shape:
        try:
            alpha = np.broadcast_to(alpha, dd.shape).astype(float)
        except ValueError:
            raise PolicyFailedError(f"policy {name!r} returned alpha of shape {alpha.shape} for d "
                               f"of shape {dd.shape}") from None
    bad = ~(np.isfinite(alpha) & (alpha >= 0) & (alpha <= 1))
    if np.any(bad):
        i = np.flatnonzero(bad)[0]
        raise PolicyFailedError(f"policy {name!r} returned alpha = {alpha.flat[i]} at "
                           f"d = {dd.flat[i]:.4g} m, outside [0, 1] or not finite")
    return alpha
