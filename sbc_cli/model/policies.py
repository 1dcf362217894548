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

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from importlib.metadata import entry_points

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sbc_cli.config import ModelConfig
from sbc_cli.errors import PolicyError, PolicyFailedError
from sbc_cli.model.arbitration import conf_au, conf_in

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

REFERENCE_POLICY = "bell"
"""The policy every other one is compared against."""

POLICY_COLORS = {"positive": "#2ca02c", "negative": "#1f77b4", "bell": "#d62728"}
"""The paper's colours: positive green, negative blue, bell-shaped red."""

POLICY_LABELS = {"positive": "positive", "negative": "negative", "bell": "bell-shaped"}


def resolve_policy(name: str) -> Policy:
    """Find a policy by built-in name, entry-point name, or ``module:function``."""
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
