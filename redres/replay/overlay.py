"""What a replay page adds to Meshcat's static HTML: loading order, camera, title, timeline, ``#noui``.

Meshcat's export issues one asynchronous ``fetch`` per scene command and
puts the animation (a command of the scene's root) first; three.js then binds
the animation's tracks before the objects they animate exist, which logs
"THREE.PropertyBinding: Can not bind to objectName of node undefined" for
every material track (the joints' colours). :func:`finish_page` replays the
same commands one after another, the animation last, and then:

- points the camera at the run (:func:`framing`: the robot's link positions
  over the run and the reference path fill the view);
- titles the page (``<title>``) and shows a legend;
- adds a timeline always on screen: play/pause, a time slider, the run's
  verdict and a mark at its worst moment (:func:`worst_moment`);
- hides every overlay (legend, timeline, Meshcat's menu) when the URL ends
  in ``#noui`` (for screenshots).
"""

from __future__ import annotations

import base64
import html as html_lib
import json
import re

import numpy as np

__all__ = ["finish_page", "framing", "worst_moment", "FOV_DEG", "FILL"]

#: The replay camera's vertical field of view [deg] (Meshcat's default, 75°, distorts a close robot).
FOV_DEG = 35.0
#: Share of the view's height (and of its width at an aspect of 1.25) the framed points may span.
FILL = 0.85
_ASPECT = 1.25  # the narrowest width/height the framing keeps the points inside
_FETCH = re.compile(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)\s*'
                    r'\.then\(res => res\.arrayBuffer\(\)\)\s*'
                    r'\.then\(buffer => viewer\.handle_command_bytearray\(new Uint8Array\(buffer\)\)\);')


def framing(points: np.ndarray, fov_deg: float = FOV_DEG, fill: float = FILL) -> dict:
    """Camera position and target [m, world frame] and field of view [deg] that show every point of ``points`` (P, 3).

    The camera looks across the points' widest horizontal direction from 30°
    above, at the centre of their projection; its distance is the smallest at
    which every point lies within ``fill`` of the view's half-height (and
    half-width at an aspect of 1.25) for a vertical field of view ``fov_deg``.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    points = points[np.isfinite(points).all(axis=1)]
    if points.size == 0:
        return {"position": [3.0, 0.0, 1.0], "target": [0.0, 0.0, 0.0], "fov": fov_deg}
    centre = (points.min(axis=0) + points.max(axis=0)) / 2
    flat = points[:, :2] - centre[:2]
    # the horizontal direction of least spread faces the camera (the widest one runs across the view)
    _, vectors = np.linalg.eigh(flat.T @ flat + 1e-12 * np.eye(2))
    side = vectors[:, 0] if vectors[0, 0] != 0 or vectors[1, 0] != 0 else np.array([1.0, 0.0])
    side = side if side @ np.array([1.0, -0.35]) >= 0 else -side  # from the front (+x), slightly to the right
    elevation = np.radians(30.0)
    back = np.array([side[0] * np.cos(elevation), side[1] * np.cos(elevation), np.sin(elevation)])
    right = np.cross(-back, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, -back)
    rel = points - centre
    u, r = rel @ up, rel @ right
    centre = centre + up * (u.max() + u.min()) / 2 + right * (r.max() + r.min()) / 2  # the projection's centre
    rel = points - centre
    u, r, f = rel @ up, rel @ right, rel @ -back  # f: depth beyond the target
    tan = np.tan(np.radians(fov_deg) / 2) * fill
    distance = float(max(np.max(np.abs(u) / tan - f), np.max(np.abs(r) / (tan * _ASPECT) - f), 0.3))
    return {"position": (centre + distance * back).tolist(), "target": centre.tolist(), "fov": fov_deg}


def worst_moment(frame, rows: np.ndarray) -> dict | None:
    """The replayed sample where the run was worst; None when the log has neither margins nor a task.

    The sample of the smallest constraint margin, or without constraints of
    the largest task error ‖x_d − x‖.

    Returns ``{"index": i (into rows), "t": [s], "what": text}``.
    """
    margins = [c for c in frame.columns if str(c).startswith("margin:")]
    if margins:
        values = frame[margins].to_numpy(dtype=float)[rows]
        worst = np.where(np.isnan(values), -np.inf, values).min(axis=1)
        i = int(np.argmin(worst))
        row = margins[int(np.argmin(np.where(np.isnan(values[i]), -np.inf, values[i])))][len("margin:"):]
        return {"index": i, "t": float(frame["t"].to_numpy()[rows[i]]),
                "what": f"smallest margin {worst[i]:.3g} ({row})"}
    m = sum(1 for c in frame.columns if str(c)[:1] == "x" and str(c)[1:].isdigit())
    if m == 0 or f"xd{m}" not in frame.columns:
        return None
    x = frame[[f"x{j + 1}" for j in range(m)]].to_numpy(dtype=float)[rows]
    xd = frame[[f"xd{j + 1}" for j in range(m)]].to_numpy(dtype=float)[rows]
    error = np.linalg.norm(xd - x, axis=1)
    i = int(np.nanargmax(error)) if np.isfinite(error).any() else 0
    return {"index": i, "t": float(frame["t"].to_numpy()[rows[i]]), "what": f"largest error {error[i]:.3g} m"}


def _ordered_commands(html: str) -> tuple[str, list[str]]:
    """The page without Meshcat's fetch calls, and their blobs in order with the animation last."""
    import umsgpack

    blobs = _FETCH.findall(html)
    stripped = _FETCH.sub("", html)
    animation = [b for b in blobs if umsgpack.unpackb(base64.b64decode(b)).get("type") == "set_animation"]
    return stripped, [b for b in blobs if b not in animation] + animation


_STYLE = """<style>
#redres-legend{position:absolute;left:8px;top:8px;font:13px sans-serif;color:#fff;background:rgba(0,0,0,.55);
padding:6px 9px;border-radius:4px;pointer-events:none;max-width:60vw}
#redres-timeline{position:absolute;left:8px;right:8px;bottom:8px;display:flex;align-items:center;gap:8px;
font:13px sans-serif;color:#fff;background:rgba(0,0,0,.55);padding:6px 9px;border-radius:4px}
#redres-timeline button{font:14px sans-serif;min-width:64px}
#redres-track{position:relative;flex:1;height:28px}
#redres-slider{position:absolute;left:0;right:0;top:4px;width:100%;margin:0}
#redres-worst{position:absolute;top:-2px;width:0;height:0;border-left:6px solid transparent;
border-right:6px solid transparent;border-top:9px solid #ff3030;transform:translateX(-6px)}
.redres-verdict{padding:2px 6px;border-radius:3px;background:#555}
.redres-verdict.success{background:#1d7a33}.redres-verdict.bad{background:#b02020}
body.redres-noui #redres-legend,body.redres-noui #redres-timeline,body.redres-noui .dg{display:none!important}
</style>"""

_SCRIPT = """<script>
(function () {
  const data = JSON.parse(document.getElementById("redres-replay").textContent);
  const noui = () => document.body.classList.toggle("redres-noui", location.hash === "#noui");
  window.addEventListener("hashchange", noui); noui();
  const slider = document.getElementById("redres-slider"), play = document.getElementById("redres-play");
  const clock = document.getElementById("redres-time");
  function frame(cam) {  // Meshcat's world (z up) in three.js's (y up), where the camera lives
    const w = (p) => [p[0], p[2], -p[1]];
    viewer.camera.fov = cam.fov;
    viewer.camera.position.set(...w(cam.position));
    viewer.controls.target.set(...w(cam.target));
    viewer.controls.update(); viewer.set_dirty();
  }
  function show(t) { clock.textContent = "t = " + (t + data.t[0]).toFixed(2) + " s"; }
  window.redresReady = function () {
    const a = viewer.animator;
    a.play(); a.pause(); a.seek(0);  // actions running, the clock stopped: the slider can seek
    frame(data.camera);
    slider.max = a.duration; slider.step = a.duration / Math.max(1, data.rows.length - 1);
    if (data.worst) document.getElementById("redres-worst").style.left =
      (100 * (data.worst.t - data.t[0]) / Math.max(a.duration, 1e-9)) + "%";
    slider.addEventListener("input", () => { a.pause(); play.textContent = "play"; a.seek(+slider.value);
                                             show(+slider.value); });
    play.addEventListener("click", () => {
      if (a.playing) { a.pause(); play.textContent = "play"; return; }
      const t = +slider.value;
      a.reset(); a.seek(t >= a.duration ? 0 : t);  // reset: a clip clamped at its end runs again
      a.clock.start(); a.playing = true; play.textContent = "pause";
    });
    (function tick() {  // Meshcat pauses and rewinds at the end of the clip
      if (a.playing) { slider.value = a.time; show(a.time); } else if (play.textContent !== "play") {
        play.textContent = "play"; slider.value = a.time; show(a.time); }
      requestAnimationFrame(tick);
    })();
    show(0); document.body.dataset.redresReady = "1";
  };
})();
</script>"""


def finish_page(html: str, payload: dict, title: str, legend: str, verdict: str | None) -> str:
    """Meshcat's static HTML made a replay page (see the module docstring).

    ``payload`` (embedded as JSON, ``id="redres-replay"``) must hold ``rows``,
    ``t``, ``camera`` (:func:`framing`) and ``worst`` (:func:`worst_moment`);
    ``legend`` is HTML; ``verdict`` is shown on the timeline (e.g. "success").
    """
    stripped, blobs = _ordered_commands(html)
    loader = ("(async () => {\n" + "".join(
        f'await fetch("data:application/octet-binary;base64,{b}")\n'
        "    .then(res => res.arrayBuffer())\n"
        "    .then(buffer => viewer.handle_command_bytearray(new Uint8Array(buffer)));\n" for b in blobs)
        + "window.redresReady();\n})();\n")
    stripped = stripped.replace("<title>MeshCat</title>", f"<title>{html_lib.escape(title)}</title>", 1)
    worst = payload.get("worst")
    badge = "" if verdict is None else (
        f'<span class="redres-verdict {"success" if verdict == "success" else "bad"}">'
        f"{html_lib.escape(verdict)}</span>")
    mark = "" if worst is None else f' title="worst moment: {html_lib.escape(worst["what"])} at t = {worst["t"]:.2f} s"'
    timeline = (f'<div id="redres-timeline"><button id="redres-play">play</button>{badge}'
                f'<div id="redres-track"><div id="redres-worst"{mark}></div>'
                f'<input id="redres-slider" type="range" min="0" max="1" step="0.01" value="0"></div>'
                f'<span id="redres-time"></span>'
                + ("" if worst is None else f'<span>▼ worst: {html_lib.escape(worst["what"])} at '
                   f't = {worst["t"]:.2f} s</span>') + "</div>")
    data = json.dumps(payload, separators=(",", ":")).replace("</", "<\\/")
    extra = (f'{_STYLE}<div id="redres-legend">{legend}</div>{timeline}'
             f'<script type="application/json" id="redres-replay">{data}</script>{_SCRIPT}'
             f"<script>\n{loader}</script>")
    return stripped.replace("</body>", extra + "</body>", 1)
