"""``redres bench``: per-step compute cost of every registered resolver beside Pink.

Methodology (one process, one resolver at a time, :func:`time.perf_counter`):

1. *Record.* The scenario is built afresh and the resolver runs in the
   simulator for ``warmup + blocks·K`` steps (this run is also the warm-up of
   imports, caches and the QP back-ends). Its wall time divided by the steps is
   ``sim_us_per_step`` (simulator loop with logging and margins).
2. *Replay (resolver cost).* The recorded states (q, q̇, t) of that run are
   turned into :class:`~redres.resolver.StepInput` objects (kinematics and
   constraint terms evaluated once, then frozen copies), the resolver is
   ``reset`` and fed the first ``warmup`` inputs untimed, then ``blocks``
   timed blocks of ``K`` consecutive inputs: the resolver sees exactly the
   sequence of its own run. One block's time / K is one sample; the columns
   ``us_per_step_median``, ``_p95``, ``_min`` are over the blocks [µs].
3. *Loop (full control step).* A fresh run of the closed loop
   (:func:`redres.loop.run_loop`, the one the simulator uses) from the start
   state: kinematics (``Robot.update``), task map, trajectory, constraint
   evaluation, resolver, run-safety checks, integration; no logging, a
   block-timing observer. Same warm-up and blocks: ``loop_us_median``,
   ``_p95``, ``_min``. Pink computes its own kinematics inside ``step``, so
   only the loop cost compares like with like.
4. *Call (controller latency).* :func:`~.timing.controller_latency`: a
   :class:`redres.OnlineController` driven from a hand-written loop as a
   robot's control loop drives it (``out = step(t, q, q̇)``, then
   ``q, q̇ = out.q, out.dq``), each of the same number of steps timed alone:
   ``call_us_median``, ``_p99``, ``_max`` [µs] over the calls of one run, and
   ``call_best_us_*`` over each call's fastest of ``call_repeats`` runs (a
   shared machine's preemptions hit random calls; a call slow in every run
   is slow by itself).

5. *Paired ratios.* A ratio between two rows (two scenarios, or two
   methods) compares moments of the run minutes apart, over which a shared
   machine's speed drifts; :mod:`~.paired` times each ratio a target is set
   on again in rounds, both sides back to back in alternating order, and the
   targets read the median of the rounds' ratios (the rows keep their own
   medians).

The garbage collector is disabled inside timed blocks. Every method on every
scenario is a row with its ``status``: ``completed``; ``unavailable`` (its
plugin or a package it needs cannot be loaded); ``unsupported`` (it refuses
a constraint type); ``failed`` / ``diverged`` (a redres error, or the
recording run ended early); ``error`` (any other exception). The status
follows from the exception's type; ``message`` says why.

Scenarios (``SCENARIOS``):

- ``table3``: Case I, 7 DOF, position box (r = 7); ``table4``: plus the velocity
  box (r = 14); ``table4-acc``: plus a joint acceleration box (a limit on the
  command, which each method enforces its own way or refuses); ``table5``:
  Case II, dual arm (n = 14), one sphere row (r = 1); ``case3``: Case III
  (Case I with a ball on the elbow's path: the position box (48) and one
  distance row over the four link capsules against the ball, r = 8; coal's
  distances evaluated every step).
- ``dof-7``, ``dof-14``, ``dof-28``: the Table-1 DH rows repeated 1, 2, 4 times
  on the +y Baxter mount, start = Table 2's Case I vector repeated, a 0.05 m
  quintic circle in 10 s, position box (48) repeated (r = n).
- ``cons-28``, ``cons-56``: Table 4's arm and constraints plus 14 resp. 42
  linear joint-coupling rows ``|q_i ± q_j − (q_i ± q_j)(q0)| ≤ 1 rad``
  (a :class:`~redres.constraints.PositionConstraint` with its exact constant
  gradient: state-dependent virtual variables, no finite differences), so
  r = 7, 14, 28, 56 on the same arm (with ``table3``/``table4``). Joint couplings
  are rows every method that takes general constraints can express, whose
  evaluation cost is negligible, so the series measures the resolvers.

``run_bench`` also times the whole studies (``run_study`` on table3–table5 for
every method, the work of ``redres reproduce`` without writing reports), the
real commands (each its own process) and profiles the ``vjwln`` step on
Table 4's scenario.

Modules: ``scenarios`` (the scenarios), ``timing`` (one row: recording,
replay, loop), ``profile`` and ``kernels`` (where a step spends its time),
``costs`` (whole studies and commands), ``paired`` (ratios timed side by side), ``targets``, ``figures`` and
``report`` (``bench.md``), ``run`` (:func:`run_bench`).
"""

from .run import COLUMNS, run_bench
from .scenarios import REFERENCE, SCENARIOS, VARIANTS, BenchScenario
from .timing import BenchSettings, time_resolver

__all__ = ["BenchScenario", "BenchSettings", "SCENARIOS", "REFERENCE", "VARIANTS", "COLUMNS", "run_bench",
           "time_resolver"]
