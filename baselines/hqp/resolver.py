"""``hqp``: the hierarchical QP with inequality tasks of Kanoun, Lamiraux and Wieber.

O. Kanoun, F. Lamiraux, P.-B. Wieber, "Kinematic control of redundant
manipulators: generalizing the task-priority framework to inequality task",
IEEE T-RO 27(4), 2011 — reference [23] of Proietti Pagnotta et al., who run it
with ρ² = 0.01 in two configurations: the tracking task first (†) and the
constraints first (‡). Here it is written in the second-order setting of the
rest of redres: the decision variable is x = q̈ [rad/s²].

The cascade of QPs itself (levels, slacks, how a level is kept below) is
:mod:`redres_baselines.hqp.cascade`.

The translation of the constraints (the heart of a fair comparison)
-------------------------------------------------------------------
Every redres constraint row is ``lower_i ≤ v_i ≤ upper_i`` on the virtual
variable ``v = c(q, q̇) + τ`` of (34)–(35), whose rate is affine in q̈:
``v̇ = A q̈ + k_c + τ̇`` (36)–(38). The QP sees the one-step (dt, forward
Euler) discretization of (34):

    lower ≤ v + dt (A q̈ + k_c + τ̇) ≤ upper
    ⇔  (lower − v)/dt − k  ≤  A q̈  ≤  (upper − v)/dt − k,    k = k_c + τ̇,

one inequality row per constraint row (the paper's two-threshold virtual
joint), with ±inf thresholds kept as one-sided rows. Nothing here looks at
the type of a constraint: joint position limits through Proposition 1
(``v = q̇ + k q``, thresholds k·q_min, k·q_max), joint velocity limits
(``v = q̇``: exactly ``q̇_min ≤ q̇_{k+1} ≤ q̇_max`` on the double integrator) and
the task-space sphere (``v = ḟ + k f``, f = r − ‖p − c‖) take this same
path, the data every method receives from :class:`~redres.constraints.ConstraintSet`.
A row whose gradient A_i vanishes (the sphere within its centre tolerance) is kept: q̈ cannot
move it, its slack says by how much it is violated (0 when inside), and it
constrains nothing below.

Cost. Most steps keep every constraint row inside its interval: the cascade
then solves each level in closed form (a least squares, exact) and calls the
QP back-end only for a level where a row would be active or violated (see
:mod:`redres_baselines.hqp.cascade`); the answers are those of the QPs. The step
fills its levels from the step's terms and checks them finite in one compiled
call (:func:`~redres_baselines.hqp.kernels.hqp_rows`); the cascade then
skips its own NaN check.

The task level is ``J q̈ = ẍ_d − J̇q̇ + K_D ė + K_P e`` (CLIK (42), K_P = 15,
K_D = 7 by default). ``priority="task-first"`` orders the levels
[task, constraints] (the paper's [23]†), ``"constraints-first"`` orders them
[constraints, task] ([23]‡).

Task stacks (``task_stacks = "priority"``): with a
:class:`~redres.tasks.TaskStack` of levels 1..p, each level is one equality
level of the cascade (its tasks' rows scaled by √w), in the stack's order.
``"task-first"`` orders them [task level 1, constraints, task levels 2..p]:
the main task keeps its place above the constraints, as in [23]†, and the
lower levels (a posture, say) never override a constraint;
``"constraints-first"`` orders them [constraints, task levels 1..p]. The
lexicographic cascade never degrades a level for a lower one. Diagnostics add
``slack_task<k>`` (‖w‖ of task level k ≥ 2).

Limits on the command (the datasheet's: blocks of kind ``JOINT_ACCELERATION``,
``JOINT_JERK``, ``JOINT_TORQUE``, and ``JOINT_VIABILITY``, see
:mod:`redres.command_bounds`) form one more level, the first in both
priorities: the robot's own limits come before any task, as a real
controller's bounds do. Its rows are the discrete-time box
``lower ≤ q̈ ≤ upper`` of :func:`redres.command_bounds.viable_box` (position,
velocity, viability, acceleration and jerk) and the torque rows
``τ_lo − h ≤ M_s q̈ ≤ τ_hi − h`` (M by CRBA, h by RNEA at q̈ = 0). The
viability rows, of the form (34), also go through the constraint level as
every other row; diagnostic ``slack_command`` (‖w‖ of that level). The
returned q̈ is clipped into the box (a move within the back-end's tolerance),
so that the acceleration and jerk limits hold to rounding.

Diagnostics per step: ``slack_task`` and ``slack_constraints`` (‖w_k‖ of each
level at the returned q̈: m/s² for the task, the units of v̇ for the
constraints), ``n_active`` (constraint rows active at the returned q̈: read from the QP back-end's duals, a
dual above ``active_tol`` relative to the largest one, and every row kept at
a violated value; 0 for a level solved in closed form, whose rows all hold
with zero duals), ``n_violated``
(constraint rows whose slack exceeds ``slack_tol·(1 + |C_i q̈|)``: the QP did
not keep them inside the discretized (34), because of a higher level or of the
ρ² trade-off). The back-end name is the ``solver`` parameter (recorded in the run's
settings: diagnostics are numeric).
"""

from __future__ import annotations

import math

import numpy as np

from redres.command_bounds import CommandBounds
from redres.constraints import ConstraintKind
from redres.priority import stack_rows
from redres.qp import DEFAULT_SOLVER, check_solver
from redres.resolver import Command, Problem, RedundancyResolver, StepInput
from redres.tunables import CLIK_GAINS, Tunable
from redres.validation import check_gain, choice, gain_vector, positive_number

from . import kernels
from .buffers import CascadeBuffers
from .cascade import Level, solve_hierarchy_detailed
from .levels import check_finite_levels

__all__ = ["HQPResolver", "PRIORITIES"]

PRIORITIES = ("task-first", "constraints-first")


class HQPResolver(RedundancyResolver):
    """Kanoun et al.'s hierarchical QP [23]: task and constraints as two priority levels.

    Second order (returns q̈ [rad/s²]). See the module docstring for the
    cascade, the regularization ρ² and the translation of the constraints.
    """

    name = "hqp"
    order = 2
    # the general form (34) whole, so every built-in kind and viability; the limits on the command as a level
    constraint_kinds = frozenset((*ConstraintKind.builtin(), ConstraintKind.JOINT_VIABILITY, *ConstraintKind.command()))
    description = "Hierarchical QP with inequality tasks (Kanoun et al. 2011, [23]); task-first or constraints-first"
    tunables = (*CLIK_GAINS, Tunable("rho2", 1e-4, 1.0, "log"))
    task_stacks = "priority"

    def __init__(
        self,
        *,
        priority: str = "task-first",
        rho2: float = 0.01,
        kp: float | np.ndarray = 15.0,
        kd: float | np.ndarray = 7.0,
        solver: str = DEFAULT_SOLVER,
        slack_tol: float = 1e-7,
        active_tol: float = 1e-6,
    ):
        choice(priority, PRIORITIES, "hqp: priority")
        positive_number(rho2, "hqp: rho2", allow_zero=True)
        positive_number(slack_tol, "hqp: slack_tol")
        positive_number(active_tol, "hqp: active_tol")
        check_gain(kp, "hqp: kp")
        check_gain(kd, "hqp: kd")
        check_solver(solver)
        self.priority = priority
        self.rho2 = rho2
        self.kp, self.kd = kp, kd
        self.solver = solver
        self.slack_tol = slack_tol
        self.active_tol = active_tol

    def reset(self, problem: Problem) -> None:
        super().reset(problem)
        m, n = problem.task.dim, problem.robot.n
        self._kp = gain_vector(self.kp, m, "hqp: kp")
        self._kd = gain_vector(self.kd, m, "hqp: kd")
        self._inv_dt = 1.0 / problem.dt
        r = problem.constraints.size
        self._r = r
        # level buffers, refilled in place each step
        self._C, self._lower, self._upper = np.zeros((r, n)), np.zeros(r), np.zeros(r)
        self._cons = Level(C=self._C, lower=self._lower, upper=self._upper, name="constraints")
        self._k = np.zeros(r)
        rows = stack_rows(problem.task)
        # the whole task (J, reference) as filled each step; one equality level per task level:
        # (A, b, rows, √w or None when the weights are 1), A and b these arrays when the task is one level
        self._J, self._ref = np.zeros((m, n)), np.zeros(m)
        self._stack = []
        tasks = []
        single = len(rows) == 1 and bool(np.all(rows[0][1] == 1.0))
        for k, (sl, sw) in enumerate(rows):
            size = sl.stop - sl.start
            A, b = (self._J, self._ref) if single else (np.zeros((size, n)), np.zeros(size))
            self._stack.append((A, b, sl, None if np.all(sw == 1.0) else sw))
            tasks.append(Level(A=A, b=b, name="task" if k == 0 else f"task{k + 1}"))
        self._single = single
        if r == 0:
            self._levels = tasks
            self._itasks, self._icons = list(range(len(tasks))), None
        elif self.priority == "task-first":
            self._levels = [tasks[0], self._cons, *tasks[1:]]
            self._itasks, self._icons = [0, *range(2, len(tasks) + 1)], 1
        else:
            self._levels = [self._cons, *tasks]
            self._itasks, self._icons = list(range(1, len(tasks) + 1)), 0
        self._cmd_bounds = CommandBounds.of(problem.constraints, problem.robot, problem.dt)
        self._command_level: Level | None = None
        if self._cmd_bounds is not None:  # the robot's limits first (module docstring)
            k = sum(b.size for b in self._cmd_bounds.torque)
            self._cmd_C, self._cmd_lower, self._cmd_upper = np.vstack([np.eye(n), np.zeros((k, n))]), \
                np.zeros(n + k), np.zeros(n + k)
            self._command_level = Level(C=self._cmd_C, lower=self._cmd_lower, upper=self._cmd_upper, name="command")
            self._levels = [self._command_level, *self._levels]
            self._itasks = [i + 1 for i in self._itasks]
            self._icons = None if self._icons is None else self._icons + 1
        self._itask = self._itasks[0]
        for level in self._levels:
            level.check(n)
        self._workspace = CascadeBuffers()  # the cascade's QP arrays, reused every step

    def step(self, s: StepInput) -> Command:
        cs = s.constraints
        # the levels' data, and one sum that is finite unless one of them (or v) is not
        total = kernels.hqp_rows(s.J, s.ddx_d, s.Jdot_dq, s.de, s.e, self._kp, self._kd, cs.A, cs.kc, cs.dtau, cs.v,
                                 cs.lower, cs.upper, self._inv_dt, self._J, self._ref, self._C, self._k,
                                 self._lower, self._upper)
        if not math.isfinite(total):
            check_finite_levels(self._levels)  # names the entry (nothing to name: an overflow of the sum)
        if not self._single:
            for A, b, rows, sw in self._stack:
                A[...] = self._J[rows]
                b[...] = self._ref[rows]
                if sw is not None:
                    A *= sw[:, None]
                    b *= sw
        command, bounds = self._command_level, self._cmd_bounds
        if command is not None and bounds is not None:
            self._fill_command(s, command, bounds)
        sol = solve_hierarchy_detailed(
            self._levels, s.dq.size, rho2=self.rho2, solver=self.solver, validate=False, check_finite=False,
            active_tol=self.active_tol, workspace=self._workspace,
        )
        ddq, slacks = sol.x, sol.slacks
        wt = slacks[self._itask]
        diag = {"slack_task": math.sqrt(wt.dot(wt))}
        if command is not None and bounds is not None:  # into the box: moves q̈ by at most the back-end's tolerance
            n = ddq.size
            ddq = np.minimum(np.maximum(ddq, self._cmd_lower[:n]), self._cmd_upper[:n])
            bounds.remember(ddq)
            diag["slack_command"] = math.sqrt(slacks[0].dot(slacks[0]))
        for k, i in enumerate(self._itasks[1:], start=2):
            w = slacks[i]
            diag[f"slack_task{k}"] = math.sqrt(w.dot(w))
        if self._icons is not None:  # a constraint level (r > 0)
            wc = slacks[self._icons]
            wc2 = wc.dot(wc)
            diag["slack_constraints"] = math.sqrt(wc2)
            diag["n_active"] = int(np.count_nonzero(sol.active[self._icons]))
            if wc2 == 0.0:  # every row inside its bounds: none violated
                diag["n_violated"] = 0
            else:
                diag["n_violated"] = kernels.count_violated(wc, self._C.dot(ddq), self.slack_tol)
        return Command(ddq, diag)

    def _fill_command(self, s: StepInput, level: Level, bounds: CommandBounds) -> None:
        """The command level's rows at this state: the box on q̈, then the torque rows (module docstring)."""
        n = s.dq.size
        C, lower, upper = self._cmd_C, self._cmd_lower, self._cmd_upper
        lower[:n], upper[:n], _ = bounds.box(s.q, s.dq)
        rows = bounds.torque_rows(s.q, s.dq)
        if rows is not None:
            C[n:], lower[n:], upper[n:] = rows
        finite = int(np.isfinite(upper).sum() + np.isfinite(lower).sum())
        if level.iu is None or level.il is None or level.iu.size + level.il.size != finite:
            level.check(n)  # which bounds are finite (fixed within a run; found at the first step)
