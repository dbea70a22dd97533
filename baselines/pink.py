"""``pink``: Pink's differential IK (``pink.solve_ik``) as a first-order resolver.

Pink (package ``pin-pink``) solves, at every step, the QP

    min_Δq  ½ ‖J_e Δq + α e‖²_W + ½ μ ‖Δq‖²     s.t.  G Δq ≤ h

on the same Pinocchio model as the rest of redres, where Δq = dt q̇ [rad] is
the joint displacement over the step, ``e`` the task error twist, α Pink's
task gain, μ Pink's Tikhonov ``damping`` and (G, h) Pink's limits. The
command returned is ``q̇ = Δq / dt`` [rad/s] (``order = 1``). Pink runs its own
kinematics (``Configuration.update``: joint Jacobians and frame placements) on
a private copy of the model and data, so its per-step cost includes a second
forward-kinematics pass on top of the simulator's.

Task translation
----------------
Each redres task becomes one Pink task (UnsupportedTaskError is an InputError):

- :class:`~redres.tasks.FramePositionTask` → Pink ``FrameTask`` on the same
  frame, position cost 1 [cost/m], orientation cost 0.
- :class:`~redres.tasks.RelativePositionTask` (B relative to A, in A) →
  Pink ``RelativeFrameTask(frame=B, root=A)``, same costs.
- :class:`~redres.tasks.FramePoseTask` → ``FrameTask``, position cost 1
  [cost/m] and orientation cost 1 [cost/rad]; :class:`~redres.tasks.FrameOrientationTask`
  → ``FrameTask`` with position cost 0; the target rotation is
  ``exp(ω_d/K_P) R_d`` (the feed-forward folded in as for a position). Pink's
  own frame error is the body-frame screw error ``log6``, not redres's
  R³ × SO(3) error: both vanish at the target, they differ at second order.
- :class:`~redres.tasks.PostureTask` of every joint → Pink ``PostureTask``.
- :class:`~redres.tasks.TaskStack` (``task_stacks = "weights"``): Pink has no
  priorities, so the stack is *weighted, not strictly prioritized*: the tasks
  of level k (0 = highest) get the cost √(w · ``level_weight``^k) (Pink
  squares its costs: the residual of level k weighs ``level_weight``^k, 1e-4
  by default, times the task's weight w). A lower level can then still
  degrade a higher one, by little when the ratio is small.
- any other task → :class:`~redres.errors.UnsupportedTaskError` at ``reset``.

For a position task, each step the target is a pose whose rotation is the frame's *current*
rotation (orientation is free: its cost is 0 and its error is then zero) and
whose translation is ``x_d + ẋ_d / K_P``. Pink's task dynamics
``J Δq = −α e`` give, unconstrained and for small errors,
``ẋ = (α/dt)(target − x)``; with the task gain ``α = K_P dt`` (``kp`` = 15 1/s,
dt = 1 ms: α = 0.015) this is the first-order CLIK ``ẋ = ẋ_d + K_P (x_d − x)``
of the other first-order methods: Pink has no feed-forward input, so ẋ_d is
folded into the target (``feedforward=False`` drops it). α must lie in (0, 1]
(Pink's range), i.e. ``kp ≤ 1/dt``.

Constraint translation
----------------------
- :class:`~redres.constraints.JointPositionLimits` → Pink ``ConfigurationLimit``.
  It reads ``model.lowerPositionLimit`` / ``upperPositionLimit``, so
  :meth:`PinkResolver.reset` builds a *copy* of ``problem.robot.model`` whose
  limits are our raw bounds (``.bounds``, on the joints of ``.index``;
  several blocks are intersected) and ±(max float) on every other joint, so
  that only our constraints count, never limits stored in the model. Pink's
  limit is ``config_limit_gain · (q_min − q) ≤ Δq ≤ config_limit_gain · (q_max − q)``
  (a discrete-time barrier, default gain 0.5 per step); our Proposition-1
  gain ``k`` is not used. An infinite bound becomes ±1e9 rad.
- :class:`~redres.constraints.JointVelocityLimits` → ``dt·q̇_min ≤ Δq ≤ dt·q̇_max``.
  When the box is symmetric (q̇_min = −q̇_max) this is Pink's own
  ``VelocityLimit`` reading ``model.velocityLimit`` of the copy. Pink's
  ``VelocityLimit`` is symmetric only; for an asymmetric box (the paper's
  (49)) ``asymmetric_velocity="exact"`` (default) uses a two-sided limit
  written against Pink's ``Limit`` interface (same G, h shape as Pink's),
  and ``"symmetric"`` uses Pink's ``VelocityLimit`` with
  ``min(−q̇_min, q̇_max)``, which is conservative (tighter than asked).
- every block of kind ``POSITION`` (:class:`~redres.constraints.ConstraintKind`:
  a sphere, a distance, a user's f(q)) → one Pink limit,
  :class:`~redres_baselines.pink_limits.PositionTypeLimit`, that writes each
  row as Pink's own discrete barrier ``g (lower − f) ≤ ∇f Δq ≤ g (upper − f)``
  with the same gain g = ``config_limit_gain`` as the joint limits; f and ∇f
  are read from the step's evaluated constraint set. Translation is by kind,
  so a new position-type block needs no edit here.
- :class:`~redres.constraints.JointAccelerationLimits` (kind
  ``JOINT_ACCELERATION``) → Pink's own ``AccelerationLimit``: Pink is first
  order, its limit bounds the change of velocity command over a step,
  ``|Δq/dt − q̇| / dt ≤ a`` with q̇ the measured velocity (the previous
  command, on the exact plant: the acceleration the plant then carries out),
  plus Pink's braking-distance term toward the configuration limits. Jerk,
  torque and the viability rows are refused (Pink has no such limits).
- the general form (kind ``GENERAL``, e.g. a
  :class:`~redres.constraints.FunctionConstraint` of q̇): :meth:`supports` is
  False, so :meth:`reset` raises :class:`~redres.errors.UnsupportedConstraintError`
  (a Pink limit is a linear inequality on the displacement, not on a rate).

QP back-end and tolerances
--------------------------
``solver`` (default "proxqp") is any back-end of :data:`redres.qp.SOLVERS`
that is installed (checked by :func:`redres.qp.check_solver`, as for ``hqp``); ``solver_options``
are passed to it unchanged (default: the back-end's own settings, i.e. Pink
as it ships). The QP variable is the displacement Δq = dt q̇, about 1e-3 rad
at dt = 1 ms, so a back-end's absolute tolerance on Δq is amplified by 1/dt
in q̇: on Table 4's scenario ProxQP's defaults leave velocity rows violated by
about 1e-2 rad/s, ``solver_options={"eps_abs": 1e-9, "eps_rel": 0.0}`` by
about 2e-8 rad/s, and the active-set "quadprog" by none.

Failures of Pink or of the QP back-end (no solution, configuration outside
the limits with ``safety_break``) are raised as :class:`~redres.errors.SolverError`,
which the simulator records as a failed run.
"""

from __future__ import annotations

from math import isfinite
from typing import Any

import numpy as np

from redres.constraints import ConstraintKind
from redres.errors import InputError, NonFiniteError, RedresError, SolverError, UnsupportedTaskError
from redres.qp import check_solver
from redres.resolver import Command, Problem, RedundancyResolver, StepInput
from redres.tasks import (
    FrameOrientationTask,
    FramePoseTask,
    FramePositionTask,
    PostureTask,
    RelativePositionTask,
    TaskStack,
)
from redres.tunables import Tunable
from redres.validation import choice, positive_number

from .pink_limits import PositionTypeLimit, position_type_rows

try:  # pin-pink is a core dependency; report a broken install as a redres error
    import pink as _pink
    import pinocchio as _pin
    from pink.limits import AccelerationLimit as _AccelerationLimit
    from pink.limits import ConfigurationLimit as _ConfigurationLimit
    from pink.limits import Limit as _PinkLimit
    from pink.limits import VelocityLimit as _VelocityLimit
    from pink.tasks import FrameTask as _FrameTask
    from pink.tasks import PostureTask as _PostureTask
    from pink.tasks import RelativeFrameTask as _RelativeFrameTask

    _IMPORT_ERROR: str | None = None
except Exception as exc:  # pragma: no cover - depends on the environment
    _pink = None
    _PinkLimit = object
    _IMPORT_ERROR = f"{type(exc).__name__}: {exc}"

__all__ = ["PinkResolver"]

#: Replaces an infinite position bound (Pink's ConfigurationLimit needs finite ones) [rad].
_BIG_BOUND = 1e9
#: "No limit" as Pinocchio stores it (Pink ignores values ≥ 1e20).
_NO_LIMIT = np.finfo(float).max
#: Tolerance [rad] for counting a displacement as lying on a limit (diagnostics).
_ACTIVE_TOL = 1e-9


class _BoxVelocityLimit(_PinkLimit):
    """``dt·q̇_min ≤ Δq ≤ dt·q̇_max`` on selected joints, via Pink's ``Limit`` interface.

    ``indices`` (k,) tangent indices; ``dq_min``, ``dq_max`` (k,) [rad/s].
    """

    def __init__(self, nv: int, indices: np.ndarray, dq_min: np.ndarray, dq_max: np.ndarray):
        selection = np.eye(nv)[indices]
        self.indices = indices
        self.dq_min, self.dq_max = dq_min, dq_max
        self._G = np.vstack([selection, -selection])

    def compute_qp_inequalities(self, configuration, dt: float):
        return self._G, np.concatenate([dt * self.dq_max, -dt * self.dq_min])


class PinkResolver(RedundancyResolver):
    """Pink's QP differential IK as a first-order resolver (joint velocities)."""

    name = "pink"
    order = 1
    constraint_kinds = frozenset((ConstraintKind.JOINT_POSITION, ConstraintKind.JOINT_VELOCITY,
                                  ConstraintKind.POSITION, ConstraintKind.JOINT_ACCELERATION))
    description = "Pink: QP differential IK (pink.solve_ik) with configuration, velocity and position-type limits"
    tunables = (Tunable("kp", 1.0, 100.0, "log"), Tunable("config_limit_gain", 0.05, 1.0))
    constraint_tolerance = 1e-2  # ProxQP's default tolerance on the one-step displacement, per dt
    task_stacks = "weights"

    def __init__(
        self,
        *,
        kp: float = 15.0,
        feedforward: bool = True,
        solver: str = "proxqp",
        damping: float = 1e-12,
        lm_damping: float = 0.0,
        config_limit_gain: float = 0.5,
        asymmetric_velocity: str = "exact",
        safety_break: bool = True,
        solver_options: dict | None = None,
        level_weight: float = 1e-4,
    ):
        if _IMPORT_ERROR is not None:
            raise RedresError(f"pink: the package pin-pink cannot be imported ({_IMPORT_ERROR})")
        positive_number(kp, "pink: kp (task gain) [1/s]")
        if not isinstance(feedforward, (bool, np.bool_)) or not isinstance(safety_break, (bool, np.bool_)):
            raise InputError(f"pink: feedforward and safety_break must be True or False, got "
                             f"{feedforward!r} and {safety_break!r}")
        check_solver(solver)
        positive_number(damping, "pink: damping (Tikhonov)", allow_zero=True)
        positive_number(lm_damping, "pink: lm_damping", allow_zero=True)
        if positive_number(config_limit_gain, "pink: config_limit_gain") > 1.0:
            raise InputError(f"pink: config_limit_gain must lie in (0, 1] (Pink's range), got {config_limit_gain}")
        choice(asymmetric_velocity, ("exact", "symmetric"), "pink: asymmetric_velocity")
        if solver_options is not None and not isinstance(solver_options, dict):
            raise InputError(f"pink: solver_options must be a dict of back-end options, got {solver_options!r}")
        self.kp, self.feedforward, self.solver = float(kp), bool(feedforward), solver
        self.damping, self.lm_damping = float(damping), float(lm_damping)
        self.config_limit_gain, self.asymmetric_velocity = float(config_limit_gain), asymmetric_velocity
        self.safety_break, self.solver_options = bool(safety_break), solver_options
        if positive_number(level_weight, "pink: level_weight") > 1.0:
            raise InputError(f"pink: level_weight must lie in (0, 1] (a lower level weighs less), got {level_weight}")
        self.level_weight = float(level_weight)

    # ------------------------------------------------------------ set-up
    def reset(self, problem: Problem) -> None:
        super().reset(problem)
        dt = problem.dt
        self._gain = self.kp * dt  # Pink's task gain α (see the module docstring)
        if not 0.0 < self._gain <= 1.0:
            raise InputError(
                f"pink: the task gain kp·dt = {self._gain:.6g} must lie in (0, 1] "
                f"(kp = {self.kp} 1/s, dt = {dt} s): use kp <= {1.0 / dt:.6g}"
            )
        model = _pin.Model(problem.robot.model)  # a copy: our limits, not the model's
        n = model.nv
        boxes = problem.constraints.joint_boxes()
        q_lo, q_hi, v_lo, v_hi = boxes.q_lower, boxes.q_upper, boxes.dq_lower, boxes.dq_upper
        has_position, has_velocity = bool(boxes.has_position.any()), bool(boxes.has_velocity.any())
        limits: list[Any] = []
        self._position_index = np.flatnonzero(np.isfinite(q_lo) | np.isfinite(q_hi))
        if has_position:
            lower = np.where(np.isfinite(q_lo) | np.isfinite(q_hi), np.maximum(q_lo, -_BIG_BOUND), -_NO_LIMIT)
            upper = np.where(np.isfinite(q_lo) | np.isfinite(q_hi), np.minimum(q_hi, _BIG_BOUND), _NO_LIMIT)
            if not problem.robot.vector_space:  # nq ≠ nv: each joint's entry at its q index
                qi, lower_v, upper_v = problem.robot.q_index, lower, upper
                lower, upper = np.full(model.nq, -_NO_LIMIT), np.full(model.nq, _NO_LIMIT)
                lower[qi], upper[qi] = lower_v, upper_v
            model.lowerPositionLimit, model.upperPositionLimit = lower, upper
            limits.append(_ConfigurationLimit(model, config_limit_gain=self.config_limit_gain))
        else:
            nq = model.nq
            model.lowerPositionLimit, model.upperPositionLimit = np.full(nq, -_NO_LIMIT), np.full(nq, _NO_LIMIT)
        self._velocity_index = vidx = np.flatnonzero(np.isfinite(v_lo) | np.isfinite(v_hi))
        self._v_lo, self._v_hi = v_lo, v_hi
        self._velocity_mode = "none"
        if has_velocity and vidx.size:
            lo, hi = v_lo[vidx], v_hi[vidx]
            if np.allclose(-lo, hi, rtol=1e-12, atol=0.0) or self.asymmetric_velocity == "symmetric":
                vmax = np.full(n, _NO_LIMIT)
                vmax[vidx] = np.minimum(-lo, hi)
                if np.any(vmax[vidx] <= 0):
                    bad = int(vidx[np.argmax(vmax[vidx] <= 0)])
                    raise InputError(
                        f"pink: velocity box of joint {bad} [{v_lo[bad]}, {v_hi[bad]}] rad/s does not contain 0; "
                        f"Pink's symmetric VelocityLimit cannot express it (use asymmetric_velocity='exact')"
                    )
                model.velocityLimit = vmax
                limits.append(_VelocityLimit(model))
                self._v_lo[vidx], self._v_hi[vidx] = -vmax[vidx], vmax[vidx]
                self._velocity_mode = "pink-symmetric"
            else:
                limits.append(_BoxVelocityLimit(n, vidx, np.maximum(lo, -_NO_LIMIT), np.minimum(hi, _NO_LIMIT)))
                self._velocity_mode = "box"
        if position_type_rows(problem.constraints).size:
            limits.append(PositionTypeLimit(problem.constraints, self.config_limit_gain))
        self._acceleration = None
        a_max = np.full(n, np.inf)
        for block in problem.constraints.command_blocks:
            if block.kind is ConstraintKind.JOINT_ACCELERATION:
                np.minimum.at(a_max, block.index, block.bounds[1])
        if np.isfinite(a_max).any():  # Pink's own limit (module docstring); ≥ 1e20 means none to Pink
            self._acceleration = _AccelerationLimit(model, np.where(np.isfinite(a_max), a_max, 1e30))
            limits.append(self._acceleration)
        self._limits = limits  # [] (not None): Pink must not add the model's own limits
        pi = self._position_index
        g = self.config_limit_gain  # Pink's bounds on Δq are g (q_min − q) and g (q_max − q)
        qi = problem.robot.q_index[pi]  # the limited joints' entries in q
        self._diag_position = (pi, qi, g * model.lowerPositionLimit[qi], g * model.upperPositionLimit[qi]) \
            if has_position and pi.size else None
        self._diag_velocity = (vidx, self._v_lo[vidx], self._v_hi[vidx]) \
            if self._velocity_mode != "none" else None

        self._entries = self._translate_tasks(problem.task, model)
        self._tasks = [entry[1] for entry in self._entries]
        data = model.createData()
        q0 = np.zeros(model.nq)
        self._configuration = _pink.Configuration(model, data, q0, copy_data=False, forward_kinematics=False)
        self._model = model
        self._options = dict(self.solver_options or {})

    # ------------------------------------------------------------ step
    def _translate_tasks(self, task, model) -> list:
        """(kind, Pink task, rows of the stacked task, frame id) per redres task (module docstring)."""
        if isinstance(task, TaskStack):
            items = [(t, w, k) for k, lv in enumerate(task.levels) for t, w in zip(lv.tasks, lv.weights, strict=True)]
            rows = task.task_rows
        else:
            items, rows = [(task, 1.0, 0)], (slice(0, task.dim),)
        entries = []
        for (t, w, k), sl in zip(items, rows, strict=True):
            cost = float(np.sqrt(w * self.level_weight**k))
            common = {"lm_damping": self.lm_damping, "gain": self._gain}
            if isinstance(t, FramePositionTask):
                entry = ("position", _FrameTask(t.frame, position_cost=cost, orientation_cost=0.0, **common))
            elif isinstance(t, RelativePositionTask):
                entry = ("relative", _RelativeFrameTask(t.frame_b, t.frame_a, position_cost=cost,
                                                        orientation_cost=0.0, **common))
            elif isinstance(t, FramePoseTask):
                entry = ("pose", _FrameTask(t.frame, position_cost=cost, orientation_cost=cost, **common))
            elif isinstance(t, FrameOrientationTask):
                entry = ("orientation", _FrameTask(t.frame, position_cost=0.0, orientation_cost=cost, **common))
            elif isinstance(t, PostureTask) and t.joints == self.problem.robot.joint_names:
                entry = ("posture", _PostureTask(cost=cost, **common))
            else:
                raise UnsupportedTaskError(
                    f"pink: task type {type(t).__name__} is unsupported (supported: FramePositionTask, "
                    f"RelativePositionTask, FramePoseTask, FrameOrientationTask, PostureTask of every joint)"
                )
            frame = getattr(t, "frame", None)
            entries.append((*entry, sl, model.getFrameId(frame) if frame is not None else -1))
        return entries

    def _rotation_target(self, r_d: np.ndarray, w_d: np.ndarray) -> np.ndarray:
        """R_d, or exp(ω_d / K_P) R_d with the feed-forward folded in (first order, as for positions)."""
        R = _pin.exp3(r_d)
        return _pin.exp3(w_d / self.kp) @ R if self.feedforward else R

    # ------------------------------------------------------------ step
    def step(self, s: StepInput) -> Command:
        conf = self._configuration
        target = s.x_d + s.dx_d / self.kp if self.feedforward else s.x_d
        # A NaN or inf anywhere makes the sum non-finite. Python's sum over a 7-element
        # list costs a quarter of a µs, numpy's reductions and isfinite several µs
        # between Pink's calls, where the caches are cold (measured: 6 % of the step).
        if not isfinite(sum(s.q.tolist()) + sum(target.tolist())):
            raise NonFiniteError(  # never hand NaN to Pink's QP back-end
                f"pink: non-finite input at t = {s.t:.4f} s: q = {s.q}, target = {target}"
            )
        conf.update(s.q)  # Pink's own kinematics on its copy of the model
        for kind, task, rows, fid in self._entries:
            if kind == "position":
                task.set_target(_pin.SE3(conf.data.oMf[fid].rotation, target[rows]))
            elif kind == "relative":
                current = conf.get_transform(task.frame, task.root)
                task.set_target(_pin.SE3(current.rotation, target[rows]))
            elif kind == "pose":
                x_d, w_d = s.x_d[rows], s.dx_d[rows]
                task.set_target(_pin.SE3(self._rotation_target(x_d[3:], w_d[3:]), target[rows][:3]))
            elif kind == "orientation":
                task.set_target(_pin.SE3(self._rotation_target(s.x_d[rows], s.dx_d[rows]),
                                         conf.data.oMf[fid].translation))
            else:  # posture: every joint, in configuration order
                task.set_target(target[rows])
        dt = self.problem.dt
        if self._acceleration is not None:
            self._acceleration.set_last_integration(s.dq, dt)  # the velocity the next command changes
        try:
            v = _pink.solve_ik(conf, self._tasks, dt, solver=self.solver, damping=self.damping,
                               limits=self._limits, safety_break=self.safety_break, **self._options)
        except Exception as exc:  # Pink's and the back-ends' errors, reported as ours
            if isinstance(exc, RedresError):
                raise
            raise SolverError(
                f"pink: solve_ik failed at t = {s.t:.4f} s with back-end {self.solver!r}: "
                f"{type(exc).__name__}: {exc}",
                problem={"q": s.q.copy(), "target": target},
                detail=exc,
            ) from exc
        v = np.asarray(v, dtype=float)
        return Command(v, self._diagnostics(s.q, v, dt))

    def _diagnostics(self, q: np.ndarray, v: np.ndarray, dt: float) -> dict[str, float]:
        """Counts of rows on a limit: position (Pink's barrier bound) and velocity."""
        diag: dict[str, float] = {}
        if self._diag_position is not None:
            pi, qi, g_lo, g_hi = self._diag_position
            qs, dq = q[qi], dt * v[pi]
            gap = np.minimum(g_hi - self.config_limit_gain * qs - dq, dq - g_lo + self.config_limit_gain * qs)
            diag["n_active_position"] = float(np.count_nonzero(gap <= _ACTIVE_TOL))
        if self._diag_velocity is not None:
            vi, lo, hi = self._diag_velocity
            vs = v[vi]
            gap = np.minimum(hi - vs, vs - lo)
            diag["n_active_velocity"] = float(np.count_nonzero(gap <= _ACTIVE_TOL / dt))
        return diag
