"""Replays: self-contained HTML, frames and joint values from the log, FK matching the log's x."""

from __future__ import annotations

import base64
import json
import re
import subprocess

import numpy as np
import pandas as pd
import pinocchio as pin
import pytest
import umsgpack

from redres.cli import main
from redres.errors import InputError
from redres.replay import read_record, replay_csv, replay_run, robot_from_source
from redres.replay.viewer import frame_rows
from redres.run_files import read_run_log

BLOB = re.compile(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)')
FETCHING = re.compile(r"""(?:src|href)\s*=\s*["']?\s*(?:https?:)?//|fetch\(\s*["'`]\s*(?:https?:)?//|"""
                      r"""import\s*\(?\s*["'`]\s*(?:https?:)?//|url\(\s*["']?\s*(?:https?:)?//""", re.I)


@pytest.fixture(scope="module")
def table3(tmp_path_factory):
    from redres.report import write_study
    from redres.study import run_study
    from redres_studies.paper import STUDIES

    out = tmp_path_factory.mktemp("replay")
    write_study(run_study(STUDIES["table3"], ["vjwln"]), out)
    csv = out / "runs" / "table3" / "vjwln.parquet"  # the default format; replay_run reads both
    html = replay_run(csv, out / "vjwln.html")
    return csv, html


def _commands(text: str) -> list[dict]:
    return [umsgpack.unpackb(base64.b64decode(b)) for b in BLOB.findall(text)]


def _payload(text: str) -> dict:
    match = re.search(r'<script type="application/json" id="redres-replay">(.*?)</script>', text, re.S)
    assert match, "the replay's data block is missing"
    return json.loads(match.group(1))


def _track(commands: list[dict], path_end: str, name: str) -> tuple[np.ndarray, np.ndarray]:
    (anim,) = [c for c in commands if c["type"] == "set_animation"]
    for entry in anim["animations"]:
        if entry["path"].endswith(path_end):
            for track in entry["clip"]["tracks"]:
                if track["name"] == name:
                    times = np.frombuffer(track["times"].data, np.float32)
                    return times, np.frombuffer(track["values"].data, np.float32).reshape(times.size, -1)
    raise AssertionError(f"no track {name} at {path_end}")


def test_sidecar_beside_the_log_rebuilds_the_mounted_arm(table3):
    csv, _ = table3
    record = read_record(csv.with_suffix(".json"))
    assert record["robot"]["source"] == {"builder": "paper_arm", "side": "left"}
    assert record["task"]["frames"] == ["tool"] and record["geometry"] == "links"
    robot = robot_from_source(record["robot"]["source"])
    assert robot.n == 7 and len(record["limits"]["lower"]) == 7


def test_html_is_self_contained(table3):
    _, html = table3
    text = html.read_text(encoding="utf-8")
    assert "<script src" not in text.replace(" ", "")
    assert not FETCHING.search(text), FETCHING.search(text).group(0)
    fetched = re.findall(r"fetch\(\s*([\"'`])(.*?)\1", text)
    assert fetched and all(url.startswith("data:") for _, url in fetched)
    assert "MeshCat.Viewer" in text  # the viewer bundle itself is inline


def test_frames_and_joint_values_match_the_log(table3):
    csv, html = table3
    log = read_run_log(csv).frame
    data = _payload(html.read_text(encoding="utf-8"))
    rows = np.array(data["rows"])
    assert np.array_equal(rows, frame_rows(log["t"].to_numpy()))
    assert rows[0] == 0 and rows[-1] == len(log) - 1 and 200 <= len(rows) <= 300  # 10 s at 25 per second
    q = log[[f"q{j}" for j in range(1, 8)]].to_numpy()[rows]
    np.testing.assert_allclose(np.array(data["q"]), q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(data["t"], log["t"].to_numpy()[rows], atol=1e-12)
    times, _ = _track(_commands(html.read_text(encoding="utf-8")), "tools/tool", ".position")
    assert times.size == rows.size


def test_embedded_tool_frame_matches_the_logged_positions(table3):
    csv, html = table3
    log = read_run_log(csv).frame
    text = html.read_text(encoding="utf-8")
    rows = np.array(_payload(text)["rows"])
    commands = _commands(text)
    _, position = _track(commands, "tools/tool", ".position")
    _, quaternion = _track(commands, "tools/tool", ".quaternion")
    x = log[["x1", "x2", "x3"]].to_numpy()[rows]
    sample = np.linspace(0, rows.size - 1, 25).astype(int)
    np.testing.assert_allclose(position[sample], x[sample], rtol=0, atol=1e-6)
    # the orientation is the tool frame's, from an independent FK of the logged q
    robot = robot_from_source({"builder": "paper_arm", "side": "left"})
    fid = robot.frame_id("tool")
    for k in sample[::5]:
        robot.update(log[[f"q{j}" for j in range(1, 8)]].to_numpy()[rows[k]], np.zeros(7))
        expected = pin.Quaternion(robot.frame_rotation(fid)).coeffs()
        assert min(np.abs(quaternion[k] - expected).max(), np.abs(quaternion[k] + expected).max()) < 1e-6
    # the arm stands on its Baxter mount: the first joint sits at the mount's translation
    _, joint1 = _track(commands, "joints/joint1", ".position")
    np.testing.assert_allclose(joint1[0], [0.064, 0.259, 0.130], atol=1e-6)


def test_ten_second_run_is_under_5_mb(table3):
    csv, html = table3
    assert read_run_log(csv).frame["t"].iloc[-1] == pytest.approx(10.0)
    assert html.stat().st_size < 5e6


def test_no_meshcat_server_left_running(table3):
    out = subprocess.run(["ps", "-eo", "args"], capture_output=True, text=True).stdout
    assert "meshcat.servers.zmqserver" not in out


def test_joint_colour_turns_red_at_a_limit():
    from redres.replay.viewer import limit_colours

    c = limit_colours(np.array([[0.0, 0.95, 1.0]]), np.full(3, -1.0), np.full(3, 1.0))[0]
    assert c[0, 1] > c[0, 0]  # far from both limits: green
    assert c[2, 0] > 0.9 and c[2, 1] < 0.15  # at the limit: red
    assert c[0, 1] > c[1, 1] > c[2, 1] and c[0, 0] < c[1, 0]  # through yellow: green fades, red grows
    free = limit_colours(np.array([[3.0]]), np.full(1, -np.inf), np.full(1, np.inf))[0, 0]
    np.testing.assert_allclose(free, c[0])  # no limits: green, like a joint far from its limits


def test_a_model_without_limits_records_none():
    from redres.replay import run_record
    from redres.robots import paper_dual_arm

    limits = run_record(paper_dual_arm())["limits"]  # Pinocchio's ±DBL_MAX
    assert limits["lower"] == [None] * 14 and limits["upper"] == [None] * 14


def test_cli_replay_and_bad_input(table3, tmp_path, capsys):
    csv, _ = table3
    out = tmp_path / "r.html"
    assert main(["replay", str(csv), "--out", str(out)]) == 0 and out.stat().st_size > 0
    assert main(["replay", str(csv), "--robot", "paper_dual_arm", "--out", str(tmp_path / "x.html")]) == 2
    assert "14 joints" in capsys.readouterr().err
    assert main(["replay", str(csv), "--robot", "nope"]) == 2
    assert main(["replay", str(csv), "--out", str(tmp_path / "x.png")]) == 2
    assert main(["replay", str(tmp_path / "missing.csv")]) == 2
    assert main(["replay", str(tmp_path / "missing.parquet")]) == 2
    assert not (tmp_path / "x.html").exists()


def test_table3_run_logs_take_at_most_15_mb_and_replay_reads_them(reproduced, tmp_path):
    logs = sorted((reproduced / "runs" / "table3").glob("*.parquet"))
    assert len(logs) >= 10 and not list((reproduced / "runs" / "table3").glob("*.csv"))
    assert sum(p.stat().st_size for p in logs) <= 15e6
    out = tmp_path / "ln.html"
    assert main(["replay", str(reproduced / "runs" / "table3" / "ln.parquet"), "--out", str(out)]) == 0
    assert out.stat().st_size > 0


def test_log_without_record_needs_a_robot(table3, tmp_path):
    csv, _ = table3
    bare = tmp_path / "bare.parquet"
    bare.write_bytes(csv.read_bytes())
    with pytest.raises(InputError, match="does not exist"):
        replay_csv(bare)
    path = replay_csv(bare, robot=robot_from_source({"builder": "paper_arm", "side": "left"}))
    assert path.suffix == ".html"


def test_urdf_robot_with_locked_fingers(tmp_path):
    from redres.replay import replay_log
    from redres.robots import example_robot, lock_joints
    from redres.simulate import SimulationLog

    robot = lock_joints(example_robot("panda"), ["panda_finger_joint1", "panda_finger_joint2"])
    assert robot.n == 7 and robot.source["locked"] == ["panda_finger_joint1", "panda_finger_joint2"]
    rebuilt = robot_from_source(robot.source)
    assert rebuilt.joint_names == robot.joint_names
    K = 10001  # a 10 s run at 1 kHz
    q = np.linspace(np.zeros(7), np.full(7, 0.3), K)
    x = np.array([robot.forward_position(qk, "panda_hand_tcp") for qk in q])
    nan = np.full((K, 0), np.nan)
    log = SimulationLog(t=np.linspace(0, 10, K), q=q, dq=q * 0, ddq=q * 0, x=x, x_d=x, margins=nan, c=nan,
                        tau=nan, step_time=np.zeros(K))
    from redres.replay import run_record
    from redres.tasks import FramePositionTask

    log.run = run_record(robot, FramePositionTask(robot, "panda_hand_tcp"))
    html = replay_log(log, tmp_path / "panda.html")
    text = html.read_text(encoding="utf-8")
    assert html.stat().st_size < 5e6 and not FETCHING.search(text)
    _, position = _track(_commands(text), "tools/panda_hand_tcp", ".position")
    np.testing.assert_allclose(position, x[_payload(text)["rows"]], atol=1e-6)
    meshes = [c for c in _commands(text) if c["type"] == "set_object" and "/visuals/" in c["path"]]
    assert len({c["path"] for c in meshes}) == len(meshes) > 5  # each visual mesh once


def test_campaign_replays_each_methods_worst_runs(tmp_path, capsys):
    from redres_studies.campaign import run_campaign
    from redres_studies.campaign.worker import run_log_path

    assert main(["campaign", "--replay-worst", "-1", "--out", str(tmp_path / "bad")]) == 2
    assert "replay_worst" in capsys.readouterr().err
    result = run_campaign(tmp_path, families=["case1"], seeds=3, methods=["ln", "vjwln"], duration=0.2,
                          workers=1, save_runs=True, replay_worst=1)
    runs = result.runs
    report = (tmp_path / "CAMPAIGN.md").read_text(encoding="utf-8")
    for method in ("ln", "vjwln"):
        mine = runs[runs["method"] == method].sort_values(["max_violation", "iae"], ascending=False)
        worst = mine.iloc[0]
        key = (worst["family"], worst["robot"], int(worst["seed"]), method, "exact", "{}")
        html = tmp_path / "replays" / method / f"{key[0]}_{key[1]}_{key[2]}.html"
        assert html.is_file() and f"(replays/{method}/{html.name})" in report
        assert len(list((tmp_path / "replays" / method).glob("*.html"))) == 1
        saved = read_run_log(run_log_path(tmp_path, key)).frame  # the campaign's own log of that run
        data = _payload(html.read_text(encoding="utf-8"))
        q = saved[[f"q{j}" for j in range(1, 8)]].to_numpy()[np.array(data["rows"])]
        np.testing.assert_allclose(np.array(data["q"]), q, rtol=0, atol=0)  # Parquet: the doubles
        assert read_record(run_log_path(tmp_path, key).with_suffix(".json"))["robot"]["n"] == 7


# Loads the page's inline Meshcat bundle under DOM stubs, decodes the page's commands with the
# bundle's own msgpack and plays the tool's clip with its three.js: where the viewer puts the tool.
PLAY_JS = r"""
const fs = require('fs');
const html = fs.readFileSync(process.argv[2], 'utf8');
const stub = () => new Proxy(function(){}, {get: (t, k) => k === Symbol.toPrimitive ? () => 0 : stub(),
                                            apply: () => stub(), construct: () => stub()});
Object.assign(globalThis, {window: globalThis, self: globalThis, document: stub(),
  navigator: {userAgent: 'node', platform: 'linux', vendor: '', language: 'en'}, Worker: function(){},
  Blob: function(){}, URL: {createObjectURL: () => ''}, XMLHttpRequest: function(){}});
for (const n of ['HTMLCanvasElement', 'HTMLImageElement', 'HTMLVideoElement', 'ImageBitmap', 'OffscreenCanvas',
                 'HTMLElement', 'Element', 'Node', 'WebGL2RenderingContext', 'WebGLRenderingContext', 'Image'])
  globalThis[n] = function(){};
(0, eval)(html.match(/<script>([\s\S]*?)<\/script>/)[1]);
const THREE = MeshCat.THREE, cmds = [];
for (const m of html.matchAll(/fetch\("data:application\/octet-binary;base64,([A-Za-z0-9+\/=]+)"\)/g))
  MeshCat.Viewer.prototype.handle_command_bytearray.call({handle_command: c => cmds.push(c)},
                                                         new Uint8Array(Buffer.from(m[1], 'base64')));
const anim = cmds.find(c => c.type === 'set_animation').animations.find(a => a.path.endsWith('/tools/tool'));
const clip = THREE.AnimationClip.parse(anim.clip), tool = new THREE.Group(), mixer = new THREE.AnimationMixer(tool);
const action = mixer.clipAction(clip);  // as Meshcat's player sets it up: once, held at the end
action.clampWhenFinished = true; action.setLoop(THREE.LoopRepeat, 1); action.play();
const out = [];
for (const t of JSON.parse(process.argv[3])) { mixer.setTime(t); out.push(tool.position.toArray()); }
console.log(JSON.stringify({duration: clip.duration, positions: out}));
"""


def test_the_viewers_three_js_puts_the_tool_at_the_logged_positions(table3, tmp_path):
    import shutil

    node = shutil.which("node")
    if node is None:
        pytest.skip("node is not installed")
    csv, html = table3
    log = read_run_log(csv).frame
    rows = np.array(_payload(html.read_text(encoding="utf-8"))["rows"])
    sample = rows[np.linspace(0, rows.size - 1, 9).astype(int)]
    script = tmp_path / "play.js"
    script.write_text(PLAY_JS)
    times = log["t"].to_numpy()[sample]
    done = subprocess.run([node, str(script), str(html), json.dumps(times.tolist())],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    played = json.loads(done.stdout.strip().splitlines()[-1])
    assert played["duration"] == pytest.approx(log["t"].iloc[-1], abs=1e-6)
    np.testing.assert_allclose(played["positions"], log[["x1", "x2", "x3"]].to_numpy()[sample], atol=1e-6)


def test_reproduce_and_campaign_take_the_replay_options():
    from redres.cli import build_parser

    parser, _ = build_parser()
    assert parser.parse_args(["reproduce", "--no-replays"]).no_replays is True
    assert parser.parse_args(["reproduce"]).no_replays is False
    assert parser.parse_args(["campaign", "--replay-worst", "3"]).replay_worst == 3


def test_kinova_replay_rebuilds_configurations_from_the_logged_angles(tmp_path):
    """Continuous joints: the CSV holds angles (its '#' line says so); the replay's tool is the log's x."""
    import redres
    from redres.report import write_study
    from redres.study import MethodSpec, Scenario, ScenarioInstance, Study, run_study

    def build():
        robot = redres.example_robot("kinova")
        task = redres.FramePositionTask(robot, "j2s6s200_end_effector")
        q0 = [3.1, 2.5, 2.0, -3.1, 3.0, 0.1]  # joints 1 and 4 near ±π: the logged angles wrap
        lo, hi = robot.position_limits()
        limits = [redres.JointPositionLimits(lo, hi)]
        return ScenarioInstance(robot, task, redres.QuinticCircle.through(task.value(q0), 0.05, duration=0.4),
                                limits, q0, dq0=[0.5, 0, 0, -0.5, 0, 0])

    write_study(run_study(Study("kinova", "Kinova", Scenario("kinova", "Kinova", build), (MethodSpec("ln", "ln"),))),
                tmp_path, run_format="csv")
    csv = tmp_path / "runs" / "kinova" / "ln.csv"
    assert csv.read_text().startswith("# q1, q4, q6: continuous joints")
    html = replay_csv(csv, tmp_path / "kinova.html")
    text = html.read_text(encoding="utf-8")
    log = pd.read_csv(csv, comment="#")
    rows = np.array(_payload(text)["rows"])
    _, position = _track(_commands(text), "tools/j2s6s200_end_effector", ".position")
    np.testing.assert_allclose(position, log[["x1", "x2", "x3"]].to_numpy()[rows], atol=1e-6)
    record = read_record(csv.with_suffix(".json"))
    assert record["limits"]["lower"][0] is None and record["limits"]["lower"][1] is not None
    # angles that wrap through ±π replay as the configurations they stand for (FK via pin.integrate)
    from redres.replay import replay_log
    from redres.simulate import SimulationLog

    robot = redres.example_robot("kinova")
    K = 201
    turning = np.linspace([3.0, 2.5, 2.0, -3.0, 3.0, 0.0], [3.4, 2.5, 2.0, -3.4, 3.0, 0.2], K)
    fid = robot.frame_id("j2s6s200_end_effector")
    x = []
    for angles in turning:
        q = pin.integrate(robot.model, pin.neutral(robot.model), angles)
        pin.framesForwardKinematics(robot.model, robot.data, q)
        x.append(robot.data.oMf[fid].translation.copy())
    wrapped = np.arctan2(np.sin(turning), np.cos(turning))
    none = np.full((K, 0), np.nan)
    synthetic = SimulationLog(t=np.linspace(0, 2, K), q=wrapped, dq=wrapped * 0, ddq=wrapped * 0, x=np.array(x),
                              x_d=np.array(x), margins=none, c=none, tau=none, step_time=np.zeros(K))
    synthetic.run = read_record(csv.with_suffix(".json"))
    text = replay_log(synthetic, tmp_path / "turning.html").read_text(encoding="utf-8")
    rows = np.array(_payload(text)["rows"])
    _, position = _track(_commands(text), "tools/j2s6s200_end_effector", ".position")
    np.testing.assert_allclose(position, np.array(x)[rows], atol=1e-6)


def test_framing_keeps_every_point_in_view_and_fills_it():
    """Projected by an independent pinhole camera (looking at the target, z up), the points lie within
    FILL of the half-height (and of the half-width at aspect 1.25), and touch that bound on one side."""
    from redres.replay.overlay import FILL, FOV_DEG, framing

    rng = np.random.default_rng(3)
    for scale, shift in [([0.5, 0.3, 0.4], [0.4, 0.0, 0.3]), ([0.1, 1.0, 0.05], [0.0, -2.0, 1.0]),
                         ([0.2, 0.2, 1.5], [1.0, 1.0, 0.0])]:
        points = rng.normal(size=(300, 3)) * scale + shift
        camera = framing(points)
        eye, target = np.array(camera["position"]), np.array(camera["target"])
        forward = (target - eye) / np.linalg.norm(target - eye)
        right = np.cross(forward, [0.0, 0.0, 1.0])
        right /= np.linalg.norm(right)
        up = np.cross(right, forward)
        depth = (points - eye) @ forward
        tan = np.tan(np.radians(camera["fov"]) / 2)
        vertical, horizontal = np.abs((points - eye) @ up) / depth / tan, np.abs((points - eye) @ right) / depth / tan
        assert camera["fov"] == FOV_DEG and (depth > 0).all()
        assert vertical.max() <= FILL + 1e-9 and horizontal.max() <= 1.25 * FILL + 1e-9
        assert max(vertical.max() / FILL, horizontal.max() / (1.25 * FILL)) == pytest.approx(1.0, abs=1e-6)


def test_worst_moment_is_the_smallest_margin_or_the_largest_error():
    from redres.replay.overlay import worst_moment

    t = np.linspace(0, 1, 11)
    frame = pd.DataFrame({"t": t, "x1": t * 0, "xd1": np.sin(3 * t), "margin:a": 1 - t, "margin:b": 0.5 + 0 * t})
    rows = np.arange(11)
    worst = worst_moment(frame, rows)
    assert worst["index"] == 10 and worst["t"] == 1.0 and "(a)" in worst["what"]
    worst = worst_moment(frame.drop(columns=["margin:a", "margin:b"]), rows)
    assert worst["index"] == int(np.argmax(np.abs(np.sin(3 * t))))
    assert worst_moment(frame[["t"]], rows) is None


def test_the_page_runs_the_animation_last_titled_with_its_timeline(table3):
    _, html = table3
    text = html.read_text(encoding="utf-8")
    types = [c["type"] for c in _commands(text)]
    assert types[-1] == "set_animation" and types.count("set_animation") == 1  # after every object it animates
    assert "<title>table3 · vjwln</title>" in text  # replay_run's default: study · method
    for element in ('id="redres-play"', 'id="redres-slider"', 'id="redres-worst"', "redres-noui"):
        assert element in text
    data = _payload(text)
    assert data["worst"]["what"].startswith("smallest margin") and data["verdict"] is None
    assert {"position", "target", "fov"} <= set(data["camera"])


@pytest.fixture(scope="module")
def case3(tmp_path_factory):
    """Case III's vjwln run (a ball on the elbow's path, one distance row), written and replayed."""
    from redres.report import write_study
    from redres.study import run_study
    from redres_studies.paper.case3 import STUDIES

    out = tmp_path_factory.mktemp("case3")
    write_study(run_study(STUDIES["case3"], ["vjwln"]), out)
    log = out / "runs" / "case3" / "vjwln.parquet"
    return log, replay_run(log, out / "vjwln.html")


def test_the_distance_rows_witness_points_are_the_nearest_points_of_the_logged_distance(case3):
    log, html = case3
    text = html.read_text()
    payload = _payload(text)
    assert payload["witness"] == {"distance[arm-ball]": "drawn"}
    commands = _commands(text)
    times, p1 = _track(commands, "witness/distance_arm-ball_/row0_p1", ".position")
    _, p2 = _track(commands, "witness/distance_arm-ball_/row0_p2", ".position")
    _, shown = _track(commands, "witness/distance_arm-ball_/row0_p1", ".scale")
    record = payload["run"]
    (block,) = [c for c in record["constraints"] if c["type"] == "DistanceConstraint"]
    (ball,) = [o for o in record["obstacles"] if o["name"] == "ball"]
    frame = read_run_log(log).frame
    margin = frame["margin:distance[arm-ball][0]"].to_numpy()[payload["rows"]]
    active = shown[:, 0] > 0.5
    assert active.any()  # the ball is within the activation distance (on this path, at every sample)
    # |p2 − p1| is the logged distance (margin + d_safe), and p2 lies on the ball's surface (float32 tracks)
    np.testing.assert_allclose(np.linalg.norm(p2 - p1, axis=1)[active], (margin + block["d_safe"])[active],
                               atol=1e-5)
    np.testing.assert_allclose(np.linalg.norm(p2[active] - np.asarray(ball["center"]), axis=1), ball["radius"],
                               atol=1e-5)
    np.testing.assert_allclose(margin[~active], block["activation"] - block["d_safe"])  # inactive: none here


def test_a_geometry_the_record_cannot_rebuild_draws_no_witness_points(case3):
    from redres.replay.witness import witness_points

    log, _ = case3
    run = read_run_log(log)
    robot = robot_from_source(run.record["robot"]["source"])
    rows = frame_rows(run.frame["t"].to_numpy())
    configs = run.frame[[f"q{i + 1}" for i in range(robot.n)]].to_numpy()[rows]
    drawn, said = witness_points(robot, run.record, run.frame, rows, configs)
    assert len(drawn) == 1 and said == {"distance[arm-ball]": "drawn"}
    moved = json.loads(json.dumps(run.record))
    for o in moved["obstacles"]:
        o["center"][2] += 1e-3  # the ball 1 mm from where the run had it
    drawn, said = witness_points(robot, moved, run.frame, rows, configs)
    assert drawn == [] and "differs from the logged margin" in said["distance[arm-ball]"]
    for c in moved["constraints"]:
        if c["type"] == "DistanceConstraint":
            c["pairs"][0][0] = "a_mesh"
    _, said = witness_points(robot, moved, run.frame, rows, configs)
    assert "['a_mesh'] are not link capsules or balls" in said["distance[arm-ball]"]
