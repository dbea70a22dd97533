"""Timing one resolver on one scenario: recording run, replay of its inputs, closed loop.

See the package docstring for the method; :func:`time_resolver` makes one
row of ``bench.csv``.
"""

from __future__ import annotations

import copy
import gc
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from redres.constraints import ConstraintSet
from redres.controller import OnlineController
from redres.errors import DivergenceError, RedresError, ResolverUnavailableError, UnsupportedConstraintError
from redres.loop import LoopObserver, error_location, run_loop
from redres.resolver import Problem, StepInput, make_resolver
from redres.simulate import simulate
from redres.study import ScenarioInstance

from .scenarios import BenchScenario

__all__ = ["BenchSettings", "BlockTimer", "frozen_input", "time_resolver", "controller_latency"]


@dataclass(frozen=True)
class BenchSettings:
    """Repetitions: ``warmup`` untimed steps, then ``blocks`` timed blocks of ``block_steps``.

    ``blocks = None``: as many blocks as the scenario's whole run holds after
    the warm-up, so the medians cover every phase of the run (constraints
    inactive at the start, active later), not only its first seconds.
    """

    warmup: int
    blocks: int | None
    block_steps: int
    study_cost: bool
    profile_steps: int
    call_repeats: int = 1  # runs of the controller-latency loop (each call's fastest is kept)
    paired_rounds: int = 5  # rounds of the ratios timed side by side (redres_studies.bench.paired)

    @classmethod
    def for_mode(cls, quick: bool) -> BenchSettings:
        """The quick (smoke-test) or the full settings (the whole run of each scenario)."""
        if quick:
            return cls(warmup=20, blocks=8, block_steps=10, study_cost=False, profile_steps=100, call_repeats=2,
                       paired_rounds=2)
        return cls(warmup=200, blocks=None, block_steps=50, study_cost=True, profile_steps=2000, call_repeats=3,
                   paired_rounds=5)

    def blocks_for(self, run_steps: int) -> int:
        """The number of timed blocks for a scenario of ``run_steps`` steps."""
        return self.blocks if self.blocks is not None else max(1, (run_steps - self.warmup) // self.block_steps)


def _read_only_copy(a: np.ndarray) -> np.ndarray:
    out = np.array(a, dtype=float)
    out.flags.writeable = False
    return out


def _frozen(cs: ConstraintSet) -> ConstraintSet:
    """A shallow copy of an evaluated set whose term buffers are private read-only copies."""
    snap = copy.copy(cs)
    for attr in ("c", "A", "kc", "tau", "dtau", "v"):
        setattr(snap, attr, _read_only_copy(getattr(cs, attr)))
    return snap


def frozen_input(s: StepInput) -> StepInput:
    """A copy of ``s`` that later steps of its loop cannot change (read-only arrays)."""
    q, dq, x, J, Jdot_dq, x_d, dx_d, ddx_d = (_read_only_copy(a) for a in (s.q, s.dq, s.x, s.J, s.Jdot_dq, s.x_d,
                                                                              s.dx_d, s.ddx_d))
    return StepInput(s.t, q, dq, x, J, Jdot_dq, x_d, dx_d, ddx_d, _frozen(s.constraints))


def _replay_inputs(inst: ScenarioInstance, cs: ConstraintSet, q: np.ndarray, dq: np.ndarray,
                   t: np.ndarray) -> list[StepInput]:
    """StepInputs (frozen copies) evaluated at the recorded states; q, dq (N, n), t (N,)."""
    robot, task, traj = inst.robot, inst.task, inst.trajectory
    inputs = []
    for k in range(t.size):
        qk, dqk, tk = robot.configuration(q[k]), dq[k].copy(), float(t[k])  # the log's q: joint positions
        robot.update(qk, dqk)
        x, J, drift = task.evaluate()
        x_d, dx_d, ddx_d = traj(tk)
        cs.evaluate(qk, dqk, tk)
        inputs.append(frozen_input(StepInput(tk, qk, dqk, x, J, drift, x_d, dx_d, ddx_d, cs)))
    return inputs


def _block_stats(samples: Sequence[float]) -> dict[str, float]:
    a = np.asarray(samples) * 1e6
    return {"median": float(np.median(a)), "p95": float(np.percentile(a, 95)), "min": float(a.min())}


def _time_replay(resolver, problem: Problem, inputs: list[StepInput], warmup: int, blocks: int,
                 K: int) -> dict[str, float]:
    """The resolver alone on the recorded inputs, timed in blocks of ``K`` steps [µs per step]."""
    resolver.reset(problem)
    for s in inputs[:warmup]:
        resolver.step(s)
    clock = time.perf_counter
    samples = []
    gc.collect()
    gc.disable()
    try:
        for b in range(blocks):
            block = inputs[warmup + b * K: warmup + (b + 1) * K]
            start = clock()
            for s in block:
                resolver.step(s)
            samples.append((clock() - start) / K)
    finally:
        gc.enable()
    return _block_stats(samples)


class BlockTimer(LoopObserver):
    """Times the closed loop in ``blocks`` blocks of ``K`` full steps after ``warmup`` steps.

    A block runs from sample ``warmup + b K`` to sample ``warmup + (b + 1) K``;
    the garbage collector is off from the first mark to the end of the run.
    ``samples`` holds the seconds per step of each block.
    """

    def __init__(self, warmup: int, blocks: int, K: int):
        self.K, self.next, self.last = K, warmup, warmup + blocks * K
        self.samples: list[float] = []
        self.start: float | None = None

    def on_sample(self, k: int, s: StepInput) -> None:
        """Read the clock at the block marks."""
        if k == self.next:
            if self.start is None:
                gc.collect()
                gc.disable()
            now = time.perf_counter()
            if self.start is not None:
                self.samples.append((now - self.start) / self.K)
            self.start = now
            self.next += self.K

    def on_end(self, k: int, error: BaseException | None) -> None:
        """Turn the garbage collector back on."""
        gc.enable()


def _time_loop(resolver, inst: ScenarioInstance, cs: ConstraintSet, warmup: int, blocks: int,
               K: int) -> dict[str, float]:
    """The closed loop (:func:`redres.loop.run_loop`, no logging) timed in blocks [µs per step]."""
    n = inst.robot.n
    q0 = inst.robot.as_configuration(inst.q0, "q0")
    dq0 = np.zeros(n) if inst.dq0 is None else np.array(inst.dq0, dtype=float)
    timer = BlockTimer(warmup, blocks, K)
    run_loop(inst.robot, inst.task, inst.trajectory, resolver, cs, q0, dq0, inst.dt, warmup + blocks * K,
             observers=(timer,))
    return _block_stats(timer.samples)


def controller_latency(resolver, inst: ScenarioInstance, cs: ConstraintSet, warmup: int, steps: int,
                       repeats: int = 1) -> dict[str, float]:
    """Per-call latency of :meth:`OnlineController.step` in a hand-written loop, as a robot's loop calls it [µs].

    The loop feeds each call's integrated command (``out.q``, ``out.dq``, the
    ``exact`` plant) back as the next state; after ``warmup`` untimed calls,
    ``steps`` calls are timed one by one (wall clock, garbage collector off).
    The run is made ``repeats`` times (the same states each time). Returns
    the median, 99th percentile and maximum of the first run's calls
    (``median``, ``p99``, ``max``: what a loop on this machine waits for, its
    other processes' preemptions included) and of each call's fastest of the
    repeats (``best_median``, ``best_p99``, ``best_max``: the controller's own
    latency along the run; a call slow in every repeat is slow by itself).
    """
    robot, dt = inst.robot, inst.dt
    controller = OnlineController(robot, inst.task, inst.trajectory, resolver, constraints=cs, dt=dt)
    clock = time.perf_counter
    wall = np.empty((max(1, repeats), steps))
    for r in range(wall.shape[0]):
        controller.reset(inst.q0, inst.dq0)
        q = robot.as_configuration(inst.q0, "q0")
        dq = np.zeros(robot.n) if inst.dq0 is None else np.array(inst.dq0, dtype=float)
        step, times = controller.step, wall[r]
        for k in range(warmup):
            out = step(k * dt, q, dq)
            q, dq = out.q, out.dq
        gc.collect()
        gc.disable()
        try:
            for i in range(steps):
                t = (warmup + i) * dt
                begin = clock()
                out = step(t, q, dq)
                times[i] = clock() - begin
                q, dq = out.q, out.dq
        finally:
            gc.enable()
    stats = {}
    for prefix, values in (("", wall[0] * 1e6), ("best_", wall.min(axis=0) * 1e6)):
        stats.update({f"{prefix}median": float(np.median(values)), f"{prefix}p99": float(np.percentile(values, 99)),
                      f"{prefix}max": float(values.max())})
    return stats


def time_resolver(method: str, scenario: BenchScenario, settings: BenchSettings,
                  params: dict | None = None) -> dict:
    """One row of ``bench.csv``: the costs of ``method`` on ``scenario`` (see the package docstring).

    ``status`` is "completed", or "unsupported" (the method refuses a
    constraint type), "unavailable" (its plugin or a package it needs cannot
    be loaded), "failed" / "diverged" (the recording run ended early, or
    another redres error), "error" (any other exception), decided by the
    exception's type; ``message`` says why.
    """
    row = {"method": method, "scenario": scenario.name, "n_dof": np.nan, "n_constraints": np.nan,
           "status": "completed", "message": ""}
    nan3 = {"median": np.nan, "p95": np.nan, "min": np.nan}
    step = loop = nan3
    call = dict.fromkeys(("median", "p99", "max", "best_median", "best_p99", "best_max"), np.nan)
    sim = np.nan
    W, B, K = settings.warmup, settings.blocks or 0, settings.block_steps
    try:
        inst = scenario.build()
        duration = inst.trajectory.duration if inst.duration is None else inst.duration  # as simulate decides
        B = settings.blocks_for(int(round(duration / inst.dt)))
        cs = ConstraintSet(inst.constraints).bind(inst.robot)
        row["n_dof"], row["n_constraints"] = inst.robot.n, cs.size
        resolver = make_resolver(method, **(params or {}))
        steps = W + B * K
        start = time.perf_counter()
        log = simulate(inst.robot, inst.task, inst.trajectory, resolver, inst.q0, constraints=cs,
                       dq0=inst.dq0, dt=inst.dt, duration=steps * inst.dt)
        sim = (time.perf_counter() - start) / steps * 1e6
        if log.status != "completed":
            row["status"], row["message"] = log.status, f"the recording run ended early: {log.error}"
            sim = np.nan
        else:
            inputs = _replay_inputs(inst, cs, log.q[:steps], log.dq[:steps], log.t[:steps])
            step = _time_replay(resolver, Problem(inst.robot, inst.task, cs, inst.dt), inputs, W, B, K)
            loop = _time_loop(resolver, inst, cs, W, B, K)
            call = controller_latency(resolver, inst, cs, W, B * K, settings.call_repeats)
    except UnsupportedConstraintError as exc:
        row["status"], row["message"] = "unsupported", str(exc)
    except ResolverUnavailableError as exc:
        row["status"], row["message"] = "unavailable", f"{type(exc).__name__}: {exc}"
    except DivergenceError as exc:
        row["status"], row["message"] = "diverged", f"{type(exc).__name__}: {exc}"
    except RedresError as exc:
        row["status"], row["message"] = "failed", f"{type(exc).__name__}: {exc}"
    except Exception as exc:
        row["status"], row["message"] = "error", f"{type(exc).__name__}: {exc} (at {error_location(exc)})"
    row.update({
        "us_per_step_median": step["median"], "us_per_step_p95": step["p95"], "us_per_step_min": step["min"],
        "loop_us_median": loop["median"], "loop_us_p95": loop["p95"], "loop_us_min": loop["min"],
        "sim_us_per_step": sim, "blocks": B, "block_steps": K,
        "call_us_median": call["median"], "call_us_p99": call["p99"], "call_us_max": call["max"],
        "call_best_us_median": call["best_median"], "call_best_us_p99": call["best_p99"],
        "call_best_us_max": call["best_max"],
    })
    return row
