"""The case1-obstacles campaign family: deterministic per seed, feasible starts, constraints kept by vjwln."""

import numpy as np

from redres.constraints import ConstraintSet, DistanceConstraint
from redres.resolver import make_resolver
from redres.simulate import simulate
from redres_studies.campaign import get_family


def test_a_seed_gives_one_scenario_with_a_feasible_start_and_the_case1_draws():
    fam = get_family("case1-obstacles")
    for seed in range(3):
        inst, params = fam.build(seed)
        again, same = fam.build(seed)
        assert params == same
        _, case1 = get_family("case1").build(seed)
        assert params["q0"] == case1["q0"] and params["radius"] == case1["radius"]  # the same draws
        block = inst.constraints[-1]
        assert isinstance(block, DistanceConstraint) and block.size == 2 * params["balls"]
        ConstraintSet(inst.constraints).bind(inst.robot).check_start(inst.q0, np.zeros(7), 0.0)


def test_vjwln_keeps_the_balls_away_where_ln_hits_them():
    inst, _ = get_family("case1-obstacles").build(0)
    ln = simulate(inst.robot, inst.task, inst.trajectory, make_resolver("ln"), inst.q0,
                  constraints=inst.constraints, dt=inst.dt)
    inst, _ = get_family("case1-obstacles").build(0)
    log = simulate(inst.robot, inst.task, inst.trajectory, make_resolver("vjwln"), inst.q0,
                   constraints=inst.constraints, dt=inst.dt)
    rows = slice(7, None)
    assert np.nanmin(ln.margins[:, rows]) < -0.01
    assert log.status == "completed" and np.nanmin(log.margins) > -1e-6
