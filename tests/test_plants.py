"""Plants as plugins: exact is today's loop, sensed's noise, quantization and delay, verdicts on the true state."""

from importlib import metadata

import numpy as np
import pytest

from redres.errors import InputError
from redres.plants import (
    PLANT_GROUP,
    ExactPlant,
    SensedPlant,
    available_plants,
    make_plant,
    parse_plant,
)
from redres.resolver import make_resolver
from redres.simulate import simulate
from redres_studies import paper
from redres_studies.campaign.families import get_family

ARRAYS = ("t", "q", "dq", "ddq", "x", "x_d", "e", "margins", "c", "tau")


def _table4(method="vjwln", duration=1.0, **kw):
    inst = paper.case_one(True)
    return simulate(inst.robot, inst.task, inst.trajectory, make_resolver(method), inst.q0,
                    constraints=inst.constraints, dt=inst.dt, duration=duration, **kw)


def _family(family, robot, seed, method, duration=0.6, **kw):
    inst, _ = get_family(family).build(seed, robot)
    return simulate(inst.robot, inst.task, inst.trajectory, make_resolver(method), inst.q0,
                    constraints=inst.constraints, dq0=inst.dq0, dt=inst.dt, duration=duration, **kw)


def _same(a, b):
    for name in ARRAYS:
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name
    assert a.diagnostics.keys() == b.diagnostics.keys()
    for key in a.diagnostics:
        assert np.array_equal(a.diagnostics[key], b.diagnostics[key], equal_nan=True), key


def test_built_in_plants_are_entry_points():
    names = {ep.name for ep in metadata.entry_points(group=PLANT_GROUP)}
    assert {"exact", "sensed"} <= names <= set(available_plants())
    assert isinstance(parse_plant(None), ExactPlant) and isinstance(parse_plant("sensed"), SensedPlant)
    plant = parse_plant('sensed:{"noise_q": [1e-4, 0, 0, 0, 0, 0, 2e-4], "delay": 2}')
    assert plant.get_params() == {"noise_q": [1e-4, 0.0, 0.0, 0.0, 0.0, 0.0, 2e-4], "noise_dq": 0.0,
                                  "quantization": 0.0, "delay": 2, "seed": 0}


@pytest.mark.parametrize("spec, named", [
    ('sensed:{"noise_q": -1e-3}', "noise_q"),
    ('sensed:{"noise_dq": [0.1, -0.1]}', "noise_dq"),
    ('sensed:{"quantization": "fine"}', "quantization"),
    ('sensed:{"delay": 1.5}', "delay"),
    ('sensed:{"delay": -1}', "delay"),
    ('sensed:{"delay": true}', "delay"),
    ('sensed:{"noise": 0.1}', "noise"),
    ('exact:{"delay": 1}', "delay"),
    ("telepathic", "telepathic"),
    ("sensed:{noise_q: 1}", "not JSON"),
    ("sensed:[1]", "JSON object"),
])
def test_bad_plant_parameters_are_refused_naming_them(spec, named):
    with pytest.raises(InputError, match=named):
        parse_plant(spec)


def test_per_joint_parameters_must_match_the_robot_before_the_run():
    with pytest.raises(InputError, match="noise_q has 2 values, the robot has 7"):
        _table4(plant=make_plant("sensed", noise_q=[0.1, 0.1]))


def test_exact_is_the_default_bit_for_bit():
    _same(_table4(), _table4(plant="exact"))


@pytest.mark.parametrize("family, robot, seed, method", [
    ("case1-vel", None, 1, "vjwln"),
    ("urdf", "kinova", 0, "vjwln-robust"),   # continuous joints
    ("dual-arm", None, 2, "vjwln"),
    ("case1", None, 0, "pink"),           # first order
])
def test_sensed_without_noise_delay_or_quantization_equals_exact(family, robot, seed, method):
    exact = _family(family, robot, seed, method)
    sensed = _family(family, robot, seed, method, plant="sensed")
    assert exact.status == sensed.status
    _same(exact, sensed)
    assert np.array_equal(sensed.q_measured, sensed.q) and np.array_equal(sensed.dq_measured, sensed.dq)
    assert exact.q_measured.size == 0  # exact measures the true state: nothing apart to log


def _noisy(seed):
    return f'sensed:{{"noise_q": 1e-4, "noise_dq": 1e-3, "seed": {seed}}}'


def test_noise_is_seeded_and_logged_beside_the_true_state():
    a = _table4(plant=_noisy(3))
    b = _table4(plant=_noisy(3))
    c = _table4(plant=_noisy(4))
    _same(a, b)
    assert np.array_equal(a.q_measured, b.q_measured, equal_nan=True)
    assert not np.array_equal(a.q, c.q) and not np.array_equal(a.q_measured, c.q_measured)
    noise = a.q_measured - a.q
    assert 0.5e-4 < noise.std() < 2e-4 and abs(noise.mean()) < 2e-5
    assert 0.5e-3 < (a.dq_measured - a.dq).std() < 2e-3
    assert "q_measured1" in a.to_frame().columns


def test_verdicts_are_computed_on_the_true_state():
    inst = paper.case_one(True)
    log = _table4(plant=_noisy(0), duration=0.3)
    from redres.constraints import ConstraintSet

    cs = ConstraintSet(inst.constraints).bind(inst.robot)
    for k in (0, 100, 300):
        q, dq = log.q[k], log.dq[k]
        inst.robot.update(q, dq)
        assert np.array_equal(log.margins[k], cs.margins(q, dq, log.t[k]))
        assert np.array_equal(log.x[k], inst.task.value(q))
        assert not np.array_equal(log.x[k], inst.task.value(log.q_measured[k]))


def test_quantization_puts_the_measured_positions_on_the_grid():
    step = 1e-3
    log = _table4(plant=make_plant("sensed", quantization=step), duration=0.3)
    grid = log.q_measured / step
    assert np.allclose(grid, np.round(grid), rtol=0, atol=1e-9)
    assert np.max(np.abs(log.q_measured - log.q)) <= step / 2 + 1e-12
    assert not np.array_equal(log.q_measured, log.q)


@pytest.mark.parametrize("method", ["vjwln", "pink"])
def test_delay_applies_the_command_of_k_periods_before(method):
    delay, dt = 3, paper.DT
    log = _table4(method, plant=make_plant("sensed", delay=delay), duration=0.2)
    second = method != "pink"
    u = log.ddq if second else log.ddq * dt + log.dq  # the commanded q̈, or the commanded q̇
    steps = log.t.size - 1
    for k in range(steps):
        applied = (log.dq[k + 1] - log.dq[k]) / dt if second else log.dq[k + 1]
        expected = (np.zeros(7) if second else log.dq[0]) if k < delay else u[k - delay]
        np.testing.assert_allclose(applied, expected, rtol=1e-9, atol=1e-9)


def test_reproduce_takes_a_plant_and_refuses_a_bad_one(tmp_path, capsys):
    import pandas as pd

    from redres.cli import main

    base = ["reproduce", "--study", "table3", "--method", "ln", "vjwln", "--jobs", "1", "--no-replays"]
    assert main([*base, "--plant", 'sensed:{"delay": -1}', "--out", str(tmp_path / "bad")]) == 2
    assert "delay" in capsys.readouterr().err and not (tmp_path / "bad").exists()
    assert main([*base, "--out", str(tmp_path / "default")]) == 0
    assert main([*base, "--plant", "exact", "--out", str(tmp_path / "exact")]) == 0
    assert main([*base, "--plant", 'sensed:{"noise_q": 1e-4}', "--out", str(tmp_path / "sensed")]) == 0
    default, exact, sensed = (pd.read_csv(tmp_path / d / "table3.csv") for d in ("default", "exact", "sensed"))
    pd.testing.assert_frame_equal(default, exact)
    assert not np.array_equal(default["iae"], sensed["iae"])
