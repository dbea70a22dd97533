"""Families are plugins: one defined in an outside package, registered only through the
``redres.families`` entry point, is listed and runs; the CLI's help lists exactly the registries."""

import os
import re
import subprocess
import sys
import textwrap

import pytest

import redres
import redres.family
from redres.errors import FamilyUnavailableError, InputError, UnknownFamilyError
from redres.replay.record import BUILT_IN_ROBOTS
from redres.resolver import available_resolvers
from redres.study import MethodSpec, run_method

OUTSIDE = textwrap.dedent('''
    """A family of an outside package: the paper's arm on a small random circle."""
    import numpy as np

    from redres import Family, JointPositionLimits, FramePositionTask, QuinticCircle
    from redres.robots import paper_arm
    from redres.study import ScenarioInstance

    Q0 = np.array([0.25, -0.55, 0.35, 1.25, -0.40, 0.85, 0.20])


    def _draw(rng, robot):
        arm = paper_arm("left")
        q0 = Q0 + rng.uniform(-0.05, 0.05, 7)
        task = FramePositionTask(arm, "tool")
        trajectory = QuinticCircle.through(task.value(q0), rng.uniform(0.01, 0.03), duration=0.2)
        return ScenarioInstance(arm, task, trajectory, [JointPositionLimits(-3.0, 3.0)], q0)


    FAMILY = Family("outside-ring", _draw, "an outside package's family", ("paper-arm",))
    ''')


def _outside_package(root):
    root.mkdir(parents=True)
    (root / "outside_family.py").write_text(OUTSIDE, encoding="utf-8")
    info = root / "outside_family-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: outside-family\nVersion: 0.1\n", encoding="utf-8")
    (info / "entry_points.txt").write_text("[redres.families]\noutside-ring = outside_family:FAMILY\n",
                                           encoding="utf-8")
    return root


@pytest.fixture
def outside(tmp_path, monkeypatch):
    root = _outside_package(tmp_path / "site")
    monkeypatch.syspath_prepend(str(root))
    monkeypatch.setattr(redres.family, "_loaded", None)  # read the entry points again
    return root


def _env(root):
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(root), os.environ.get("PYTHONPATH", "")])}


def test_an_outside_family_is_listed_and_runs(outside):
    families = redres.available_families()
    assert "outside-ring" in families and families["outside-ring"].description == "an outside package's family"
    inst, params = redres.family.get_family("outside-ring").build(3)
    assert params["radius"] > 0
    _, status, message = run_method(lambda: inst, MethodSpec("ln", "ln"))
    assert status == "completed", message


def test_an_outside_family_is_in_the_campaign_help_and_a_campaign_runs_it(outside, tmp_path):
    env = _env(outside)
    out = subprocess.run([sys.executable, "-m", "redres", "campaign", "--help"], capture_output=True, text=True,
                         env=env, check=True).stdout
    assert "outside-ring" in out
    run = subprocess.run([sys.executable, "-m", "redres", "campaign", "--family", "outside-ring", "--seeds", "2",
                          "--method", "ln", "--workers", "1", "--no-progress", "--out", str(tmp_path / "c")],
                         capture_output=True, text=True, env=env, timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    import pandas as pd

    runs = pd.read_parquet(tmp_path / "c" / "runs.parquet")
    assert runs["family"].tolist() == ["outside-ring"] * 2 and set(runs["status"]) == {"completed"}


def test_a_scenario_is_a_family_at_one_seed():
    family = redres.family.get_family("case1")
    scenario = family.scenario(4)
    assert scenario.settings["seed"] == 4 and scenario.settings["family"] == "case1"
    a, b = scenario.build(), family.build(4)[0]
    assert (a.q0 == b.q0).all()


def test_bad_family_plugins_and_names_are_refused(tmp_path, monkeypatch):
    root = tmp_path / "bad"
    root.mkdir()
    (root / "bad_family.py").write_text("FAMILY = 42\n", encoding="utf-8")
    info = root / "bad_family-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: bad-family\nVersion: 0.1\n", encoding="utf-8")
    (info / "entry_points.txt").write_text("[redres.families]\nbad = bad_family:FAMILY\n", encoding="utf-8")
    monkeypatch.syspath_prepend(str(root))
    monkeypatch.setattr(redres.family, "_loaded", None)
    with pytest.raises(FamilyUnavailableError, match="'bad' .bad_family:FAMILY. .* not a redres.Family"):
        redres.available_families()



def test_unknown_family_names_and_non_families_are_refused():
    with pytest.raises(UnknownFamilyError, match="'nope' is not a known scenario family .available: .*case1"):
        redres.family.get_family("nope")
    with pytest.raises(InputError, match="takes a redres.Family"):
        redres.register_family("case1")


def _help(*args):
    out = subprocess.run([sys.executable, "-m", "redres", *args, "--help"], capture_output=True, text=True,
                         check=True).stdout
    return " ".join(out.split())


def _listed(text, start, end):
    match = re.search(re.escape(start) + r"(.*?)" + re.escape(end), text)
    assert match, f"{start!r} … {end!r} not in the help"
    return [name.strip() for name in match.group(1).split(",")]


def test_the_campaign_help_lists_exactly_the_registered_families_robots_and_methods():
    from redres_studies.campaign.methods import DEFAULT_METHOD_IDS, catalogue

    text = _help("campaign")
    families = redres.available_families()
    assert _listed(text, "(entry points redres.families): ", " (default: case1)") == list(families)
    robots = _listed(text, "robots for the families that take several (", "; default")
    assert robots == [f"{n}: {' '.join(f.robots)}" for n, f in families.items() if len(f.robots) > 1]
    assert _listed(text, "method ids: ", ", or any registered resolver") == list(catalogue())
    assert _listed(text, "or any registered resolver: ", " (default") == available_resolvers()
    assert _listed(text, "every installed one of ", ")") == list(DEFAULT_METHOD_IDS)


def test_the_replay_help_lists_exactly_the_built_in_robots():
    text = _help("replay")
    assert _listed(text, "instead of the run record's (", ")") == list(BUILT_IN_ROBOTS)
    assert "kinova" in BUILT_IN_ROBOTS
