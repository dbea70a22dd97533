"""The figures of a study's reproduction, drawn from its logs and its own scenario.

For every study: the tracking error of every completed method, and the
detail panels of ``vjwln`` and ``ln`` with the joint limits of that study's
own constraint boxes (any number of joints; none drawn when the study has no
joint box). For a study with a block that draws a sphere about a frame
(:meth:`redres.constraints.Constraint.drawing`): the task path and that
frame's path against the sphere.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from redres.figures import joint_limits, plot_cartesian_path, plot_error_comparison, plot_method_detail
from redres.study import StudyResult

__all__ = ["write_figures", "DETAIL_METHODS"]

#: The methods whose runs get detail panels (when they ran).
DETAIL_METHODS = ("vjwln", "ln")


def write_figures(result: StudyResult, out: Path) -> list[Path]:
    """Figures of one study under ``out/figures/``.

    Parameters
    ----------
    result : the study's results (its scenario is built once more here, for
        the robot and the constraint objects; nothing is simulated).
    out : the output directory.

    Returns
    -------
    The paths written.
    """
    figures = Path(out) / "figures"
    study = result.study
    name = study.name
    paths = []
    completed = {m: log for m, log in result.logs.items() if log.status == "completed"}
    if completed:
        paths.append(plot_error_comparison(completed, figures / f"{name}_error.png",
                                           f"{study.title}: tracking error"))
    detail = [m for m in DETAIL_METHODS if m in result.logs]
    if not detail:
        return paths
    inst = study.scenario.build()
    limits = joint_limits(inst.constraints, inst.robot)
    for method in detail:
        label = study.method(method).label
        paths.append(plot_method_detail(result.logs[method], figures / f"{name}_{method}.png",
                                        f"{study.title}: {label} ({method})", limits=limits))
    spheres = [shape for c in inst.constraints for shape in c.drawing()
               if shape.get("type") == "sphere" and shape.get("frame")]  # every block draws itself
    for sphere in spheres[:1]:
        frame = sphere["frame"]
        for method in detail:
            log = result.logs[method]
            frame_path = np.array([inst.robot.forward_position(q, frame) for q in log.q[::20]])
            paths.append(plot_cartesian_path(
                log, figures / f"{name}_{method}_paths.png",
                f"{study.title}, {method}: task path and {frame} in its sphere",
                points=frame_path, sphere=(np.asarray(sphere["center"], float), float(sphere["radius"]))))
    return paths
