"""An example arbitration policy for `sbc evaluate` (docs/evaluate.md).

alpha is a logistic function of the distance d to the robot's target: near
1 close to the target, falling through 0.5 at d0, scaled by the intent
confidence's reach D (0 beyond it); `k` sets how sharp the fall is. It
ignores the uncertainty estimates on purpose, to show what a policy that
does not arbitrate by confidence scores like.

    PYTHONPATH=docs/examples sbc evaluate sigmoid_policy:sigmoid --quick --out runs/eval
    PYTHONPATH=docs/examples sbc evaluate 'sigmoid_policy:sigmoid?k=8&d0=0.05' --quick \\
        --out runs/eval-k8
"""

import numpy as np


def sigmoid(d, estimates, model, k=4.0, d0=0.1):
    """alpha = 1 / (1 + exp(k (d - d0) / d0)) for d <= D, else 0."""
    d = np.asarray(d, dtype=float)
    alpha = 1.0 / (1.0 + np.exp(k * (d - d0) / d0))
    return np.where(d <= model.D, alpha, 0.0)


def bell_again(d, estimates, model):
    """The bell-shaped policy under another name: bell evaluated against itself."""
    from sbc_cli.model.policies import bell

    return bell(d, estimates, model)


def robot_always(d, estimates, model):
    """A deliberately bad policy: the robot takes full control inside D."""
    d = np.asarray(d, dtype=float)
    return np.where(d <= model.D, 1.0, 0.0)
