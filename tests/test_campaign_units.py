"""Campaign building blocks without Dask: families, methods, seeds, statistics, the store, Ctrl-C."""

import json
import os
import signal
import sys
import threading
import time

import numpy as np
import pandas as pd
import pytest

from redres.errors import InputError, UnknownNameError
from redres.interrupt import DeferredInterrupt
from redres.study import ScenarioInstance, run_method
from redres_studies import paper_families
from redres_studies.campaign import families as fam
from redres_studies.campaign import runner
from redres_studies.campaign.methods import catalogue, default_methods, parse_method, resolve_methods
from redres_studies.campaign.runner import _family_robots, default_batch_size, parse_seeds, plan_runs
from redres_studies.campaign.stats import (
    mcnemar_exact,
    outcome,
    paired_comparison,
    summarize,
    unsolved_scenarios,
    wilson_interval,
)
from redres_studies.campaign.store import CampaignStore, merge_settings
from redres_studies.paper import DQ_MAX, Q_MAX, Q_MIN

# --- families ------------------------------------------------------------------


@pytest.mark.parametrize("name,robot", [("case1", None), ("case1-vel", None), ("case1-fast", None), ("dual-arm", None),
                                        ("urdf", "panda"), ("urdf", "xarm7")])
def test_families_are_deterministic_and_seed_dependent(name, robot):
    family = fam.get_family(name)
    a, pa = family.build(7, robot)
    b, pb = family.build(7, robot)
    c, pc = family.build(8, robot)
    assert pa == pb and pa != pc
    np.testing.assert_array_equal(a.q0, b.q0)
    for t in (0.0, 1.3, pa["duration"]):
        np.testing.assert_array_equal(a.trajectory(t)[0], b.trajectory(t)[0])
    assert a.robot is not b.robot  # a fresh instance per build
    assert isinstance(a, ScenarioInstance) and a.dt == 1e-3
    assert a.robot.n == (14 if name == "dual-arm" else 7)
    assert family.ranges and family.description  # documented


def test_no_global_random_state_is_used():
    np.random.seed(1)
    first = fam.get_family("case1").build(3)[1]
    np.random.seed(2)
    np.random.random(10)
    assert fam.get_family("case1").build(3)[1] == first


def test_case1_draws_lie_in_their_documented_ranges():
    family = fam.get_family("case1")
    for seed in range(30):
        inst, p = family.build(seed)
        assert np.all(inst.q0 >= Q_MIN + fam.START_MARGIN) and np.all(inst.q0 <= Q_MAX - fam.START_MARGIN)
        assert paper_families.CASE1_RADIUS[0] <= p["radius"] <= paper_families.CASE1_RADIUS[1]
        assert paper_families.CASE1_DURATION[0] <= p["duration"] <= paper_families.CASE1_DURATION[1]
        u, w = np.array(json.loads(p["plane_u"])), np.array(json.loads(p["plane_w"]))
        np.testing.assert_allclose([u @ u, w @ w, u @ w], [1, 1, 0], atol=1e-12)
        # the circle starts at the start's tool position
        np.testing.assert_allclose(inst.trajectory(0.0)[0], inst.task.value(inst.q0), atol=1e-12)
        assert [c.family for c in inst.constraints] == ["position"]


def test_case1_fast_draws_lie_in_their_documented_ranges():
    family = fam.get_family("case1-fast")
    for seed in range(30):
        inst, p = family.build(seed)
        assert np.all(inst.q0 >= Q_MIN + fam.START_MARGIN) and np.all(inst.q0 <= Q_MAX - fam.START_MARGIN)
        assert paper_families.FAST_RADIUS[0] <= p["radius"] <= paper_families.FAST_RADIUS[1] == 0.25
        assert paper_families.FAST_DURATION == (4.0, 8.0)
        assert paper_families.FAST_DURATION[0] <= p["duration"] <= paper_families.FAST_DURATION[1]
        np.testing.assert_allclose(inst.trajectory(0.0)[0], inst.task.value(inst.q0), atol=1e-12)
        assert [c.family for c in inst.constraints] == ["position"]
    assert "4-8 s" in family.description and family.ranges["duration"].startswith("U(4.0, 8.0)")


def test_case1_vel_shares_the_draws_and_adds_the_velocity_limits():
    a, pa = fam.get_family("case1").build(5)
    b, pb = fam.get_family("case1-vel").build(5)
    assert pa == pb
    assert [c.family for c in b.constraints] == ["position", "velocity"]
    np.testing.assert_array_equal(b.constraints[1].bounds[1], DQ_MAX)


def test_dual_arm_sphere_and_limits():
    inst, p = fam.get_family("dual-arm").build(2)
    assert paper_families.DUAL_SPHERE[0] <= p["sphere_radius"] <= paper_families.DUAL_SPHERE[1]
    limits, sphere = inst.constraints
    assert limits.bounds[0].shape == (14,)
    np.testing.assert_allclose(sphere.center, inst.robot.forward_position(inst.q0, "A_tool"))
    assert sphere.radius == p["sphere_radius"]


def test_urdf_limits_are_shrunk_and_panda_has_its_fingers_locked():
    inst, p = fam.get_family("urdf").build(4, "panda")
    assert inst.robot.n == 7 and "panda_finger_joint1" not in inst.robot.joint_names
    lo, hi = inst.robot.position_limits()
    box, vel = inst.constraints
    np.testing.assert_allclose(box.bounds[1] - box.bounds[0], 0.75 * (hi - lo))
    np.testing.assert_allclose(box.bounds[0] + box.bounds[1], lo + hi)
    np.testing.assert_allclose(vel.bounds[1], 0.75 * inst.robot.velocity_limits())
    assert np.all(inst.q0 > box.bounds[0]) and np.all(inst.q0 < box.bounds[1])
    half = fam.urdf_family(0.5).build(4, "panda")[0].constraints[0].bounds
    np.testing.assert_allclose(half[1] - half[0], 0.5 * (hi - lo))
    with pytest.raises(InputError, match="shrink"):
        fam.urdf_family(1.5)


def test_a_family_runs_end_to_end():
    inst, _ = fam.get_family("urdf").build(0, "xarm7")
    inst.duration = 0.05
    log, status, message = run_method(lambda: inst, catalogue()["vjwln"])
    assert status == "completed", message
    assert log.n_steps == 50


def test_family_errors():
    with pytest.raises(UnknownNameError, match="scenario family.*case1"):
        fam.get_family("nope")
    with pytest.raises(InputError, match="seed"):
        fam.get_family("case1").build(-1)
    with pytest.raises(InputError, match="seed"):
        fam.get_family("case1").build(1.5)
    with pytest.raises(InputError, match="robots"):
        fam.get_family("urdf").build(0, "kuka")
    bad = fam.Family("bad", lambda rng, robot: 42)
    with pytest.raises(InputError, match="ScenarioInstance"):
        bad.build(0)
    with pytest.raises(InputError, match="callable"):
        fam.Family("x", 3)


# --- methods, seeds, plan -------------------------------------------------------------


def test_method_catalogue_and_specs():
    cat = catalogue()
    assert cat["hqp-constraints-first"].params == {"priority": "constraints-first"}
    ids = [s.method for s in default_methods()]
    assert ids[:2] == ["ln", "vjwln"] and "sns" in ids
    spec = parse_method('slow=vjwln:{"alpha": 0.5}')
    assert (spec.method, spec.resolver, spec.params) == ("slow", "vjwln", {"alpha": 0.5})
    assert parse_method("dls").method == "dls"
    with pytest.raises(InputError, match="JSON object"):
        parse_method("x=vjwln:[1]")
    with pytest.raises(InputError, match="twice"):
        resolve_methods(["ln", "ln"])
    with pytest.raises(UnknownNameError):
        resolve_methods(["no-such-method"])
    with pytest.raises(InputError, match="alpah"):
        resolve_methods(["ln"], ['x=vjwln:{"alpah": 1}'])
    assert [s.method for s in resolve_methods(["ln"], ["slow=vjwln"])] == ["ln", "slow"]


def test_seeds():
    assert parse_seeds(3) == [0, 1, 2]
    assert parse_seeds("5:8") == [5, 6, 7]
    assert parse_seeds([4, 2, 2]) == [2, 4]
    for bad in (0, -1, "8:5", "a:b", "3", [1, -2], [True], 1.5):
        with pytest.raises(InputError):
            parse_seeds(bad)


def test_plan_and_robots():
    case1, urdf = fam.get_family("case1"), fam.get_family("urdf")
    pairs = _family_robots([case1, urdf], ["xarm7"])
    assert [(f.name, r) for f, r in pairs] == [("case1", "paper-arm"), ("urdf", "xarm7")]
    assert [(f.name, r) for f, r in _family_robots([urdf], None)] == [("urdf", "panda")]
    with pytest.raises(InputError, match="kuka"):
        _family_robots([case1], ["kuka"])
    plan = plan_runs(pairs, [0, 1], ["ln", "sns"])
    assert len(plan) == 8 and len(set(plan)) == 8 and plan[0] == ("case1", "paper-arm", 0, "ln", "exact", "{}")


def test_batch_size():
    assert default_batch_size(1000, 2, None) == 4  # 4 × 5000 steps
    assert default_batch_size(1000, 2, 0.1) == 125  # short runs: many per task, 4 tasks per worker
    assert default_batch_size(3, 2, 0.1) == 1


# --- statistics -------------------------------------------------------------------------


@pytest.mark.parametrize("k,n,low,high", [
    # Newcombe (1998), Table I, method 3 (Wilson score, no continuity correction)
    (81, 263, 0.2553, 0.3662), (15, 148, 0.0624, 0.1605), (0, 20, 0.0, 0.1611), (1, 29, 0.0061, 0.1718),
])
def test_wilson_interval_known_values(k, n, low, high):
    lo, hi = wilson_interval(k, n)
    assert lo == pytest.approx(low, abs=5e-5) and hi == pytest.approx(high, abs=5e-5)


def test_wilson_interval_against_scipy():
    stats = pytest.importorskip("scipy.stats")
    for k, n in [(0, 1), (1, 1), (3, 7), (50, 100), (99, 100), (1000, 1000)]:
        ci = stats.binomtest(k, n).proportion_ci(method="wilson")
        np.testing.assert_allclose(wilson_interval(k, n), (ci.low, ci.high), atol=1e-12)
    assert all(np.isnan(wilson_interval(0, 0)))
    with pytest.raises(InputError):
        wilson_interval(3, 2)


def test_mcnemar_exact_against_scipy():
    stats = pytest.importorskip("scipy.stats")
    for b, c in [(0, 5), (3, 9), (7, 7), (1, 0), (12, 30)]:
        assert mcnemar_exact(b, c) == pytest.approx(stats.binomtest(b, b + c, 0.5).pvalue)
    assert mcnemar_exact(0, 0) == 1.0


def _runs(records):
    """Rows of a synthetic campaign: (seed, method, status, satisfied, iae, max_violation)."""
    return pd.DataFrame([{"family": "f", "robot": "r", "seed": s, "method": m, "status": st,
                          "satisfied": sat, "iae": iae, "max_violation": mv, "us_per_step_median": 10.0,
                          "radius": 0.1, "duration": 5.0}
                         for s, m, st, sat, iae, mv in records])


SYNTH = _runs([
    (0, "a", "completed", True, 1.0, 0.0), (0, "b", "completed", False, 2.0, 0.5),
    (0, "c", "unsupported", False, np.nan, np.nan),
    (1, "a", "completed", True, 3.0, 0.0), (1, "b", "completed", True, 4.0, 0.0),
    (1, "c", "unsupported", False, np.nan, np.nan),
    (2, "a", "failed", False, np.nan, 0.1), (2, "b", "completed", False, 5.0, 2.0),
    (2, "c", "unsupported", False, np.nan, np.nan),
    (3, "a", "completed", True, 5.0, 0.0), (3, "b", "error", False, np.nan, np.nan),
    (3, "c", "unsupported", False, np.nan, np.nan),
])


def test_summary_definitions():
    s = summarize(SYNTH, ["a", "b", "c"]).set_index("method")
    a, b, c = s.loc["a"], s.loc["b"], s.loc["c"]
    assert (a["n"], a["n_success"], a["success_rate"], a["failure_rate"]) == (4, 3, 0.75, 0.25)
    assert (a["success_ci_low"], a["success_ci_high"]) == pytest.approx(wilson_interval(3, 4))
    assert a["iae_median"] == 3.0 and a["iae_p90"] == pytest.approx(4.6)
    assert (b["success_rate"], b["violation_rate"], b["failure_rate"]) == (0.25, 0.5, 0.25)
    assert b["max_violation_p95"] == 2.0  # an observed value
    # seed 2: nobody succeeded, so it is not held against a or b in the solvable columns
    assert a["n_solvable"] == 3 and a["solvable_success_rate"] == 1.0
    assert b["solvable_success_rate"] == pytest.approx(1 / 3)
    assert c["n_unsupported"] == 4 and np.isnan(c["success_rate"])
    for m in "ab":
        assert s.loc[m, ["success_rate", "violation_rate", "failure_rate"]].sum() == pytest.approx(1.0)


def test_paired_and_unsolved():
    p = paired_comparison(SYNTH, ["a", "b", "c"]).set_index(["method_a", "method_b"])
    ab = p.loc[("a", "b")]
    assert (ab["n_pairs"], ab["a_only"], ab["b_only"], ab["both"], ab["neither"]) == (4, 2, 0, 1, 1)
    assert ab["iae_median_a"] == 3.0 and ab["iae_median_b"] == 4.0  # seed 1, both succeeded
    assert p.loc[("a", "c"), "n_pairs"] == 0  # c accepted nothing
    u = unsolved_scenarios(SYNTH, ["a", "b", "c"])
    assert u["seed"].tolist() == [2]
    assert u["outcomes"].iloc[0] == "a: failed; b: violation; c: unsupported"
    assert outcome(SYNTH).tolist()[:3] == ["success", "violation", "unsupported"]


# --- the store ------------------------------------------------------------------------


def test_store_parts_consolidate_and_settings(tmp_path):
    settings = {"duration": None, "methods": {"ln": {"resolver": "ln", "params": {}}}, "families": {}}
    store = CampaignStore(tmp_path / "d")
    store.open(settings)
    row = {"family": "f", "robot": "r", "seed": 1, "method": "ln", "status": "completed"}
    store.write_part([row, {**row, "seed": 0}])
    store.write_part([{**row, "seed": 0, "status": "failed"}])  # a duplicate key is kept once
    # rows written without the plant columns (stores from before plants were plugs) ran under exact
    assert store.done_keys() == {("f", "r", 0, "ln", "exact", "{}"), ("f", "r", 1, "ln", "exact", "{}")}
    frame = store.consolidate()
    assert frame["seed"].tolist() == [0, 1] and not list(store.parts.glob("*.parquet"))
    assert pd.read_parquet(store.runs_path)["seed"].tolist() == [0, 1]
    store.close()
    assert not store.lock_path.exists()
    store.lock_path.write_text(str(os.getppid()))  # a live process holds the directory
    with pytest.raises(InputError, match="another campaign"):
        CampaignStore(tmp_path / "d").open(settings)
    store.lock_path.write_text("999999999")  # a dead one: its lock is stale
    CampaignStore(tmp_path / "d").open(settings)
    store.close()
    other = {**settings, "methods": {"ln": {"resolver": "ln", "params": {"damping": 1}}}}
    with pytest.raises(InputError, match="another id"):
        CampaignStore(tmp_path / "d").open(other)
    with pytest.raises(InputError, match="--duration"):
        CampaignStore(tmp_path / "d").open({**settings, "duration": 1.0})
    again = CampaignStore(tmp_path / "d")
    again.open(other, fresh=True)  # starts over
    assert again.done_keys() == set()
    again.close()


def _store_with_rows(tmp_path, seeds_in_runs, seeds_in_parts):
    settings = {"duration": None, "methods": {"ln": {"resolver": "ln", "params": {}}}, "families": {}}
    store = CampaignStore(tmp_path / "d")
    store.open(settings)
    row = {"family": "f", "robot": "r", "method": "ln", "status": "completed"}
    for seed in seeds_in_runs:
        store.write_part([{**row, "seed": seed}])
    store.consolidate()
    for seed in seeds_in_parts:
        store.write_part([{**row, "seed": seed}])
    return store


@pytest.mark.parametrize("moment", ["before listing the parts", "between listing and reading a part"])
def test_a_read_during_a_consolidation_sees_every_row(tmp_path, monkeypatch, moment):
    """Another process consolidates while this one reads: no row is missed, no part is read after it vanished."""
    writer = _store_with_rows(tmp_path, [0, 1], [2, 3])
    reader = CampaignStore(writer.out)
    calls = []
    part_files, read_parquet = CampaignStore._part_files, pd.read_parquet

    def listing(self):
        if self is not reader:
            return part_files(self)
        calls.append("list")
        if moment == "before listing the parts" and calls.count("list") == 1:
            writer.consolidate()  # runs.parquet replaced, the parts gone: the first read of runs missed them
        return part_files(self)

    def reading(path, *args, **kwargs):
        if moment == "between listing and reading a part" and "part-" in str(path) and "consolidated" not in calls:
            calls.append("consolidated")
            writer.consolidate()  # the part listed a moment ago is gone
        return read_parquet(path, *args, **kwargs)

    monkeypatch.setattr(CampaignStore, "_part_files", listing)
    monkeypatch.setattr(pd, "read_parquet", reading)
    assert reader.load()["seed"].tolist() == [0, 1, 2, 3]
    assert calls.count("list") == 2  # read again once
    writer.close()


def test_a_directory_that_changes_under_every_read_is_an_error(tmp_path, monkeypatch):
    from redres.errors import RedresError

    store = _store_with_rows(tmp_path, [0], [1])
    monkeypatch.setattr(pd, "read_parquet", lambda *a, **k: (_ for _ in ()).throw(FileNotFoundError("gone")))
    with pytest.raises(RedresError, match="changed under 10 reads"):
        store.load()
    store.close()


def test_merge_settings_extends():
    a = {"duration": 1.0, "methods": {"ln": {"resolver": "ln", "params": {}}}, "families": {"x": {}}}
    b = {"duration": 1.0, "methods": {"sns": {"resolver": "sns", "params": {}}}, "families": {"y": {}}}
    merged = merge_settings(a, b, "d")
    assert set(merged["methods"]) == {"ln", "sns"} and set(merged["families"]) == {"x", "y"}


def test_a_later_session_keeps_the_method_order_of_the_first():
    """Rewriting a report with fewer methods must not reorder its tables (new methods go last)."""
    first = {"duration": 1.0, "method_order": ["vjwln", "sns", "ln"]}
    assert merge_settings(first, {"duration": 1.0, "method_order": ["ln"]}, "d")["method_order"] == \
        ["vjwln", "sns", "ln"]
    assert merge_settings(first, {"duration": 1.0, "method_order": ["dls", "sns"]}, "d")["method_order"] == \
        ["vjwln", "sns", "ln", "dls"]
    assert merge_settings({}, {"duration": 1.0, "method_order": ["ln"]}, "d")["method_order"] == ["ln"]


def test_wilson_interval_is_exact_at_the_ends_and_contains_the_rate():
    """All or no successes: the interval ends exactly at 1 or 0 (no rounding past the rate)."""
    from redres_studies.campaign.stats import wilson_interval

    for k, n in ((25, 25), (0, 25), (1, 1), (0, 1), (7, 13)):
        low, high = wilson_interval(k, n)
        assert low <= k / n <= high
    assert wilson_interval(25, 25)[1] == 1.0 and wilson_interval(0, 25)[0] == 0.0


# ------------------------------------------------------------ Ctrl-C (.interrupt)
class _InterruptInDel:
    """Sends SIGINT to this process from its __del__, where the default handler's exception is dropped."""

    def __del__(self):
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)  # the handler runs here, inside __del__


def test_without_the_deferral_an_interrupt_in_a_del_is_lost(monkeypatch):
    """The failure DeferredInterrupt exists for (Python's default handler)."""
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    dropped = []
    monkeypatch.setattr(sys, "unraisablehook", dropped.append)
    obj = _InterruptInDel()
    del obj  # KeyboardInterrupt raised in __del__: handed to sys.unraisablehook, not raised here
    assert [type(u.exc_value) for u in dropped] == [KeyboardInterrupt]


def test_an_interrupt_in_a_del_is_raised_at_the_next_check():
    with pytest.raises(KeyboardInterrupt), DeferredInterrupt() as interrupt:
        obj = _InterruptInDel()
        del obj
        assert interrupt.pending
        interrupt.check()
        pytest.fail("check() did not raise")  # pragma: no cover
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored


def test_a_noted_interrupt_is_raised_on_leaving_the_block():
    with pytest.raises(KeyboardInterrupt):
        with DeferredInterrupt():
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_second_interrupt_raises_at_once():
    with pytest.raises(KeyboardInterrupt), DeferredInterrupt() as interrupt:
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)
        assert interrupt.pending
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)
        pytest.fail("the second SIGINT did not raise")  # pragma: no cover


def test_no_interrupt_no_exception_and_other_threads_are_left_alone():
    with DeferredInterrupt() as interrupt:
        interrupt.check()
    seen = []

    def in_thread():
        with DeferredInterrupt():  # no handler outside the main thread: a no-op
            seen.append(signal.getsignal(signal.SIGINT))

    thread = threading.Thread(target=in_thread)
    thread.start()
    thread.join()
    assert seen == [signal.default_int_handler]


def test_the_runner_raises_a_noted_interrupt_at_its_next_poll():
    class NeverDone:  # futures still pending, none finished
        def is_empty(self):
            return False

        def next_batch(self, block=False):
            return []

    class Client:
        def nthreads(self):
            return {"w": 1}

    with DeferredInterrupt() as interrupt:
        interrupt.pending = True  # as the handler leaves it
        with pytest.raises(KeyboardInterrupt):
            next(runner._finished(NeverDone(), Client(), 10.0, interrupt))
        interrupt.pending = False


# --- plants -----------------------------------------------------------------------------


@pytest.mark.parametrize("spec, named", [
    ('sensed:{"noise_q": -0.1}', "noise_q"),
    ('sensed:{"delay": 0.5}', "delay"),
    ('sensed:{"delay": -2}', "delay"),
    ('sensed:{"lag": 1}', "lag"),
    ("perfect", "perfect"),
])
def test_bad_plants_exit_2_before_any_run(tmp_path, capsys, spec, named):
    from redres.cli import main

    out = tmp_path / "never"
    assert main(["campaign", "--plant", spec, "--seeds", "1", "--method", "ln", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert named in err and "error" in err
    assert not out.exists()  # refused before the store (let alone Dask) started


def test_plant_specs_labels_and_seeds():
    from redres_studies.campaign.plants import DEFAULT_PLANT, PlantSpec, build_plant, resolve_plants

    assert resolve_plants(None) == [DEFAULT_PLANT] == [PlantSpec("exact", "{}")]
    specs = resolve_plants(["exact", 'sensed:{"noise_q": 0.001, "delay": 1}'])
    assert [s.label for s in specs] == ["exact", "sensed(delay=1, noise_q=0.001)"]
    assert specs[1].params == '{"delay": 1, "noise_q": 0.001}'
    with pytest.raises(InputError, match="twice"):
        resolve_plants(["sensed", "sensed"])
    assert build_plant("sensed", specs[1].params, 7).seed == 7  # the scenario's seed
    assert build_plant("sensed", '{"seed": 3}', 7).seed == 3  # unless given
    plan = plan_runs(_family_robots([fam.get_family("case1")], None), [0], ["ln"], specs)
    assert plan == [("case1", "paper-arm", 0, "ln", "exact", "{}"),
                    ("case1", "paper-arm", 0, "ln", "sensed", '{"delay": 1, "noise_q": 0.001}')]


def test_plant_comparison_and_ranking():
    from redres_studies.campaign.stats import plant_comparison, plant_ranking

    rows = []
    for seed in range(4):
        for plant, kept in (("exact", {"a": True, "b": True}), ("sensed", {"a": seed < 1, "b": True})):
            for method in ("a", "b"):
                rows.append({"family": "f", "robot": "r", "seed": seed, "method": method, "plant_label": plant,
                             "status": "completed", "satisfied": kept[method], "iae": 1.0 + seed})
    runs = pd.DataFrame(rows)
    cmp = plant_comparison(runs, ["exact", "sensed"], ["a", "b"]).set_index("method")
    assert cmp.loc["a", ["n_pairs", "kept_a_lost_b", "kept_b_lost_a", "both", "neither"]].tolist() == [4, 3, 0, 1, 0]
    assert cmp.loc["b", ["kept_a_lost_b", "both"]].tolist() == [0, 4]
    assert cmp.loc["a", "iae_median_a"] == cmp.loc["a", "iae_median_b"] == 1.0  # over seed 0, kept under both
    ranking = plant_ranking(runs, ["exact", "sensed"], ["a", "b"])
    assert ranking["exact"].tolist() == ["a 4/4", "b 4/4"] and ranking["sensed"].tolist() == ["b 4/4", "a 1/4"]
def test_a_wait_on_a_future_raises_a_noted_interrupt():
    """wait_result (redres reproduce --jobs K) polls: a Ctrl-C noted while a future runs is raised."""
    import concurrent.futures

    from redres.interrupt import wait_result

    never = concurrent.futures.Future()  # a run that does not end
    with pytest.raises(KeyboardInterrupt), DeferredInterrupt():
        os.kill(os.getpid(), signal.SIGINT)  # noted, not raised
        wait_result(never)
        pytest.fail("wait_result did not raise")  # pragma: no cover
    done = concurrent.futures.Future()
    done.set_result(3)
    assert wait_result(done) == 3  # outside a block: future.result()


def test_the_throughput_line_divides_the_stored_steps_by_the_runs_and_the_sessions_times():
    import pandas as pd

    from redres_studies.campaign.report_sections import throughput_line

    runs = pd.DataFrame({"n_steps": [1000, 3000], "run_s": [0.5, 1.5], "us_per_step_median": [100.0, 100.0]})
    sessions = [{"computed": 2, "wall_s": 1.0, "workers": 2}, {"computed": 0, "wall_s": 9.0, "workers": 1}]
    line = throughput_line(runs, sessions)
    assert line == ("Throughput: 2000 in the runs (20% of their time in the resolvers' steps); 2000 over the "
                    "computing sessions' wall time × workers.")  # 4000 steps in 2 s of runs and 1 s × 2 workers
    unrecorded = throughput_line(runs, [{"computed": 2, "wall_s": "?"}])
    assert "in the runs" in unrecorded and "sessions" not in unrecorded
    # with the loops' own times: the first run re-run twice (2000 steps in 0.8 s of loops)
    looped = runs.assign(loop_s=[0.4, 1.2], rerun_steps=[2000, 0], rerun_loop_s=[0.8, 0.0])
    line = throughput_line(looped, [{"computed": 2, "wall_s": 2.4, "workers": 2}])
    assert "2500 simulated steps per second per worker in the closed loops (6000 steps, the fragility re-runs' " \
           "included, in 2 s)" in line  # 6000 steps in 2.4 s of loops
    assert "1250 over the computing sessions' wall time × workers: the campaign took 2.00× its closed loops' " \
           "time" in line  # 6000 steps over 2.4 s × 2 workers
    assert "not recorded" in throughput_line(runs.drop(columns="run_s"), sessions)
