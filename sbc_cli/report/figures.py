"""The paper's figures, each computed from data or from the model (docs/model.md §6).

One function per figure, each returning a `matplotlib.figure.Figure`. The
figures are built on the object-oriented API (`Figure`, rendered by the Agg
canvas when saved), never through pyplot, so they need no display, keep no
global figure registry, and leave the caller's matplotlib backend alone.
Data figures take a per-approach metrics table (docs/metrics.md) and,
optionally, the `tests` table of `sbc_cli.stats.compare.compare` for the
significance markers; model figures take the `Config` (and the data objects
of `sbc_cli.model.intent.fusion_demo`, `sbc_cli.sim.illustration` or the
scene). Partial data is drawn as far as it goes, and an empty condition
cell says "no data". This module draws; it must not read files, run
statistics or decide what a caption says (`sbc_cli.report.render` does).
"""

from __future__ import annotations

import io
import math
import zlib
from collections.abc import Sequence
from typing import Any

import matplotlib
import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch
from matplotlib.transforms import blended_transform_factory
from numpy.typing import NDArray

from sbc_cli.config import Config
from sbc_cli.model.arbitration import conf_au, conf_in, intent_regulation
from sbc_cli.model.intent import FusionDemo
from sbc_cli.model.policies import (
    BUILTIN_POLICIES,
    POLICY_COLORS,
    POLICY_LABELS,
    REFERENCE_POLICY,
    Estimates,
)
from sbc_cli.sim.illustration import Illustration, IllustrationRun

__all__ = [
    "VECTOR_COLORS",
    "MARKER_STYLES",
    "ILLUSTRATION_DISTANCES",
    "policy_color",
    "draw_marker",
    "significance_handles",
    "policy_box",
    "policy_label",
    "policy_legend_text",
    "policy_order",
    "fig1_fusion",
    "fig2_conf_in",
    "fig3_conf_au",
    "fig4_alpha",
    "fig6_vectors",
    "fig6_step",
    "fig7a_scene",
    "fig8_completion",
    "fig9_helpfulness",
    "fig10_friendliness",
    "fig15_illustration",
    "figure_png",
    "alpha_profiles",
    "fig15a_trajectories",
    "difference_grid",
]

FloatArray = NDArray[np.float64]

VECTOR_COLORS = {"x": "#9467bd", "y": "#ff7f0e", "m": "#000000", "v_cT": "#7f7f7f"}
"""Colours of the direction vectors in Figs. 6 and 15b (none is a policy colour)."""

_VECTOR_LABELS = {"x": r"$x_t$ (human)", "y": r"$y_t$ (robot)", "m": r"$m_t$ (final)",
                  "v_cT": r"$v_{cT}$ (to true target)"}

MARKER_STYLES = {
    "dot": {"marker": "o", "filled": True, "label": "p < {0:g} (solid dot)"},
    "circle": {"marker": "o", "filled": False, "label": "p < {1:g} (circle)"},
    "cross": {"marker": "x", "filled": False, "label": "not significant (cross)"},
}
"""How each significance marker of `compare` is drawn (the paper's Figs. 8-10)."""

ILLUSTRATION_DISTANCES = ((None, "D", "start"), (0.110, "o", "110 mm"), (0.050, "s", "50 mm"))
"""Fig. 15b's sample points: distance to the target (None = start), marker, label."""

_EXTRA_COLORS = ("#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22", "#7f7f7f")
_MEASURE_LABELS = {"completion_time": "completion time (s)", "helpfulness": "helpfulness",
                   "friendliness": "friendliness"}
_NO_DATA_COLOR = "#9a9a9a"


# --------------------------------------------------------------------------- helpers


def policy_order(policies: Sequence[str]) -> list[str]:
    """The paper's three in the paper's order, then any other policy sorted by name."""
    present = list(dict.fromkeys(str(p) for p in policies))
    builtin = [p for p in BUILTIN_POLICIES if p in present]
    return builtin + sorted(p for p in present if p not in BUILTIN_POLICIES)


def policy_color(policy: str, others: Sequence[str] = ()) -> str:
    """Paper colour of a built-in policy; a stable fallback colour for a plug-in."""
    if policy in POLICY_COLORS:
        return POLICY_COLORS[policy]
    extra = sorted(p for p in others if p not in POLICY_COLORS)
    # crc32, not hash(): the colour must not change with PYTHONHASHSEED between runs.
    k = extra.index(policy) if policy in extra else zlib.crc32(policy.encode())
    return _EXTRA_COLORS[k % len(_EXTRA_COLORS)]


COLOR_NAMES = {"#2ca02c": "green", "#1f77b4": "blue", "#d62728": "red", "#ff7f0e": "orange",
               "#9467bd": "purple", "#8c564b": "brown", "#e377c2": "pink", "#17becf": "cyan",
               "#bcbd22": "olive", "#7f7f7f": "grey"}
"""The name of each policy colour, for captions that say which line is which."""


def policy_legend_text(policies: Sequence[str]) -> str:
    """"positive (green), negative (blue), ..." for the policies of a figure, in its order."""
    names = policy_order(policies)
    return ", ".join(f"{policy_label(p)} ({COLOR_NAMES.get(policy_color(p, names), 'colour')})"
                     for p in names)


def policy_label(policy: str) -> str:
    """Display name of a policy (the paper's for the built-in three)."""
    return POLICY_LABELS.get(policy, policy)


def figure_png(fig: Figure, dpi: int = 100) -> tuple[bytes, int, int]:
    """PNG bytes of a figure and its pixel size; no metadata (no software URL)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
    width, height = (int(round(v)) for v in fig.get_size_inches() * dpi)
    data = buf.getvalue()
    if data[:8] == b"\x89PNG\r\n\x1a\n":  # the IHDR chunk holds the true size
        width = int.from_bytes(data[16:20], "big")
        height = int.from_bytes(data[20:24], "big")
    return data, width, height


def _cm(v: float) -> str:
    return f"{100 * v:.3g} cm"


# --------------------------------------------------------------------------- Fig. 1


def fig1_fusion(demo: FusionDemo) -> Figure:
    """Eye-hand fusion demonstration (paper Fig. 1) from `fusion_demo`'s data.

    Left: plan view with the targets as circles with a cross, the measured
    gaze points (green dots) and the end-effector trajectory (blue; solid
    until the fused posterior settles on the true target, dashed after).
    Right: the eye, hand and fused posteriors of each target over time.
    """
    fig = Figure(figsize=(11.0, 5.4), layout="constrained")
    grid = fig.add_gridspec(3, 2, width_ratios=(0.8, 1.2))
    ax = fig.add_subplot(grid[:, 0])
    mm = 1000.0
    names = {demo.true_id: "T", demo.eye_decoy_id: r"$T_e$", demo.hand_decoy_id: r"$T_h$"}
    radius = 0.018 * mm
    for k, p in enumerate(demo.targets):
        ax.add_patch(Circle((p[0] * mm, p[1] * mm), radius, fill=False, lw=1.6, color="black"))
        ax.plot([p[0] * mm - radius * 0.7, p[0] * mm + radius * 0.7],
                [p[1] * mm, p[1] * mm], color="black", lw=1.0)
        ax.plot([p[0] * mm, p[0] * mm], [p[1] * mm - radius * 0.7, p[1] * mm + radius * 0.7],
                color="black", lw=1.0)
        ax.annotate(names.get(k, f"target {k}"), (p[0] * mm + radius, p[1] * mm + radius),
                    fontsize=12, ha="left", va="bottom")
    ax.scatter(demo.gaze[:, 0] * mm, demo.gaze[:, 1] * mm, s=9, color="#2ca02c", alpha=0.7,
               label="measured gaze points", zorder=2)
    traj = demo.trajectory * mm
    split = demo.fused_settle if demo.fused_settle is not None else len(traj) - 1
    split = max(1, min(split, len(traj) - 1))
    ax.plot(traj[: split + 1, 0], traj[: split + 1, 1], color="#1f77b4", lw=2.2,
            label="end-effector trajectory (fusion not yet on T)", zorder=3)
    ax.plot(traj[split:, 0], traj[split:, 1], color="#1f77b4", lw=2.2, ls="--",
            label="end-effector trajectory (fusion on T)", zorder=3)
    ax.plot(traj[0, 0], traj[0, 1], "k^", ms=8, zorder=4)
    ax.annotate("S", (traj[0, 0], traj[0, 1]), xytext=(6, -4), textcoords="offset points",
                fontsize=12)
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_title("(a) plan view")
    ax.legend(loc="lower right", fontsize=8, framealpha=0.9)
    lo = np.minimum(demo.targets.min(axis=0), traj.min(axis=0) / mm) * mm - 40
    hi = np.maximum(demo.targets.max(axis=0), traj.max(axis=0) / mm) * mm + 40
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])

    styles = {demo.true_id: ("black", "-"), demo.eye_decoy_id: ("#2ca02c", "--"),
              demo.hand_decoy_id: ("#1f77b4", ":")}
    rows = ((demo.p_eye, "eye", "p(T | E)", demo.eye_settle),
            (demo.p_hand, "hand", "p(T | L)", demo.hand_settle),
            (demo.p_fused, "fused", "fused posterior", demo.fused_settle))
    for r, (post, who, ylabel, settle) in enumerate(rows):
        axp = fig.add_subplot(grid[r, 1])
        for k in range(post.shape[1]):
            color, ls = styles.get(k, ("#7f7f7f", "-."))
            axp.plot(demo.t, post[:, k], color=color, ls=ls, lw=1.6, label=names.get(k, str(k)))
        if settle is not None:
            axp.axvline(demo.t[settle], color="#555555", lw=0.8, ls="-.")
            note = f"{who}: argmax on T from {demo.t[settle]:.2f} s"
        else:
            note = f"{who}: argmax never settles on T"
        # Headroom above 1 keeps the note and the legend clear of the curves.
        axp.text(0.01, 0.96, note, transform=axp.transAxes, va="top", fontsize=8)
        axp.set_ylim(-0.03, 1.32)
        axp.set_yticks([0.0, 0.5, 1.0])
        axp.set_ylabel(ylabel, fontsize=9)
        axp.grid(alpha=0.3)
        if r == 0:
            axp.set_title("(b) posteriors over time")
            axp.legend(loc="upper right", fontsize=8, ncols=3, borderpad=0.3,
                       handlelength=2.5, frameon=False)
        if r < 2:
            axp.tick_params(labelbottom=False)
        else:
            axp.set_xlabel("time (s)")
    return fig


# --------------------------------------------------------------------------- Figs. 2-4


def _distances(D: float, n: int = 600) -> FloatArray:
    """0..1.2 D with a NaN just after D, so a jump to 0 there is not drawn as a line."""
    inside = np.linspace(0.0, D, n)
    outside = np.linspace(D * (1 + 1e-9), 1.2 * D, max(2, n // 5))
    return np.concatenate([inside, [np.nan], outside])


def fig2_conf_in(config: Config, sigma_n: Sequence[float] | None = None,
                 labels: Sequence[str] | None = None) -> Figure:
    """Intent confidence conf_in(d) for several sigma_n (paper Fig. 2, eq. CIIU6-7).

    Args:
        config: supplies D and E.
        sigma_n: the sigma_n values (m); default five values from 0 to D.
        labels: legend prefix per value (e.g. the intent level); default none.
    """
    D, E = config.model.D, config.model.E
    values = list(np.linspace(0.0, D, 5) if sigma_n is None else sigma_n)
    names = list(labels) if labels is not None else [""] * len(values)
    d = _distances(D)
    fig = Figure(figsize=(7.0, 4.2), layout="constrained")
    ax = fig.add_subplot()
    cmap = matplotlib.colormaps["viridis"]
    rejected = []
    for k, (s, name) in enumerate(zip(values, names, strict=True)):
        if (s - D) ** 2 >= E:
            rejected.append(s)
            continue
        a = float(intent_regulation(s, D, E))
        ax.plot(d * 100, conf_in(d, s, D, E), lw=2, color=cmap(k / max(1, len(values) - 1) * 0.9),
                label=f"{name + ': ' if name else ''}$\\sigma_n$ = {_cm(s)} (a = {a:.2f})")
    ax.axvline(D * 100, color="#555555", lw=0.8, ls=":")
    ax.annotate("D", (D * 100, 1.02), ha="center", fontsize=10)
    if rejected:
        ax.annotate("not admissible (E <= (sigma_n - D)^2): "
                    + ", ".join(_cm(s) for s in rejected), (0.02, 0.02),
                    xycoords="axes fraction", fontsize=8, color="#a00000")
    ax.set_xlabel("distance d to the nominal target (cm)")
    ax.set_ylabel(r"intent confidence conf$_{in}$(d)")
    ax.set_ylim(-0.03, 1.08)
    ax.set_xlim(0, 1.2 * D * 100)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower left", framealpha=0.95)
    return fig


def fig3_conf_au(config: Config, sigma_a: Sequence[float] | None = None,
                 labels: Sequence[str] | None = None, include_huge: bool = True) -> Figure:
    """Autonomy confidence conf_au(d) for several sigma_a, Gamma marked (paper Fig. 3).

    Args:
        config: supplies D and Gamma.
        sigma_a: the sigma_a values (m); default the config's autonomy offsets.
        labels: legend prefix per value; default none.
        include_huge: add the curve "M" for an extremely large sigma_a (1000 D).
    """
    D, gamma = config.model.D, config.model.gamma
    values = list(config.trial.autonomy_levels_m if sigma_a is None else sigma_a)
    names = list(labels) if labels is not None else [""] * len(values)
    if include_huge:
        values.append(1000.0 * D)
        names.append("M")
    d = _distances(D)
    fig = Figure(figsize=(7.0, 4.2), layout="constrained")
    ax = fig.add_subplot()
    cmap = matplotlib.colormaps["plasma"]
    n = len(values)
    for k, (s, name) in enumerate(zip(values, names, strict=True)):
        color = "#000000" if name == "M" else cmap(k / max(1, n - 1) * 0.85)
        if name == "M":
            label = f"M: $\\sigma_a$ = {s:g} m (extremely large)"
        else:
            label = f"{name + ': ' if name else ''}$\\sigma_a$ = {_cm(s)}" + \
                (" (perfect robot)" if s == 0 else "")
        inside = d <= D  # conf_au jumps to 0 beyond D; do not draw the jump
        ax.plot(d[inside] * 100, conf_au(d[inside], s, D, gamma), lw=2, color=color,
                ls="--" if name == "M" else "-", label=label)
        if 0 < s <= D:
            ax.plot([s * 100], [gamma], "o", color=color, ms=6, zorder=4)
            ax.plot([s * 100, s * 100], [0, gamma], color=color, lw=0.8, ls=":")
    outside = d > D
    ax.plot(d[outside] * 100, np.zeros(int(outside.sum())), color="#555555", lw=2)
    ax.axhline(gamma, color="#555555", lw=1.0, ls="--")
    ax.annotate(f"$\\Gamma$ = {gamma:g}", (1.2 * D * 100, gamma), xytext=(-4, 4),
                textcoords="offset points", ha="right", fontsize=10)
    ax.annotate("0 for d > D", (1.1 * D * 100, 0.0), xytext=(0, 5), textcoords="offset points",
                ha="center", fontsize=8, color="#555555")
    ax.axvline(D * 100, color="#555555", lw=0.8, ls=":")
    ax.annotate("D", (D * 100, 1.02), ha="center", fontsize=10)
    ax.set_xlabel("distance d to the nominal target (cm)")
    ax.set_ylabel(r"autonomy confidence conf$_{au}$(d)")
    ax.set_ylim(-0.03, 1.08)
    ax.set_xlim(0, 1.2 * D * 100)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right", bbox_to_anchor=(1.0, 0.06), framealpha=0.95)
    return fig


FIG4_SIGMAS = {"intent": {"high": 0.1, "low": 0.9}, "autonomy": {"high": 0.1, "low": 0.5}}
"""Fig. 4's estimates as fractions of D: high confidence is small sigma (our choice:
sigma_n = 0.1 D / 0.9 D, sigma_a = 0.1 D / 0.5 D, i.e. 2 cm / 10 cm at D = 0.2 m,
the lowest and highest non-zero autonomy levels of the paper)."""


def fig4_estimates(config: Config) -> dict[tuple[str, str], Estimates]:
    """The (intent, autonomy) confidence combinations of Fig. 4 as `Estimates`."""
    D = config.model.D
    out = {}
    for ci in ("low", "high"):
        for ca in ("low", "high"):
            out[(ci, ca)] = Estimates(sigma_n=FIG4_SIGMAS["intent"][ci] * D,
                                      sigma_a=FIG4_SIGMAS["autonomy"][ca] * D)
    return out


def fig4_alpha(config: Config) -> Figure:
    """Arbitration weight alpha of the three policies for low/high confidences (paper Fig. 4).

    (a) both confidences low and (b) both high: alpha of the positive,
    negative and bell-shaped policies in the paper colours. (c) the
    bell-shaped alpha for all four combinations; as in the paper's Fig. 4,
    both-low is the green line and both-high the blue one.
    """
    D = config.model.D
    d = _distances(D)
    est = fig4_estimates(config)
    fig = Figure(figsize=(13.0, 4.0), layout="constrained")
    axs = fig.subplots(1, 3, sharey=True)
    _alpha_panels(axs, config, [
        (POLICY_LABELS[name], POLICY_COLORS[name], "-",
         lambda d, e, policy=policy: np.asarray(policy(d, e, config.model), dtype=float))
        for name, policy in BUILTIN_POLICIES.items()])
    combos = ((("low", "low"), "#2ca02c", "-", "low int., low auto."),
              (("high", "high"), "#1f77b4", "-", "high int., high auto."),
              (("high", "low"), "#8c8c8c", "--", "high int., low auto."),
              (("low", "high"), "#8c8c8c", ":", "low int., high auto."))
    for key, color, ls, label in combos:
        e = est[key]
        bell_alpha = np.asarray(BUILTIN_POLICIES[REFERENCE_POLICY](d, e, config.model))
        axs[2].plot(d * 100, bell_alpha, color=color, ls=ls, lw=2, label=label)
    axs[2].set_title("(c) bell-shaped alpha, four combinations", fontsize=10)
    axs[2].legend(fontsize=8, loc="upper right")
    _alpha_axes(axs, D)
    axs[0].annotate("robot dominant above 0.5", (0.5, 0.51), fontsize=7, color="#777777")
    return fig


_CONFIDENCE_PANELS = ((("low", "low"), "(a) low int. and low auto. confidence"),
                      (("high", "high"), "(b) high int. and high auto. confidence"))
"""Fig. 4's panels (a) and (b): the estimates' key in `fig4_estimates` and the title."""


def _alpha_panels(axs: Sequence[Axes], config: Config,
                  curves: Sequence[tuple[str, str, str, Any]]) -> None:
    """Fig. 4 (a) and (b) on the first two axes: each curve (label, colour, line style,
    alpha(d, estimates)) over distance at both-low and both-high confidence."""
    d = _distances(config.model.D)
    est = fig4_estimates(config)
    for ax, (key, title) in zip(axs, _CONFIDENCE_PANELS, strict=False):
        e = est[key]
        for label, color, ls, alpha in curves:
            ax.plot(d * 100, alpha(d, e), color=color, ls=ls, lw=2, label=label)
        ax.set_title(title, fontsize=10)
        ax.legend(fontsize=8, loc="upper right", title_fontsize=8,
                  title=f"$\\sigma_n$ = {_cm(e.sigma_n)}, $\\sigma_a$ = {_cm(e.sigma_a)}")


def _alpha_axes(axs: Sequence[Axes], D: float) -> None:
    """The alpha figures' axes: the range D marked, alpha = 0.5, labels and limits."""
    for ax in axs:
        ax.axvline(D * 100, color="#555555", lw=0.8, ls=":")
        ax.axhline(0.5, color="#bbbbbb", lw=0.8)
        ax.set_xlabel("distance d to the nominal target (cm)")
        ax.set_xlim(0, 1.2 * D * 100)
        ax.grid(alpha=0.3)
    axs[0].set_ylabel(r"robot's weight $\alpha$")
    axs[0].set_ylim(-0.03, 1.08)


# --------------------------------------------------------------------------- Fig. 6


def fig6_step(illustration: Illustration, policy: str = REFERENCE_POLICY,
              distance: float = 0.110) -> dict[str, Any]:
    """The step Fig. 6 draws and its measures (the illustration's own H_t and F_t).

    Returns a dict with the step index, tip, x, y, m, v_cT, alpha, the true
    and nominal targets, and H and F of that step.
    """
    run = illustration.runs[policy]
    i = run.index_at_distance(distance)
    s = run.steps
    tip = np.asarray(s["tip"][i], dtype=float)
    v = illustration.target - tip
    x, y, m = (np.asarray(s[k][i], dtype=float) for k in ("x", "y", "m"))
    alpha = float(s["alpha"][i])
    return {
        "policy": policy, "index": i, "t": float(s["t"][i]), "tip": tip, "x": x, "y": y, "m": m,
        "v_cT": v, "alpha": alpha, "true": illustration.target,
        "nominal": np.asarray(s["nominal"][i], dtype=float),
        "H": float(run.H[i]),
        "F": float(run.F[i]),
        "distance": float(np.linalg.norm(v)),
    }


def _arrow(ax: Axes, start: FloatArray, vec: FloatArray, color: str, label: str | None,
           ls: str = "-", width: float = 2.0, head: float = 14.0) -> None:
    ax.annotate("", xy=(start[0] + vec[0], start[1] + vec[1]), xytext=(start[0], start[1]),
                arrowprops={"arrowstyle": "-|>", "color": color, "lw": width, "ls": ls,
                            "shrinkA": 0, "shrinkB": 0, "mutation_scale": head},
                zorder=6)
    if label is not None:
        ax.plot([], [], color=color, lw=width, ls=ls, label=label)


def fig6_vectors(illustration: Illustration, policy: str = REFERENCE_POLICY,
                 distance: float = 0.110) -> Figure:
    """The vectors of one step and its helpfulness and friendliness (paper Fig. 6).

    The step is taken from the policy illustration's run of `policy`, the
    first one within `distance` of the true target; x, y and m are drawn to a
    common scale (the human speed maps to 60 % of |v_cT|), v_cT to its true
    length, and proj_y v_cT is y's projection on v_cT.
    """
    st = fig6_step(illustration, policy, distance)
    mm = 1000.0
    c = st["tip"][:2] * mm
    v = st["v_cT"][:2] * mm
    speed = max(float(np.linalg.norm(st["x"])), 1e-12)
    scale = 0.6 * float(np.linalg.norm(v)) / speed
    fig = Figure(figsize=(7.6, 5.6), layout="constrained")
    ax = fig.add_subplot()
    T, Tn = st["true"][:2] * mm, st["nominal"][:2] * mm
    _arrow(ax, c, v, VECTOR_COLORS["v_cT"], _VECTOR_LABELS["v_cT"], ls="--")
    y = st["y"][:2] * scale
    for key in ("x", "y", "m"):
        _arrow(ax, c, st[key][:2] * scale, VECTOR_COLORS[key], _VECTOR_LABELS[key])
    unit_v = v / max(float(np.linalg.norm(v)), 1e-12)
    proj = float(np.dot(y, unit_v)) * unit_v
    ax.plot([c[0] + y[0], c[0] + proj[0]], [c[1] + y[1], c[1] + proj[1]], color="#ff7f0e",
            lw=0.9, ls=":")
    ax.plot([c[0], c[0] + proj[0]], [c[1], c[1] + proj[1]], color="#ff7f0e", lw=5, alpha=0.35,
            solid_capstyle="butt", label=r"proj$_y\, v_{cT}$")
    ax.plot(*T, marker="*", ms=16, color="black", ls="none", label="T (true target)")
    ax.plot(*Tn, marker="X", ms=11, color="#555555", ls="none", label=r"$T_n$ (nominal target)")
    ax.plot(*c, marker="o", ms=8, color="black", ls="none", zorder=5)
    ax.annotate("c", c, xytext=(8, -14), textcoords="offset points", fontsize=12)
    traj = illustration.runs[policy].steps["tip"][: st["index"] + 1, :2] * mm
    ax.plot(traj[:, 0], traj[:, 1], color=policy_color(policy), lw=1.2, alpha=0.6,
            label=f"{policy_label(policy)} trajectory so far")
    ax.set_aspect("equal")
    pts = np.vstack([c, T, Tn, c + st["x"][:2] * scale, c + st["m"][:2] * scale, c + y])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = 0.25 * float(max(hi - lo))
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_title(f"$H_t$ = {st['H']:.3f}, $F_t$ = {st['F']:.3f}  ($\\alpha$ = {st['alpha']:.3f},"
                 f" {st['distance'] * mm:.0f} mm from T)", fontsize=11)
    ax.legend(fontsize=9, loc="center left", bbox_to_anchor=(1.02, 0.5), frameon=False)
    ax.grid(alpha=0.3)
    return fig


# --------------------------------------------------------------------------- Fig. 7a


def fig7a_scene(image: NDArray[np.uint8]) -> Figure:
    """The simulated scene (paper Fig. 7a) from an RGB array (`MicoScene.render`)."""
    h, w = image.shape[:2]
    fig = Figure(figsize=(w / 100, h / 100))
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
    ax.imshow(image, interpolation="nearest")
    ax.set_axis_off()
    return fig


# --------------------------------------------------------------------------- Figs. 8-10


def _levels(table: pd.DataFrame, column: str, configured: int) -> int:
    vals = pd.to_numeric(table[column], errors="coerce").dropna() if column in table else []
    top = int(max(vals)) + 1 if len(vals) else 0
    return max(configured, top)


def _level_label(kind: str, k: int, config: Config) -> str:
    if kind == "intent":
        lv = config.trial.intent_levels_s
        return f"intent L{k}\n({lv[k]:g} s)" if k < len(lv) else f"intent L{k}"
    lv = config.trial.autonomy_levels_m
    return f"autonomy L{k} ({100 * lv[k]:g} cm)" if k < len(lv) else f"autonomy L{k}"


def _marker_lookup(tests: pd.DataFrame | None, measure: str) -> dict[tuple[int, int, str], str]:
    if tests is None or tests.empty:
        return {}
    need = {"intent_level", "autonomy_level", "measure", "policy", "marker"}
    if not need <= set(tests.columns):
        return {}
    t = tests[tests["measure"] == measure]
    out = {}
    cols = ["intent_level", "autonomy_level", "policy", "marker"]
    for il, al, pol, mark in t[cols].itertuples(index=False, name=None):
        if pd.isna(il) or pd.isna(al):
            continue
        out[(int(il), int(al), str(pol))] = str(mark)
    return out


def policy_box(ax: Axes, x: float, values: FloatArray, color: str) -> Any:
    """One policy's boxplot at x in its colour (the style of every box figure)."""
    bp = ax.boxplot([values], positions=[x], widths=0.6, patch_artist=True, showfliers=True,
                    manage_ticks=False,
                    flierprops={"marker": ".", "ms": 3, "mec": color, "mfc": color,
                                "alpha": 0.6},
                    medianprops={"color": "black", "lw": 1.2},
                    whiskerprops={"color": color}, capprops={"color": color},
                    boxprops={"edgecolor": color})
    for patch in bp["boxes"]:
        patch.set_facecolor(color)
        patch.set_alpha(0.55)
    return bp


def significance_handles(thresholds: tuple[float, float]) -> list[Any]:
    """Legend entries of the three markers, with the thresholds they stand for."""
    t0, t1 = thresholds
    return [
        Line2D([], [], marker="o", color="#444444", ls="none", ms=7,
               label=f"p < {t0:g} vs bell-shaped"),
        Line2D([], [], marker="o", mfc="none", mec="#444444", mew=1.6, ls="none", ms=7,
               label=f"p < {t1:g} vs bell-shaped"),
        Line2D([], [], marker="x", color="black", mew=1.6, ls="none", ms=7,
               label="not significant"),
    ]


def draw_marker(ax: Axes, x: float, marker: str, color: str) -> None:
    """The significance marker of `compare` above position x, in the paper's style."""
    style = MARKER_STYLES.get(marker)
    if style is None:
        return
    tr = blended_transform_factory(ax.transData, ax.transAxes)
    if marker == "cross":
        ax.plot([x], [0.92], marker="x", ms=7, mew=1.6, color="black", transform=tr,
                clip_on=False, zorder=5)
    elif style["filled"]:
        ax.plot([x], [0.92], marker="o", ms=7, color=color, mec=color, transform=tr,
                clip_on=False, zorder=5)
    else:
        ax.plot([x], [0.92], marker="o", ms=7, mfc="none", mec=color, mew=1.6, transform=tr,
                clip_on=False, zorder=5)


def _grid_data(table: pd.DataFrame, measure: str, success: bool
               ) -> tuple[dict[tuple[int, int, str], FloatArray],
                          dict[tuple[int, int, str], float]]:
    """Per (intent level, autonomy level, policy): the values to box and the success rate."""
    # Only the columns used: a copy of the whole table was 170 MB at 1,000 sets.
    have = table[[c for c in dict.fromkeys(("intent_level", "autonomy_level", "policy",
                                            "success", measure)) if c in table]].copy()
    for col in ("intent_level", "autonomy_level"):
        have[col] = pd.to_numeric(have[col], errors="coerce") if col in have else np.nan
    have = have.dropna(subset=["intent_level", "autonomy_level"])
    values: dict[tuple[int, int, str], FloatArray] = {}
    rates: dict[tuple[int, int, str], float] = {}
    for (il, al, pol), g in have.groupby(["intent_level", "autonomy_level", "policy"]):
        key = (int(il), int(al), str(pol))
        ok = g["success"].astype(bool).to_numpy()
        rates[key] = float(ok.mean()) if len(ok) else math.nan
        v = pd.to_numeric(g[measure], errors="coerce")
        if success:
            v = v[ok]
        values[key] = v.dropna().to_numpy(dtype=float)
    return values, rates


def _grid_ylim(shown: list[FloatArray], success: bool) -> tuple[float, float]:
    """One y range for every cell, from the boxes drawn."""
    if shown:
        allv = np.concatenate(shown)
        lo, hi = float(allv.min()), float(allv.max())
    else:
        lo, hi = (0.0, 1.0) if success else (-1.0, 1.0)
    # A floor on the span keeps near-constant data from zooming into rounding noise.
    span = max(hi - lo, 0.1 * max(abs(lo), abs(hi)), 0.05)
    return (lo - 0.08 * span, hi + 0.22 * span)


def _grid_cell(ax: Any, cell: tuple[int, int], policies: list[str],
               values: dict[tuple[int, int, str], FloatArray],
               rates: dict[tuple[int, int, str], float], markers: dict[Any, str],
               success: bool, min_rate: float) -> None:
    """One condition's boxes, markers and tick labels (success rates under the boxes)."""
    i, j = cell
    npol = len(policies)
    if not any((i, j, p) in values for p in policies):
        ax.set_xticklabels([""] * npol)
        ax.text(0.5, 0.5, "no data", transform=ax.transAxes, ha="center",
                va="center", color=_NO_DATA_COLOR, fontsize=10)
        ax.set_facecolor("#f6f6f6")
        return
    ticks = []
    for k, p in enumerate(policies):
        key = (i, j, p)
        if key not in values:
            ticks.append("n/a")
            continue
        color = policy_color(p, policies)
        rate, v = rates[key], values[key]
        if len(v) and not (success and rate < min_rate):
            policy_box(ax, k, v, color)
            if p != REFERENCE_POLICY and key in markers:
                draw_marker(ax, k, markers[key], color)
        ticks.append(("" if rate >= 1.0 else f"{100 * rate:.0f}%") if success else "")
    ax.set_xticklabels(ticks, fontsize=9.5)


def _grid_axes(fig: Figure, n_i: int, n_a: int, npol: int, ylim: tuple[float, float],
               config: Config) -> Any:
    """The n_i x n_a axes, sharing the y range, with the level labels on the edges."""
    axs = np.atleast_2d(fig.subplots(n_i, n_a, squeeze=False))
    for i in range(n_i):
        for j in range(n_a):
            ax = axs[i, j]
            ax.set_xlim(-0.6, npol - 0.4)
            ax.set_ylim(*ylim)
            ax.tick_params(labelsize=9, length=2)
            ax.ticklabel_format(axis="y", useOffset=False, style="plain")
            ax.set_xticks(range(npol))
            ax.grid(axis="y", alpha=0.3)
            if i == 0:
                ax.set_title(_level_label("autonomy", j, config), fontsize=10)
            if j == 0:
                ax.set_ylabel(_level_label("intent", i, config), fontsize=10)
            else:
                ax.tick_params(labelleft=False)
    return axs


def _condition_grid(table: pd.DataFrame, config: Config, measure: str,
                    tests: pd.DataFrame | None, success: bool) -> Figure:
    """Boxplots of `measure` per policy in a grid of intent x autonomy levels."""
    n_i = _levels(table, "intent_level", len(config.trial.intent_levels_s))
    n_a = _levels(table, "autonomy_level", len(config.trial.autonomy_levels_m))
    values, rates = _grid_data(table, measure, success)
    policies = policy_order(sorted({k[2] for k in values})) or list(BUILTIN_POLICIES)
    markers = _marker_lookup(tests, measure)
    min_rate = config.stats.min_success_for_box
    ylim = _grid_ylim([v for k, v in values.items()
                       if len(v) and not (success and rates.get(k, 0.0) < min_rate)], success)

    width = 2.4 + 1.65 * n_a
    height = 1.3 + 1.6 * n_i + (0.5 if n_a < 4 else 0.0)  # room for a wrapped legend
    fig = Figure(figsize=(width, height))
    axs = _grid_axes(fig, n_i, n_a, len(policies), ylim, config)
    for i in range(n_i):
        for j in range(n_a):
            _grid_cell(axs[i, j], (i, j), policies, values, rates, markers, success, min_rate)
    handles: list[Any] = [Patch(facecolor=policy_color(p, policies), alpha=0.55,
                                edgecolor=policy_color(p, policies), label=policy_label(p))
                          for p in policies]
    handles += significance_handles(config.stats.sim_thresholds)
    ncols = max(1, min(len(handles), int(width / 1.9)))
    legend_rows = math.ceil(len(handles) / ncols)
    fig.legend(handles=handles, loc="upper center", ncols=ncols, fontsize=10,
               frameon=False, bbox_to_anchor=(0.5, 1.0))
    top = 1.0 - (0.3 + 0.25 * legend_rows) / height
    fig.subplots_adjust(left=1.25 / width, right=1 - 0.15 / width, bottom=0.55 / height,
                        top=top, wspace=0.08, hspace=0.32 if success else 0.22)
    fig.supylabel(_MEASURE_LABELS.get(measure, measure), x=0.08 / width, ha="left",
                  fontsize=11)
    if success:
        fig.text(0.5, 0.12 / height, "percentages under the boxes: success rate (hidden at 100 %);"
                 f" boxes hidden below {100 * min_rate:g} % success", ha="center", fontsize=9,
                 color="#444444")
    return fig


def fig8_completion(table: pd.DataFrame, config: Config,
                    tests: pd.DataFrame | None = None) -> Figure:
    """Completion time of successes and success rate per condition (paper Fig. 8).

    A grid of intent (rows) x autonomy (columns) levels; in each cell one
    boxplot per policy (positive, negative, bell-shaped, paper colours) of
    the completion time of the successful approaches, the success rate
    under each box unless it is 100 %, no box where the success rate is
    below `config.stats.min_success_for_box`, and the significance marker vs
    the bell-shaped policy from `tests` above each other box.
    """
    return _condition_grid(table, config, "completion_time", tests, success=True)


def fig9_helpfulness(table: pd.DataFrame, config: Config,
                     tests: pd.DataFrame | None = None) -> Figure:
    """Helpfulness per condition and policy, markers vs bell-shaped (paper Fig. 9)."""
    return _condition_grid(table, config, "helpfulness", tests, success=False)


def fig10_friendliness(table: pd.DataFrame, config: Config,
                       tests: pd.DataFrame | None = None) -> Figure:
    """Friendliness per condition and policy, markers vs bell-shaped (paper Fig. 10)."""
    return _condition_grid(table, config, "friendliness", tests, success=False)


# --------------------------------------------------------------------------- Fig. 15


def _outcome_text(run: IllustrationRun) -> str:
    if run.outcome == "success":
        return f"success in {run.duration:.2f} s"
    return f"{run.outcome} (ended at {run.duration:.2f} s)"


def _trajectories(ax: Axes, illustration: Illustration, names: Sequence[str]) -> None:
    """Fig. 15a's panel: each policy's trajectory, the start and both targets."""
    mm = 1000.0
    runs = illustration.runs
    T, Tn = illustration.target[:2] * mm, illustration.nominal[:2] * mm
    for p in names:
        tip = runs[p].steps["tip"][:, :2] * mm
        ax.plot(tip[:, 0], tip[:, 1], color=policy_color(p, names), lw=2,
                label=f"{policy_label(p)}: {_outcome_text(runs[p])}")
    ax.plot(0, 0, marker="^", color="black", ms=8, ls="none", label="start")
    ax.plot(*T, marker="*", ms=16, color="black", ls="none", label="true target")
    ax.plot(*Tn, marker="X", ms=11, color="#555555", ls="none",
            label=f"nominal target ({illustration.offset * mm:.0f} mm off)")
    ax.set_title("(a) end-effector trajectories")


def fig15a_trajectories(illustration: Illustration) -> Figure:
    """The illustration's trajectories alone (paper Fig. 15a), for any policies."""
    mm = 1000.0
    names = policy_order(list(illustration.runs))
    fig = Figure(figsize=(6.0, 5.2), layout="constrained")
    ax = fig.subplots()
    _trajectories(ax, illustration, names)
    pts = np.vstack([illustration.runs[p].steps["tip"][:, :2] * mm for p in names]
                    + [illustration.target[:2] * mm, illustration.nominal[:2] * mm, [0, 0]])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    ax.set_xlim(min(lo[0], -60) - 25, max(hi[0], 60) + 110)
    ax.set_ylim(lo[1] - 25, hi[1] + 25)
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right", framealpha=0.9)
    return fig


def fig15_illustration(illustration: Illustration) -> Figure:
    """The mini 2D policy illustration (paper Fig. 15a-d) from `run_illustration`.

    (a) end-effector trajectories with the true and nominal targets; (b) the
    directions of x, y, m and v_cT at the start (diamond), 110 mm (circle)
    and 50 mm (square) from the target on each trajectory; (c) helpfulness
    and (d) friendliness over time, their means in the legends.
    """
    mm = 1000.0
    runs = illustration.runs
    names = policy_order(list(runs))
    fig = Figure(figsize=(12.0, 10.0), layout="constrained")
    axs = fig.subplots(2, 2)
    T, Tn = illustration.target[:2] * mm, illustration.nominal[:2] * mm

    _trajectories(axs[0, 0], illustration, names)

    ax = axs[0, 1]
    length = 26.0
    drawn: set[str] = set()
    for p in names:
        run = runs[p]
        tip = run.steps["tip"][:, :2] * mm
        color = policy_color(p, names)
        ax.plot(tip[:, 0], tip[:, 1], color=color, lw=1, alpha=0.35)
        for dist, marker, _label in ILLUSTRATION_DISTANCES:
            i = 0 if dist is None else run.index_at_distance(dist)
            b = float(np.linalg.norm(run.steps["tip"][i] - illustration.target))
            if dist is not None and b > dist + 1e-9:
                continue  # never got that close
            c = tip[i]
            v_ct = (illustration.target - run.steps["tip"][i])[:2]
            vecs = {"x": run.steps["x"][i][:2], "y": run.steps["y"][i][:2],
                    "m": run.steps["m"][i][:2], "v_cT": v_ct}
            for key, vec in vecs.items():
                n = float(np.linalg.norm(vec))
                if n <= 1e-12:
                    continue
                label = _VECTOR_LABELS[key] if key not in drawn else None
                drawn.add(key)
                _arrow(ax, c, vec / n * length, VECTOR_COLORS[key], label,
                       ls="--" if key == "v_cT" else "-", width=1.3, head=10.0)
            ax.plot(*c, marker=marker, ms=7, color=color, mec="black", mew=0.8, ls="none",
                    zorder=5)
    for _dist, marker, label in ILLUSTRATION_DISTANCES:
        ax.plot([], [], marker=marker, color="#bbbbbb", mec="black", ls="none", ms=8,
                label=label)
    ax.plot(*T, marker="*", ms=14, color="black", ls="none")
    ax.plot(*Tn, marker="X", ms=10, color="#555555", ls="none")
    ax.set_title("(b) directions at the start, 110 mm and 50 mm from T")
    for a in (axs[0, 0], axs[0, 1]):
        a.set_aspect("equal")
        a.set_xlabel("x (mm)")
        a.set_ylabel("y (mm)")
        a.grid(alpha=0.3)
        a.legend(fontsize=8, loc="lower right", framealpha=0.9)
    allpts = np.vstack([runs[p].steps["tip"][:, :2] * mm for p in names] + [T, Tn, [0, 0]])
    lo, hi = allpts.min(axis=0), allpts.max(axis=0)
    for a in (axs[0, 0], axs[0, 1]):
        a.set_xlim(min(lo[0], -60) - 25, max(hi[0], 60) + 110)
        a.set_ylim(lo[1] - 25, hi[1] + 25)

    for a, attr, title in ((axs[1, 0], "H", "(c) helpfulness $H_t$"),
                           (axs[1, 1], "F", "(d) friendliness $F_t$")):
        for p in names:
            run = runs[p]
            vals = getattr(run, attr)
            a.plot(run.steps["t"], vals, color=policy_color(p, names), lw=1.8,
                   label=f"{policy_label(p)} (mean {float(np.mean(vals)):.3f})")
        a.set_title(title)
        a.set_xlabel("time (s)")
        a.set_ylim(-1.05, 1.05)
        a.grid(alpha=0.3)
        a.legend(fontsize=8, loc="lower left", framealpha=0.9)
    return fig


# --------------------------------------------------------------------------- scorecard


def alpha_profiles(config: Config, policies: Sequence[str]) -> Figure:
    """alpha over distance of any policies at low and high confidences (Fig. 4a-b).

    The same estimates as `fig4_alpha`'s panels (a) and (b); each policy in
    its colour (the paper's for the three, a stable other colour for the rest).
    """
    from sbc_cli.model.policies import evaluate_policy, resolve_policy

    names = policy_order(policies)
    fig = Figure(figsize=(10.0, 3.8), layout="constrained")
    axs = fig.subplots(1, 2, sharey=True)
    _alpha_panels(axs, config, [
        (policy_label(name), policy_color(name, names),
         "-" if name in POLICY_COLORS else ("-", "--", "-.", ":")[k // len(_EXTRA_COLORS) % 4],
         lambda d, e, name=name: evaluate_policy(resolve_policy(name), d, e, config.model, name))
        for k, name in enumerate(names)])
    _alpha_axes(axs, config.model.D)
    return fig


def difference_grid(diffs: dict[tuple[str, str], FloatArray],
                    marks: dict[tuple[str, str], NDArray[np.bool_]], policies: Sequence[str],
                    measures: Sequence[str], better: dict[str, int], reference: str,
                    scale: dict[str, float], units: dict[str, str]) -> Figure:
    """Per policy (rows) and measure (columns) a grid of conditions coloured by the
    difference to the reference.

    `diffs[(policy, measure)]` is an (intent levels x autonomy levels) array of the
    per-condition difference (policy minus reference, NaN where there is none) and
    `marks` where it is significant (a black dot). A measure's colours run from red
    (worse) through white (no difference) to green (better), its `better` direction
    deciding which side is which; one without a direction (0) runs from purple (below)
    to orange (above). Each value is written in its cell, times `scale` (e.g. 100 for
    points of success), and each measure has one colour bar.
    """
    n_p, n_m = len(policies), len(measures)
    fig = Figure(figsize=(2.9 * n_m + 0.6, 2.5 * n_p + 1.3), layout="constrained")
    axs = np.atleast_2d(np.asarray(fig.subplots(n_p, n_m, squeeze=False)))
    for c, m in enumerate(measures):
        sign = better.get(m, 0)
        name = {1: "RdYlGn", -1: "RdYlGn_r"}.get(sign, "PuOr_r")  # green on the better side
        cmap = matplotlib.colormaps[name].with_extremes(bad="white")
        values = [np.asarray(diffs[(p, m)], dtype=float) * scale.get(m, 1.0) for p in policies]
        finite = np.concatenate([v[np.isfinite(v)] for v in values] + [np.zeros(1)])
        top = float(np.abs(finite).max()) or 1.0
        image = None
        for r, p in enumerate(policies):
            ax, v = axs[r, c], values[r]
            image = ax.imshow(np.ma.masked_invalid(v), cmap=cmap, vmin=-top, vmax=top,
                              origin="lower", aspect="equal")
            for (i, a), val in np.ndenumerate(v):
                if math.isfinite(val):
                    ax.text(a, i, f"{val:.3g}", ha="center", va="center", fontsize=5,
                            color="white" if abs(val) > 0.6 * top else "#222222")
            sig = np.argwhere(np.asarray(marks[(p, m)], dtype=bool))
            if len(sig):
                ax.scatter(sig[:, 1] + 0.32, sig[:, 0] + 0.3, s=9, color="black", marker="o")
            ax.set_xticks(range(v.shape[1]), [f"a{k}" for k in range(v.shape[1])], fontsize=7)
            ax.set_yticks(range(v.shape[0]), [f"i{k}" for k in range(v.shape[0])], fontsize=7)
            unit = f" ({units[m]})" if units.get(m) else ""
            ax.set_title(f"{_MEASURE_LABELS.get(m, m).replace(' (s)', '')}{unit}", fontsize=9)
            if c == 0:
                ax.set_ylabel(policy_label(p), fontsize=9, color=policy_color(p, policies))
        if image is not None:
            bar = fig.colorbar(image, ax=list(axs[:, c]), location="bottom", shrink=0.8,
                               aspect=25)
            bar.ax.tick_params(labelsize=7)
            side = {1: "higher is better", -1: "lower is better"}.get(sign, "no better side")
            bar.set_label(f"minus {policy_label(reference)} ({side})", fontsize=7)
    return fig
