"""A run as a self-contained HTML replay: Pinocchio's Meshcat visualizer, exported static.

:func:`write_replay` loads the robot's visual model into
``pinocchio.visualize.MeshcatVisualizer``, adds the joint markers (a sphere
at each joint, green far from its position limits, yellow within
:data:`LIMIT_BAND` of the range, red at a limit), a triad at each tool frame,
the reference path (blue), the traced tool path (orange), the target point,
the constraints' drawings (keep-in spheres green, keep-out balls and
obstacles red, planes) and the witness points of the distance rows
(magenta; :mod:`redres.replay.witness`), then one Meshcat animation over the decimated
samples, and exports ``meshcat.Visualizer.static_html()``: the three.js
viewer bundle and every object inline, nothing fetched but ``data:`` URLs.
:mod:`redres.replay.overlay` then frames the camera on the run and adds the
title, the legend and the timeline (play, slider, verdict, worst moment). The animation's
tracks are float32 arrays (positions to ~1e-7 m) rather than per-key maps,
which keeps a 10 s, 14-joint replay near 1 MB.

Meshcat runs a local ZMQ/HTTP server as a subprocess while the scene is
built; it is stopped before :func:`write_replay` returns, also on error.
The HTML also holds the replayed samples in ``<script id="redres-replay"
type="application/json">`` (row indices into the log, t [s], q [rad]).
"""

from __future__ import annotations

import contextlib
import html as html_lib
import io
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ..atomic import write_text
from ..errors import InputError
from .geometry import LINK_RADIUS
from .overlay import finish_page, framing, worst_moment

__all__ = ["write_replay", "frame_rows", "limit_colours", "FPS", "LIMIT_BAND"]

#: Replayed samples per second of run time.
FPS = 25.0
#: A joint turns from green to red over the last 10 % of its range before a limit.
LIMIT_BAND = 0.10


def frame_rows(t: np.ndarray, fps: float = FPS) -> np.ndarray:
    """Indices of the samples replayed: every 1/fps s of run time, and the last sample."""
    if t.size == 0:
        raise InputError("the run log has no samples to replay")
    dt = float(t[1] - t[0]) if t.size > 1 else 1.0
    stride = max(1, int(round(1.0 / (fps * dt)))) if dt > 0 else 1
    rows = np.arange(0, t.size, stride)
    return rows if rows[-1] == t.size - 1 else np.append(rows, t.size - 1)


def limit_colours(q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """RGB (K, n, 3) per joint: green, through yellow within LIMIT_BAND of the range, to red at a limit.

    A joint without a finite pair of limits stays green.
    """
    with np.errstate(invalid="ignore", over="ignore"):
        span = upper - lower
    band = np.where(np.isfinite(span) & (span > 0), LIMIT_BAND * span, np.inf)
    with np.errstate(invalid="ignore"):  # inf / inf: a joint without limits, set to 0 below
        margin = np.minimum(q - lower, upper - q)
        near = np.clip(1.0 - margin / band, 0.0, 1.0)  # 0 far, 1 at (or beyond) the limit
    near = np.where(np.isfinite(band) & np.isfinite(near), near, 0.0)
    red = np.clip(2 * near, 0, 1) * 0.85 + 0.1
    green = np.clip(2 * (1 - near), 0, 1) * 0.75 + 0.1
    return np.stack([red, green, np.full_like(near, 0.15)], axis=-1)


@contextlib.contextmanager
def _meshcat() -> Iterator[Any]:
    """A Meshcat visualizer whose server subprocess is stopped on leaving."""
    import meshcat

    with contextlib.redirect_stdout(io.StringIO()):  # it prints the server's URL
        vis = meshcat.Visualizer()
    try:
        yield vis
    finally:
        window = vis.window
        window.zmq_socket.close(linger=0)
        proc = window.server_proc
        if proc is not None:
            proc.kill()
            proc.wait()
            for stream in (proc.stdout, proc.stderr):
                if stream is not None:
                    stream.close()


def _track(name: str, jstype: str, times: np.ndarray, values: np.ndarray) -> Any:
    """A Meshcat animation track lowered to float32 arrays (three.js reads ``times``/``values`` directly)."""
    import umsgpack
    from meshcat.animation import AnimationTrack

    class _ArrayTrack(AnimationTrack):
        def lower(self):
            return {"name": "." + self.name, "type": self.jstype,
                    "times": umsgpack.Ext(0x17, np.asarray(self.frames, np.float32).tobytes()),
                    "values": umsgpack.Ext(0x17, np.asarray(self.values, np.float32).ravel().tobytes())}

    return _ArrayTrack(name, jstype, frames=list(times), values=values)


def _add_transforms(animation, vis, path: str, times: np.ndarray, transforms: np.ndarray) -> None:
    """Position and quaternion tracks at ``path`` from (K, 4, 4) transforms."""
    from meshcat.animation import AnimationClip

    quats = np.array([pin.Quaternion(T[:3, :3]).coeffs() for T in transforms])  # x, y, z, w: three.js order
    animation.clips[vis[path].path] = AnimationClip(tracks={
        "position": _track("position", "vector3", times, transforms[:, :3, 3]),
        "quaternion": _track("quaternion", "quaternion", times, quats),
    }, fps=1)


def _placements(model, vmodel, q: np.ndarray, tool_ids: list[int]):
    """Per sample: visual placements (G, K, 4, 4), joint origins (n_j, K, 3), tool frames (T, K, 4, 4)."""
    data, vdata = model.createData(), pin.GeometryData(vmodel)
    K = len(q)
    geoms = np.empty((vmodel.ngeoms, K, 4, 4))
    joints = np.empty((model.njoints - 1, K, 3))
    tools = np.empty((len(tool_ids), K, 4, 4))
    for k in range(K):
        pin.forwardKinematics(model, data, q[k])
        pin.updateFramePlacements(model, data)
        pin.updateGeometryPlacements(model, data, vmodel, vdata)
        for g, obj in enumerate(vmodel.geometryObjects):
            geoms[g, k] = vdata.oMg[g].homogeneous @ np.diag([*obj.meshScale, 1.0])
        for j in range(1, model.njoints):
            joints[j - 1, k] = data.oMi[j].translation
        for i, fid in enumerate(tool_ids):
            tools[i, k] = data.oMf[fid].homogeneous
    return geoms, joints, tools


def _extents(vmodel, geoms: np.ndarray) -> np.ndarray:
    """The corners (G·K·8, 3) of every visual object's bounding box at every sample [m, world]."""
    corners = []
    for g, obj in enumerate(vmodel.geometryObjects):
        obj.geometry.computeLocalAABB()
        box = obj.geometry.aabb_local
        lo, hi = np.asarray(box.min_, float), np.asarray(box.max_, float)
        local = np.array([[x, y, z, 1.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        corners.append(np.einsum("kij,cj->kci", geoms[g], local)[..., :3].reshape(-1, 3))
    return np.vstack(corners) if corners else np.zeros((0, 3))


def _targets(task: dict, tool_ids, tools: np.ndarray, x_d: np.ndarray) -> np.ndarray | None:
    """World position (K, 3) of the task's reference: x_d itself, or tool A's frame applied to it."""
    if x_d.shape[1] != 3:
        return None
    if task.get("type") == "RelativePositionTask" and len(tool_ids) == 2:
        A = tools[0]
        return A[:, :3, 3] + np.einsum("kij,kj->ki", A[:, :3, :3], x_d)
    return x_d


def _line(points: np.ndarray, colour: int):
    import meshcat.geometry as g

    return g.Line(g.PointsGeometry(np.asarray(points, dtype=np.float32).T), g.LineBasicMaterial(color=colour))


def _witness_clips(vis, animation, witnesses, times: np.ndarray, radius: float) -> None:
    """Per distance row: a magenta dot at each witness point of its pair, and the segment between them.

    The segment is a unit segment along z, placed and stretched per sample; all three shrink away
    while the row is inactive.
    """
    import re

    import meshcat.geometry as g
    from meshcat.animation import AnimationClip

    for w in witnesses:
        block = re.sub(r"[^A-Za-z0-9_-]+", "_", w.name)
        for r in range(w.p1.shape[1]):
            on = np.where(w.active[:, r], 1.0, 1e-3)  # (K,) three.js draws nothing visible at 1e-3
            for end, points in (("p1", w.p1[:, r]), ("p2", w.p2[:, r])):
                path = f"witness/{block}/row{r}_{end}"
                vis[path].set_object(g.Sphere(radius), g.MeshPhongMaterial(color=0xFF00FF))
                animation.clips[vis[path].path] = AnimationClip(tracks={
                    "position": _track("position", "vector3", times, points),
                    "scale": _track("scale", "vector3", times, np.repeat(on[:, None], 3, axis=1))}, fps=1)
            gap = w.p2[:, r] - w.p1[:, r]
            length = np.linalg.norm(gap, axis=1)
            z = np.array([0.0, 0.0, 1.0])
            turns = np.array([pin.Quaternion.FromTwoVectors(z, v if n > 1e-12 else z).coeffs()
                              for v, n in zip(gap, length, strict=True)])
            path = f"witness/{block}/row{r}_segment"
            vis[path].set_object(_line(np.array([[0.0, 0.0, 0.0], z]), 0xFF00FF))
            animation.clips[vis[path].path] = AnimationClip(tracks={
                "position": _track("position", "vector3", times, w.p1[:, r]),
                "quaternion": _track("quaternion", "quaternion", times, turns),
                "scale": _track("scale", "vector3", times, np.column_stack([on, on, np.maximum(length, 1e-6) * on]))},
                fps=1)


def _scene_html(model, vmodel, record: dict, frame, rows, t, q, configs, x_d, title: str,
                verdict: str | None, witnesses=(), witness_said=None) -> str:
    import meshcat.geometry as g
    from meshcat.animation import Animation, AnimationClip
    from pinocchio.visualize import MeshcatVisualizer

    task = record.get("task") or {}
    tool_names = [f for f in task.get("frames", []) if model.existFrame(f)]
    tool_ids = [model.getFrameId(f) for f in tool_names]
    geoms, joints, tools = _placements(model, vmodel, configs, tool_ids)
    lim = record.get("limits") or {}
    lower = np.array([np.nan if v is None else v for v in lim.get("lower", [None] * model.nv)], dtype=float)
    upper = np.array([np.nan if v is None else v for v in lim.get("upper", [None] * model.nv)], dtype=float)
    if lower.shape != (model.nv,) or upper.shape != (model.nv,):
        raise InputError(f"the run record's limits have {lower.size} entries; the robot has {model.nv} joints")
    colours = limit_colours(q, np.nan_to_num(lower, nan=-np.inf), np.nan_to_num(upper, nan=np.inf))
    times = t[rows] - t[rows][0]
    scale = 0.8 * max(0.5, float(np.ptp(joints.reshape(-1, 3), axis=0).max()) if joints.size else 1.0)
    joint_radius = max(0.05 * scale, 1.8 * LINK_RADIUS)  # wider than the links: the colour shows
    with _meshcat() as vis:
        viz = MeshcatVisualizer(model, pin.GeometryModel(), vmodel)
        viz.initViewer(viewer=vis)
        viz.loadViewerModel(rootNodeName="robot")
        animation = Animation(default_framerate=1)
        for obj_index, obj in enumerate(vmodel.geometryObjects):
            path = viz.getViewerNodeName(obj, pin.GeometryType.VISUAL)
            if obj.parentJoint == 0:  # fixed: one transform, no track
                vis[path].set_transform(geoms[obj_index, 0])
            else:
                _add_transforms(animation, vis, path, times, geoms[obj_index])
        for j in range(1, model.njoints):
            path = f"robot/joints/{model.names[j]}"
            vis[path].set_object(g.Sphere(joint_radius), g.MeshPhongMaterial(color=0x22BB22))
            node = vis[path]["<object>"]
            animation.clips[node.path] = AnimationClip(tracks={
                "material.color": _track("material.color", "color", times, colours[:, model.idx_vs[j]])}, fps=1)
            animation.clips[vis[path].path] = AnimationClip(tracks={  # a sphere: its position only
                "position": _track("position", "vector3", times, joints[j - 1])}, fps=1)
        for name, T in zip(tool_names, tools, strict=True):
            vis[f"robot/tools/{name}"].set_object(g.triad(0.12 * scale))
            _add_transforms(animation, vis, f"robot/tools/{name}", times, T)
            vis[f"paths/traced/{name}"].set_object(_line(T[:, :3, 3], 0xFF8C00))
        target = _targets(task, tool_ids, tools, x_d)
        if target is not None:
            vis["paths/reference"].set_object(_line(target, 0x1E64FF))
            vis["paths/target"].set_object(g.Sphere(0.012 * scale), g.MeshPhongMaterial(color=0x1E64FF))
            animation.clips[vis["paths/target"].path] = AnimationClip(tracks={
                "position": _track("position", "vector3", times, target)}, fps=1)
        for i, obstacle in enumerate(record.get("obstacles") or []):
            if obstacle.get("type") == "sphere":  # a workspace sphere to stay in: green; a keep-out ball: red
                path = f"obstacles/sphere{i}"
                inside = obstacle.get("side") == "in"
                vis[path].set_object(g.Sphere(float(obstacle["radius"])), g.MeshPhongMaterial(
                    color=0x22AA55 if inside else 0xDD2222, opacity=0.15 if inside else 0.35, transparent=True))
                vis[path].set_transform(pin.SE3(np.eye(3), np.asarray(obstacle["center"], float)).homogeneous)
            elif obstacle.get("type") == "plane":  # a thin square through `point`, normal to `normal`
                path = f"obstacles/plane{i}"
                normal = np.asarray(obstacle["normal"], float)
                rotation = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), normal).matrix()
                vis[path].set_object(g.Box([2 * scale, 2 * scale, 0.002]),
                                     g.MeshPhongMaterial(color=0xAA00FF, opacity=0.2, transparent=True))
                vis[path].set_transform(pin.SE3(rotation, np.asarray(obstacle["point"], float)).homogeneous)
        _witness_clips(vis, animation, witnesses, times, 0.016 * scale)
        vis.set_animation(animation, play=False, repetitions=1)
        html = vis.static_html()
    # framed on the robot over the run (joints, links' centres, tools) and the reference path
    shown = [joints.reshape(-1, 3), _extents(vmodel, geoms), tools[:, :, :3, 3].reshape(-1, 3)]
    payload = {"format": "redres-replay/2", "title": title, "rows": rows.tolist(),
               "t": t[rows].tolist(), "q": q.tolist(), "tools": tool_names, "run": record,
               "camera": framing(np.vstack(shown + ([target] if target is not None else []))),
               "worst": worst_moment(frame, rows), "verdict": verdict, "witness": witness_said or {}}
    legend = (f'<b>{html_lib.escape(title)}</b><br>joints: green → red within {LIMIT_BAND:.0%} of a limit · '
              f'<span style="color:#6f9cff">reference</span> · <span style="color:#ff8c00">tool path</span>'
              + (' · <span style="color:#ff6060">keep-out</span> / <span style="color:#60d090">keep-in</span> '
                 'spheres' if record.get("obstacles") else "")
              + (' · <span style="color:#ff40ff">nearest points</span> of the distance rows' if witnesses else ""))
    return finish_page(html, payload, title, legend, verdict)


def write_replay(frame, record: dict, robot, out: str | Path, *, title: str = "", fps: float = FPS,
                 verdict: str | None = None) -> Path:
    """Write the replay of one run log as a self-contained HTML file.

    Parameters
    ----------
    frame : the run log as a DataFrame (columns t, q1…qn, x1…xm, xd1…xdm;
        :meth:`~redres.simulate.SimulationLog.to_frame` or the run's CSV).
    record : the run's record (:func:`redres.replay.record.run_record`).
    robot : the run's :class:`~redres.kinematics.Robot` (``n`` must match the log).
    out : the HTML file (written atomically).
    title : the page's title ("study · method · seed"); fps : replayed samples per second of run time.
    verdict : the run's verdict shown on the timeline (e.g. "success", "violation"), or None.

    Returns
    -------
    The path written.

    Raises
    ------
    InputError
        A log without the t/q/x/xd columns, a robot whose joint count is not
        the log's, or geometry that cannot be built.
    """
    from .geometry import scene_models
    from .witness import witness_points

    columns = list(frame.columns)
    n = sum(1 for c in columns if c[:1] == "q" and c[1:].isdigit())
    m = sum(1 for c in columns if c[:1] == "x" and c[1:].isdigit())
    if "t" not in columns or n == 0:
        raise InputError(f"a run log needs the columns t and q1…qn; got {columns[:8]}…")
    if n != robot.n:
        raise InputError(f"the run log has {n} joint columns (q1…q{n}) but robot {robot.name!r} has {robot.n} "
                         "joints; give the run's robot (--robot NAME or --urdf PATH)")
    model, vmodel = scene_models(robot, record.get("geometry", "links"))
    t = frame["t"].to_numpy(dtype=float)
    rows = frame_rows(t, fps)
    pick = lambda prefix, k: frame[[f"{prefix}{i + 1}" for i in range(k)]].to_numpy(dtype=float)[rows]
    q = pick("q", n)
    x_d = pick("xd", m) if m and f"xd{m}" in columns else np.zeros((len(rows), 0))
    if not np.isfinite(q).all():
        raise InputError("the run log has non-finite joint values at the replayed samples")
    # the log holds one position per joint (a continuous joint's angle); Pinocchio wants configurations
    configs = q if robot.vector_space else np.array([robot.configuration(row) for row in q])
    witnesses, said = witness_points(robot, record, frame, rows, configs)
    html = _scene_html(model, vmodel, record, frame, rows, t, q, configs, x_d, title or Path(out).stem, verdict,
                       witnesses, said)
    return write_text(out, html)
