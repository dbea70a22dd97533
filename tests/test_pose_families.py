"""The pose campaign families: the draws of their position twins, a pose task, the orientation IAE reported."""

import json

import numpy as np
import pinocchio as pin
import pytest

from redres.tasks import FramePoseTask
from redres_studies.campaign import families as fam
from redres_studies.campaign.report import display_table
from redres_studies.campaign.stats import summarize


@pytest.mark.parametrize("pose, position, robot", [("case1-pose", "case1", None), ("urdf-pose", "urdf", "panda"),
                                                   ("urdf-pose", "urdf", "xarm7")])
def test_pose_families_share_their_twins_draws_and_hold_the_start_orientation(pose, position, robot):
    for seed in (0, 3):
        a, pa = fam.get_family(pose).build(seed, robot)
        b, pb = fam.get_family(position).build(seed, robot)
        np.testing.assert_array_equal(a.q0, b.q0)
        assert pa == pb  # radius, duration and plane included
        assert isinstance(a.task, FramePoseTask) and a.trajectory.dim == 6 and a.robot.n == 7
        x0 = a.task.value(a.q0)
        for t in (0.0, 0.4 * pa["duration"], pa["duration"]):
            x_d, dx_d, _ = a.trajectory(t)
            np.testing.assert_array_equal(x_d[:3], b.trajectory(t)[0])  # the same circle
            np.testing.assert_allclose(pin.exp3(x_d[3:]), pin.exp3(x0[3:]), atol=1e-12)  # orientation held
            np.testing.assert_array_equal(dx_d[3:], 0.0)
        np.testing.assert_allclose(a.trajectory(0.0)[0], x0, atol=1e-12)
        assert json.loads(pa["q0"]) == a.q0.tolist()


@pytest.fixture(scope="module")
def small_campaign(tmp_path_factory):
    from redres_studies.campaign.runner import run_campaign

    out = tmp_path_factory.mktemp("pose-campaign")
    return run_campaign(out, families=["case1-pose", "case1"], seeds=1, methods=["ln", "vjwln"], duration=0.3,
                        workers=1, report=False)


def test_a_pose_campaign_reports_the_orientation_iae_apart(small_campaign):
    runs = small_campaign.runs
    pose = runs[runs["family"] == "case1-pose"]
    position = runs[runs["family"] == "case1"]
    assert (pose["status"] == "completed").all(), pose["error"].tolist()
    assert pose["iae_orientation"].notna().all() and (pose["iae_orientation"] >= 0).all()
    assert position["iae_orientation"].isna().all()
    summary = summarize(runs)
    table = display_table(summary)
    assert "IAE orient. median [rad·s]" in table.columns
    cells = table.set_index(["family", "method"])["IAE orient. median [rad·s]"]
    assert cells[("case1", "ln")] == "—" and cells[("case1-pose", "ln")] != "—"
    # a position-only campaign keeps its columns
    assert "IAE orient. median [rad·s]" not in display_table(summarize(position)).columns
