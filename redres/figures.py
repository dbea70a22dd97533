"""Figures of the kinds in the paper's Figs. 3, 5 and 8, drawn from run logs only.

All functions take :class:`~redres.simulate.SimulationLog` objects and write
PNG files (matplotlib, Agg backend); they return the path written.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .atomic import atomic_path
from .constraints import Constraint, ConstraintKind, ConstraintSet
from .kinematics import Robot
from .simulate import SimulationLog

__all__ = ["joint_limits", "plot_method_detail", "plot_error_comparison", "plot_cartesian_path"]


def joint_limits(constraints: list[Constraint], robot: Robot) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The joint boxes among ``constraints`` as arrays over all of ``robot``'s joints.

    Parameters
    ----------
    constraints : a scenario's constraints (bound to ``robot`` here; build
        fresh ones, e.g. from the scenario, not those of a running simulation).
    robot : the robot they apply to, with ``n`` joints.

    Returns
    -------
    {"q": (lower, upper)} [rad] when there are position boxes and
    {"dq": (lower, upper)} [rad/s] when there are velocity boxes, each of
    shape (n,), ±inf for the joints a box does not cover: the ``limits`` of
    :func:`plot_method_detail`.
    """
    cs = ConstraintSet(constraints).bind(robot)
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for key, kind in (("q", ConstraintKind.JOINT_POSITION), ("dq", ConstraintKind.JOINT_VELOCITY)):
        boxes = [b for b in cs.blocks if b.kind is kind]
        if not boxes:
            continue
        lower, upper = np.full(robot.n, -np.inf), np.full(robot.n, np.inf)
        for box in boxes:  # several boxes on one joint: the tightest bound shows
            lo, hi = box.bounds
            lower[box.index] = np.maximum(lower[box.index], lo)
            upper[box.index] = np.minimum(upper[box.index], hi)
        out[key] = (lower, upper)
    return out


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _every(samples: int, points: int = 2500) -> slice:
    """A stride that keeps about ``points`` samples of a long run.

    1 ms steps are far finer than a figure shows; switching bands stay visible.
    """
    return slice(None, None, max(1, samples // points))


#: Fixed margins of the figures drawn here (fractions of the figure, as
#: ``Figure.subplots_adjust`` takes them): set once instead of matplotlib's
#: ``tight_layout``, which measures every tick label and cost about a third of
#: each figure's drawing time.
DETAIL_LAYOUT = {"left": 0.05, "right": 0.985, "bottom": 0.06, "top": 0.93, "wspace": 0.25, "hspace": 0.38}
ERROR_LAYOUT = {"left": 0.1, "right": 0.98, "bottom": 0.12, "top": 0.92}
PATH_LAYOUT = {"left": 0.07, "right": 0.98, "bottom": 0.1, "top": 0.85, "wspace": 0.3}


def _save(fig: Any, path: Path, layout: dict[str, float] | None = None) -> Path:
    """Write ``fig`` to ``path`` (PNG, atomically) and close it; ``layout``: fixed margins, else tight_layout."""
    plt = _pyplot()
    if layout is None:
        fig.tight_layout()
    else:
        fig.subplots_adjust(**layout)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=80, format="png")
    plt.close(fig)
    return path


def plot_method_detail(log: SimulationLog, path: Path, title: str, *, limits: dict | None = None) -> Path:
    """Draw panels like the paper's Figs. 3, 5 and 8 from one run's log.

    Joints against limits, error, σ_min, virtual velocities, weights, and each
    constraint function against its threshold.

    Parameters
    ----------
    log : the run.
    path : the PNG file to write (atomically).
    title : the figure's title.
    limits : optional {"q": (lo, hi), "dq": (lo, hi)} arrays (n,) drawn dashed
        (e.g. from :func:`joint_limits`); a joint beyond the arrays has no bound drawn.

    Returns
    -------
    ``path``.
    """
    plt = _pyplot()
    limits = limits or {}
    sl = _every(log.t.size)
    t = log.t[sl]
    panels = [("joint positions [rad]", log.q[sl], limits.get("q")),
              ("joint velocities [rad/s]", log.dq[sl], limits.get("dq"))]
    fig, axes = plt.subplots(3, 3, figsize=(14, 10))
    axes = axes.ravel()
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, (label, data, lim) in zip(axes[:2], panels, strict=True):
        for j in range(data.shape[1]):
            color = colors[j % len(colors)]
            ax.plot(t, data[:, j], color=color, lw=1, label=f"{j + 1}")
            if lim is not None and j < len(lim[0]):
                for bound in (lim[0][j], lim[1][j]):
                    if np.isfinite(bound):
                        ax.axhline(bound, color=color, ls="--", lw=0.6)
        ax.set_title(label)
        ax.legend(fontsize=6, ncol=2, loc="upper right")
    axes[2].plot(t, log.error_norm[sl] * 1e3)
    axes[2].set_title("tracking error ‖e‖ [mm]")
    diag = log.diagnostics
    if "sigma_min" in diag:
        axes[3].semilogy(t, np.maximum(diag["sigma_min"][sl], 1e-16))
        axes[3].set_title("σ_min of the key matrix")
    else:
        axes[3].set_visible(False)
    for ax, key, label in ((axes[4], "dv_virtual", "virtual joint velocities v̇"),
                           (axes[5], "weights", "weights w_i (43)")):
        if key in diag:
            ax.plot(t, diag[key][sl], lw=1)
            ax.set_title(label)
        else:
            ax.set_visible(False)
    # constraint function c_i against its thresholds τ_c − τ_i(t) (34)
    ax = axes[6]
    for j in range(log.c.shape[1]):
        color = colors[j % len(colors)]
        ax.plot(t, log.c[sl, j], color=color, lw=1)
        for bound in (log.lower[j], log.upper[j]):
            if np.isfinite(bound):
                ax.plot(t, bound - log.tau[sl, j], color=color, ls="--", lw=0.6)
    ax.set_title("c_i (solid) and thresholds τ_c − τ_i(t) (dashed), (34)")
    ax = axes[7]
    if log.margins.size:
        ax.plot(t, log.margins[sl], lw=1)
        ax.axhline(0.0, color="k", lw=0.8)
    ax.set_title("margins to the user's constraints (< 0: violated)")
    # the first call loads and warms up the resolver (e.g. its compiled kernels): 1000× a step, off the scale
    axes[8].plot(log.t[1:-1], log.step_time[1:-1] * 1e6, lw=0.5)
    axes[8].set_title("resolver time per step [µs], after the first")
    for ax in axes:
        ax.set_xlabel("t [s]")
    fig.suptitle(title)
    return _save(fig, path, DETAIL_LAYOUT)


def plot_error_comparison(logs: dict[str, SimulationLog], path: Path, title: str) -> Path:
    """Tracking-error norm of every method on one scenario (log scale)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(9, 4.5))
    styles = ("-", "--", ":", "-.")
    for i, (name, log) in enumerate(logs.items()):
        sl = _every(log.t.size)
        ax.semilogy(log.t[sl], np.maximum(log.error_norm[sl], 1e-12), lw=1, label=name,
                    ls=styles[i % len(styles)])  # identical runs (ln, dls) stay distinguishable
    ax.set_xlabel("t [s]")
    ax.set_ylabel("‖x_d − x‖ [m]")
    ax.set_title(title)
    ax.legend(fontsize=8, ncol=3)
    return _save(fig, path, ERROR_LAYOUT)


def plot_cartesian_path(log: SimulationLog, path: Path, title: str, *, points: np.ndarray | None = None,
                        sphere: tuple[np.ndarray, float] | None = None) -> Path:
    """Draw the task path against its reference (x–y view), and a point's path.

    Parameters
    ----------
    log : the run.
    path : the PNG file to write (atomically).
    title : the figure's title.
    points : optional (k, 3) positions [m] of a frame (e.g. tool A), drawn in
        three projections.
    sphere : optional (centre (3,), radius) [m] drawn around ``points``.

    Returns
    -------
    ``path``.
    """
    plt = _pyplot()
    ncols = 1 + (3 if points is not None else 0)
    fig, axes = plt.subplots(1, ncols, figsize=(4.2 * ncols, 4.2))
    axes = np.atleast_1d(axes)
    axes[0].plot(log.x_d[:, 0], log.x_d[:, 1], "b-", lw=1, label="reference")
    axes[0].plot(log.x[:, 0], log.x[:, 1], "r--", lw=1, label="real")
    axes[0].set_title("task path (x–y)")
    axes[0].axis("equal")
    axes[0].legend(fontsize=8)
    if points is not None:
        for ax, (i, j, name) in zip(axes[1:], ((0, 1, "x–y"), (0, 2, "x–z"), (1, 2, "y–z")), strict=True):
            ax.plot(points[:, i], points[:, j], lw=1)
            if sphere is not None:
                centre, radius = sphere
                angle = np.linspace(0, 2 * np.pi, 200)
                ax.plot(centre[i] + radius * np.cos(angle), centre[j] + radius * np.sin(angle), "g-", lw=1)
            ax.set_title(f"tool path in the sphere ({name}) [m]")
            ax.axis("equal")
    fig.suptitle(title)
    return _save(fig, path, PATH_LAYOUT)
