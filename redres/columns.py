"""The vocabulary of results: every column and diagnostic redres writes, with its unit and meaning.

One registry, read by the run logs (:mod:`redres.run_files`), the study
tables (:mod:`redres.study`, :mod:`redres.report`), the campaigns'
``runs.parquet`` (``redres_studies.campaign``), the CLI's help and the
reports' headings, so that one quantity has one name everywhere (σ_min is
``sigma_min``; IAE is ``iae``, in m·s).

A column lives in one or more *places*:

- ``"log"``: a run log (one row per sample; :meth:`SimulationLog.to_frame`);
- ``"study"``: a study table ``<study>.csv`` (one row per method) or its
  ``.timing.csv``;
- ``"campaign"``: a campaign's ``runs.parquet`` (one row per run);
- ``"diagnostic"``: a value a resolver returns in ``Command.diagnostics``
  at each step (a run log column of that name, or ``name1``, ``name2``, …
  for a vector).

A name ending in ``*`` is a family of columns: the prefix followed by a
1-based index (``q1``, ``q2``, …; a prefix ending in a letter) or by a
constraint row or family name (``margin:<row>``, ``max_violation_<family>``;
a prefix ending in ``:`` or ``_``). ``aliases`` are older names
still written beside the registered one where users may read them (e.g. the
campaign's ``min_sigma``); ``role`` groups diagnostics that measure one
thing under different names (``"task_scale"``: the fraction of the task kept,
read in the order registered).

Adding a column is one line in :data:`COLUMNS` below (or, from a plugin,
one call to :func:`register_column`)::

    _add("acc_ratio", "1", "largest |q̈| over the joint's limit", "campaign")

Units: SI, ``"1"`` for a dimensionless number, ``""`` for text, flags and
counts; ``"task"`` for the task's own units (m for position rows, rad for
orientation and joint rows) and ``"row"`` for a constraint row's (rad,
rad/s, m).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from .errors import InputError

__all__ = ["Column", "COLUMNS", "PLACES", "register_column", "column", "names", "heading", "with_role", "help_text",
           "unregistered"]

#: Where a column can appear (see the module docstring).
PLACES = ("log", "study", "campaign", "diagnostic")


@dataclass(frozen=True)
class Column:
    """One registered column: its name, unit, meaning, where it appears, older names, role, short label."""

    name: str
    unit: str
    meaning: str
    places: frozenset[str]
    aliases: tuple[str, ...] = ()
    role: str | None = None
    label: str | None = None

    @property
    def family(self) -> bool:
        """Whether the name stands for a family of columns (it ends in ``*``)."""
        return self.name.endswith("*")

    def matches(self, name: str) -> bool:
        """Whether ``name`` is this column, one of its aliases or (a family) one of its members."""
        if name == self.name or name in self.aliases:
            return True
        prefix = self.name[:-1]
        if not (self.family and name.startswith(prefix) and len(name) > len(prefix)):
            return False
        rest = name[len(prefix):]  # after "q": an index; after "margin:" or "max_violation_": a name
        return rest.isdigit() if prefix[-1].isalnum() else True


#: name → :class:`Column`, in registration order.
COLUMNS: dict[str, Column] = {}


def register_column(name: str, unit: str, meaning: str, places: str | Iterable[str], *,
                    aliases: Iterable[str] = (), role: str | None = None, label: str | None = None) -> Column:
    """Register a column (see the module docstring); returns it.

    Raises
    ------
    InputError
        An empty name or meaning, an unknown place, or a name or alias
        already registered with a different definition.
    """
    places = frozenset([places] if isinstance(places, str) else places)
    if not isinstance(name, str) or not name or not isinstance(meaning, str) or not meaning:
        raise InputError(f"a column needs a non-empty name and meaning, got name {name!r}, meaning {meaning!r}")
    if not places or not places <= set(PLACES):
        raise InputError(f"column {name!r}: places {sorted(places)} must be among {list(PLACES)}")
    entry = Column(name, unit, meaning, places, tuple(aliases), role, label)
    for taken in (name, *entry.aliases):
        known = next((c for c in COLUMNS.values() if taken == c.name or taken in c.aliases), None)
        if known is not None and known != entry:
            raise InputError(f"column {taken!r} is already registered as {known}")
    COLUMNS[name] = entry
    return entry


def _add(name: str, unit: str, meaning: str, *places: str, **kwargs) -> None:
    register_column(name, unit, meaning, places, **kwargs)


# ---- run logs: one row per sample k = 0..N
_add("t", "s", "time of the sample", "log")
_add("q*", "rad", "joint position q_j (a continuous joint: its angle in (−π, π])", "log")
_add("dq*", "rad/s", "joint velocity q̇_j", "log")
_add("ddq*", "rad/s²", "joint acceleration q̈_j commanded at the sample (NaN at the last)", "log")
_add("x*", "task", "task coordinate x_i", "log")
_add("xd*", "task", "desired task coordinate x_d,i", "log")
_add("margin:*", "row", "constraint row's margin c − threshold (negative: violated)", "log")
_add("step_time_us", "µs", "wall-clock time of the resolver call", "log")
_add("q_measured*", "rad", "joint position the controller measured (a plant such as sensed; absent under exact)",
     "log")
_add("dq_measured*", "rad/s", "joint velocity the controller measured (a plant such as sensed)", "log")
_add("tau_applied*", "N·m", "joint torque the plant applied over the period (dynamic, mujoco; before friction)",
     "log")

# ---- per-run results: study tables and campaigns
_add("study", "", "study name", "study")
_add("family", "", "scenario family", "campaign")
_add("robot", "", "robot name", "campaign")
_add("seed", "", "scenario seed", "campaign")
_add("method", "", "method id (a resolver with parameters)", "study", "campaign")
_add("resolver", "", "registered resolver name", "study", "campaign")
_add("plant", "", "the plant the run ran against (redres.plants: exact, sensed, ...)", "campaign")
_add("plant_params", "", "the plant's parameters as given (JSON; {}: its defaults)", "campaign")
_add("label", "", "method's display label", "study")
_add("params", "", "method's parameters (JSON)", "study", "campaign")
_add("status", "", "completed, failed, diverged, unsupported, unavailable or error", "study", "campaign")
_add("iae", "m·s", "integral of the main task's position error ‖x_d − x‖ over the run (the paper's IAE, "
     "which it quotes in m)", "study", "campaign", label="IAE")
_add("iae_orientation", "rad·s", "integral of the main task's orientation error (pose tasks only)",
     "study", "campaign", label="IAE orient.")
_add("paper_iae", "m·s", "the paper's IAE for the method (quoted there in m)", "study")
_add("paper_satisfied", "", "whether the paper reports the constraints kept", "study")
_add("satisfied", "", "completed with no constraint row violated", "study", "campaign", label="Constraints")
_add("max_violation", "row", "largest violation over every row and sample (≥ 0)", "study", "campaign",
     label="Max. violation")
_add("max_violation_*", "row", "largest violation of one constraint family (≥ 0)", "study", "campaign")
_add("violated", "", "names of the constraint rows violated at least once (space-separated)",
     "study", "campaign")
_add("n_violated_rows", "", "number of constraint rows violated at least once", "campaign",
     aliases=("violated_rows",))
_add("time_violated", "s", "time during which at least one row was violated", "campaign")
_add("sigma_min", "task²", "smallest σ_min diagnostic of the run (the smallest eigenvalue of J Jᵀ the "
     "damping reads)", "study", "campaign", "diagnostic", aliases=("min_sigma",), label="min σ_min")
_add("min_task_scale", "1", "smallest task scale the method logged (1 = full task)", "campaign")
_add("max_error", "m", "largest position error of the main task", "study", "campaign")
_add("max_error_orientation", "rad", "largest orientation error of the main task", "study", "campaign")
_add("min_distance", "m", "smallest distance between the collision pairs", "study")
_add("min_distance_time", "s", "time of min_distance", "study")
_add("min_distance_pair", "", "collision pair of min_distance", "study")
_add("n_steps", "", "number of steps with a finite command", "study", "campaign")
_add("failed_step", "", "sample at which a run ended early (empty if it completed)", "study", "campaign")
_add("error", "", "message of a run that did not complete", "study", "campaign")
_add("us_per_step_median", "µs", "median resolver call time", "study", "campaign")
_add("us_per_step_p95", "µs", "95th percentile of the resolver call time", "study", "campaign")
_add("run_s", "s", "wall-clock time of the whole run (its set-up, closed loop and log; not its re-runs)", "campaign")
_add("loop_s", "s", "wall-clock time of the run's closed loop (the simulation itself, with its log)", "campaign")
_add("rerun_steps", "", "steps simulated by the run's fragility re-runs (0: not re-run)", "campaign")
_add("rerun_loop_s", "s", "wall-clock time of the closed loops of the run's fragility re-runs", "campaign")
# how far a campaign row's verdict can be trusted (redres.tolerance, redres.fragility, its code)
_add("success_tolerance", "row", "the success tolerance the verdict used (redres.tolerance's label: one "
     "number in every unit, or FAMILY=VALUE,...)", "campaign")
_add("fragile", "", "whether a start moved by 1e-9 rad changed the verdict (redres.fragility)", "campaign")
_add("fragile_reasons", "", "why the verdict could flip: sigma_min, margin, diverged (space-separated; "
     "empty: not suspect, not re-run)", "campaign")
_add("fragile_verdicts", "", "the verdicts of the perturbed re-runs (space-separated)", "campaign")
_add("code_hash", "", "the code that computed the row (commit, commit+dirty:<source hash> or "
     "sources:<hash>)", "campaign")
# deployability (redres.deployability): only for robots with a limit profile
_add("acc_ratio", "1", "largest |q̈| over its limit, over joints and steps (NaN: no such limit)",
     "study", "campaign")
_add("jerk_ratio", "1", "largest |jerk| over its limit, jerk from consecutive commands", "study", "campaign")
_add("torque_ratio", "1", "largest |τ| over its limit, τ by RNEA on the logged q, q̇, q̈", "study", "campaign")
_add("tau_rate_ratio", "1", "largest |τ̇| over its limit (reported, not part of the verdict)", "study", "campaign")
_add("acc_ratio_j*", "1", "acc_ratio of joint j", "study", "campaign")
_add("jerk_ratio_j*", "1", "jerk_ratio of joint j", "study", "campaign")
_add("torque_ratio_j*", "1", "torque_ratio of joint j", "study", "campaign")
_add("tau_rate_ratio_j*", "1", "tau_rate_ratio of joint j", "study", "campaign")
_add("deployable", "", "succeeded, and acc, jerk and torque within the robot's limit profile (empty: no "
     "profile)", "study", "campaign", label="Deployable")
_add("unenforced", "", "the family's optional constraints the method cannot express, left out of its run "
     "(space-separated names; judged by the verdicts all the same)", "campaign")
# scenario parameters of campaigns (a family's own ones after them)
_add("q0", "rad", "start configuration (JSON)", "campaign")
_add("duration", "s", "trajectory duration", "campaign")
_add("sim_duration", "s", "simulated duration", "campaign")
_add("dt", "s", "time step", "campaign")
_add("radius", "m", "circle radius of the trajectory", "campaign")
_add("plane_u", "1", "first unit vector of the trajectory's plane (JSON)", "campaign")
_add("plane_w", "1", "second unit vector of the trajectory's plane (JSON)", "campaign")
_add("sphere_radius", "m", "radius of the obstacle sphere", "campaign")
_add("shrink", "1", "fraction the joint ranges are shrunk by", "campaign")
_add("balls", "", "number of obstacle balls", "campaign")
_add("ball_centers", "m", "centres of the obstacle balls, world frame (JSON, 3 per ball)", "campaign")
_add("ball_radii", "m", "radii of the obstacle balls (JSON)", "campaign")

# ---- diagnostics resolvers return at each step
_add("damping", "task²", "damping λ² used", "diagnostic")
_add("sigma_min_J", "task", "σ_min(J), the square root of sigma_min", "diagnostic")
_add("dv_virtual", "row", "virtual constraint correction per row", "diagnostic")
_add("weights", "1", "weight w_i per constraint row (43), times the guard's factor", "diagnostic")
_add("guard_passes", "", "passes of the step guard", "diagnostic")
_add("binding", "", "1 for each constraint row that binds", "diagnostic")
_add("task_scale", "1", "fraction of the task kept (1 = full task); the name for new methods", "diagnostic",
     role="task_scale")
_add("scale", "1", "SNS's task scale s", "diagnostic", role="task_scale")
_add("velocity_scale", "1", "GWLN's velocity-box factor κ", "diagnostic", role="task_scale")
_add("saturated", "", "1 for each saturated joint", "diagnostic")
_add("n_saturated", "", "number of saturated joints", "diagnostic")
_add("index", "1", "value of the null-space objective", "diagnostic")
_add("velocity_index", "1", "value of the null-space objective's velocity term", "diagnostic")
_add("n_set_aside", "", "number of constraint rows set aside", "diagnostic")
_add("step_scale", "1", "vjwln's guard factor per row (final weight over the weight of (43))", "diagnostic")
_add("n_outside", "", "vjwln: rows outside their threshold band", "diagnostic")
_add("damping_spared", "", "vjwln-robust: 1 where σ_min < ε but the undamped step kept every row, so no damping",
     "diagnostic")
_add("task_residual", "task/s²", "vjwln-robust: ‖J q̈ − (the CLIK's task acceleration)‖", "diagnostic")
_add("null_accel_norm", "rad/s²", "GPM: ‖q̈₀‖ before projection", "diagnostic")
_add("repulsive_index", "1", "GPM: value of the repulsive objective", "diagnostic")
_add("slack_task", "task/s²", "HQP: ‖w‖ of the task level's slack", "diagnostic")
_add("slack_constraints", "row", "HQP: ‖w‖ of the constraint level's slack", "diagnostic")
_add("n_active", "", "HQP: constraint rows active at the returned q̈", "diagnostic")
_add("n_violated", "", "HQP: constraint rows the returned q̈ violates", "diagnostic")
_add("n_active_position", "", "Pink: position limit rows active", "diagnostic")
_add("n_active_velocity", "", "Pink: velocity limit rows active", "diagnostic")
_add("iterations", "", "SNS: iterations of the step", "diagnostic")
_add("feasible", "", "SNS: 1 if the returned q̈ is in the shaped box", "diagnostic")
_add("ddq_lower", "rad/s²", "SNS: lower bound of the shaped box per joint", "diagnostic")
_add("ddq_upper", "rad/s²", "SNS: upper bound of the shaped box per joint", "diagnostic")
_add("bounds_conflict", "", "SNS: joints whose shaped bounds crossed", "diagnostic")
_add("slack_command", "rad/s²", "HQP: ‖w‖ of the command level's slack (the robot's limits on q̈)", "diagnostic")
_add("command_change", "rad/s²", "vjwln: ‖Δq̈‖ of the projection onto the limits on the command", "diagnostic")
_add("command_conflicts", "", "vjwln: joints whose state bounds did not fit the acceleration and jerk limits",
     "diagnostic")
_add("command_infeasible", "", "vjwln: 1 when the box and the torque rows had no common q̈ (the box kept)",
     "diagnostic")
_add("fallback", "", "SNS: 0 normal, else the infeasible step's fallback", "diagnostic")


def column(name: str, place: str | None = None) -> Column | None:
    """The registered column ``name`` is (its own name, an alias or a family member), or None.

    A diagnostic's vector columns ``name1``, ``name2``, … resolve to ``name``.
    ``place`` restricts the search to columns registered there.
    """
    chosen = [c for c in COLUMNS.values() if place is None or place in c.places]
    for entry in chosen:  # exact names and aliases before families
        if name == entry.name or name in entry.aliases:
            return entry
    for entry in chosen:
        if entry.matches(name):
            return entry
    stem = name.rstrip("0123456789")
    if stem != name:
        return next((c for c in chosen if "diagnostic" in c.places and c.name == stem), None)
    return None


def unregistered(columns: Iterable[str], place: str | None = None) -> list[str]:
    """The names among ``columns`` that :func:`column` does not know (in ``place``)."""
    return [str(c) for c in columns if column(str(c), place) is None]


def names(place: str) -> list[str]:
    """The registered names of ``place`` (families with their ``*``)."""
    if place not in PLACES:
        raise InputError(f"place {place!r}: expected one of {list(PLACES)}")
    return [c.name for c in COLUMNS.values() if place in c.places]


def heading(name: str) -> str:
    """A column's heading in reports: its label (or name) and unit, e.g. ``"IAE [m·s]"``."""
    entry = column(name)
    if entry is None:
        raise InputError(f"column {name!r} is not registered in redres.columns")
    shown = entry.label or entry.name
    return f"{shown} [{entry.unit}]" if entry.unit and entry.unit not in ("row", "") else shown


def with_role(role: str) -> tuple[str, ...]:
    """The diagnostics of ``role``, in registration order (e.g. the task-scale keys)."""
    return tuple(c.name for c in COLUMNS.values() if c.role == role)


def help_text(place: str) -> str:
    """The columns of ``place`` as lines ``name [unit]: meaning`` (CLI help)."""
    lines = []
    for name in names(place):
        entry = COLUMNS[name]
        unit = f" [{entry.unit}]" if entry.unit else ""
        also = f" (also written as {', '.join(entry.aliases)})" if entry.aliases else ""
        lines.append(f"  {name}{unit}: {entry.meaning}{also}")
    return "\n".join(lines)
