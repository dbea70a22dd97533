"""The prose of the reproduction report that states choices, generated from the code.

The numbers in the choices come from the code that makes them (the
simulator's step, the metrics' tolerance, the proposed scheme's defaults,
the sphere's centre tolerance); each method's note comes from its resolver
class (docstring summary, declared guarantee and tolerance) and its spec in
the study, plus the study's own set-up notes (:data:`paper.SETUP_NOTES`).
"""

from __future__ import annotations

import inspect

import numpy as np

from redres.constraints import JointPositionLimits, SphereConstraint
from redres.resolver import get_resolver_class, make_resolver
from redres.study import StudyResult
from redres.tolerance import SUCCESS_TOLERANCE

from . import scenarios as paper

__all__ = ["DIFFERENCE_NOTES", "NOTATION", "choices", "method_notes"]


# Why a verdict can differ, for the cells where it did in our runs; a cell that
# starts to differ without a note here is still listed, with no explanation.
DIFFERENCE_NOTES: dict[tuple[str, str], str] = {
    ("table5", "hqp-task-first"): (
        "The relative task can be met by arm B alone, so with the task first the constraint level "
        "still finds room to keep tool A in its sphere; the paper's [23]† lost both the sphere and "
        "the task (IAE .397 m), which our cascade does not reproduce. The paper does not say how it "
        "translated the sphere for [23]; ours is the one-step discretization of (34)."),
}


def choices() -> list[tuple[str, str]]:
    """Where the paper is silent: the choices, stated once, with the values the code uses."""
    vj = make_resolver("vjwln").get_params()
    box = paper.case_one().constraints[0]
    gain = box.gain if isinstance(box, JointPositionLimits) else float("nan")
    tol = SphereConstraint("tool", np.zeros(3), 1.0).center_tolerance  # as a fraction of the radius
    return [
        ("Plant and discretization",
         f"A double integrator with the command held over each {paper.DT * 1e3:g} ms step (exact "
         "zero-order hold); first-order methods (GWLN, Pink) command the velocity over the step. The "
         "paper's Simulink solver is not named; see the IAE section for what this changes."),
        ("IAE", f"∫‖x_d − x‖ dt over the {paper.DURATION:g} s, trapezoidal rule on the "
         f"{paper.DT * 1e3:g} ms samples [m·s; the paper quotes it as m]."),
        ("Trajectories", "Every circle starts at the forward kinematics of Table 2's joint vector (zero "
         "initial error), at angle π/2, counter-clockwise seen from +z, with quintic timing over "
         f"{paper.DURATION:g} s (see the set-up facts below). Case II's relative position is expressed "
         "in tool A's frame."),
        ("Satisfied", "A method satisfies the constraints when every sample of every row has a margin "
         f"of at least −tol, the success tolerance: {SUCCESS_TOLERANCE.describe()} (QP back-ends stop at "
         "a bound up to their round-off). The raw maximum violation is in every table; a method's own "
         "declared tolerance is listed beside it, never used instead."),
        ("Proposition 1 gain", f"k = {gain:g} for every position-type constraint (the paper's choice)."),
        ("Direction in the weights (43)", "The sign of the previous step's ν = J_vᵀ(J_vW⁻¹J_vᵀ)⁻¹b "
         "(Theorem 1 writes v̇_i = w_i ν_i); the first step uses a predictor pass with unit weights. "
         "The previous step's v̇ alone chatters at a stopped limit (w = 0 ⇒ v̇ = 0 ⇒ next w = 1). "
         + ("For r > n the realized rate T_c q̈ + k differs from the WLN's v̇ (Section 3.5), and a row "
            "the WLN moves away from its limit may still be carried toward it: the weight is the smaller "
            "of those read from ν and from the previous step's realized rate (`realized_direction`). "
            "This changes Table 4's `vjwln` row (r = 14 > n = 7) in the third digit of its IAE and "
            "keeps its verdict; `realized_direction=False` gives the row of the paper's reading."
            if vj.get("realized_direction") else "")),
        ("Step guard", "Theorem 1 is continuous-time; with a step dt a row whose weight has not yet "
         "vanished can cross its threshold within one step once dt·|ν_i| > (π/2)α. "
         + (f"The proposed scheme scales such a row's weight so that it uses at most "
            f"{vj['step_fraction']:g} of its room per step and solves again (`step_guard`; it never "
            "acts in Tables 3–5; see reports/ROBUSTNESS.md for the random scenarios where it does)."
            if vj.get("step_guard") else "Off in this run (`step_guard=False`).")),
        ("Two-sided rows", "A box is one virtual joint with two thresholds; the distance in (44) is to "
         "the threshold the row is heading for."),
        ("W_p for r > n (46)", f"W_p + {_g(vj['wp_regularization'])}·I: with every w_i = 1, (46) gives "
         "W_p = 0 and T_cᵀW_pT_c is singular; the regularized weights make T_c^# the plain left "
         "pseudoinverse far from the limits."),
        ("Damping (Remark 4, eq. 13)", "λ² = (1 − σ/ε)λ_max² when σ = σ_min(J_vW⁻¹J_vᵀ) < ε, with "
         f"ε = λ_max = {_g(vj['damping'])} (the paper's single 'λ = 1e-6', compared with σ_m in its text)."),
        ("Sphere (50)", "The paper's distance form r − ‖p_A − c_S‖ ≥ 0 through Proposition 1. Its "
         f"direction is undefined at the centre, where the run starts: within {tol * 100:g} % of the radius of "
         "the centre the row reports a zero gradient and the proposed scheme sets it aside for that step "
         f"(its margin is then ≥ {(1 - tol) * 100:g} % of the radius). The squared distance, smooth everywhere, "
         "was the alternative; its gradient −2(p_A − c_S)ᵀJ shrinks to zero near the centre, so T_c's row "
         "and ‖T_c⁻¹‖ ∝ 1/‖p_A − c_S‖ degenerate over a whole neighbourhood of the start (while "
         "developing, that run ended on a singular J_vW⁻¹J_vᵀ within the first steps)."),
        ("Constraint translation for QP methods", "The one-step discretization of (34): "
         "lower ≤ v + dt(Aq̈ + k_c + k_t) ≤ upper, identical for joint positions (through Proposition 1), "
         "velocities and the sphere (see each baseline's module docstring)."),
    ]


#: The paper's notation, corrected where it is inconsistent (checked numerically).
NOTATION = [
    "Eqs. (28)–(31) swap the roles of the two gradients. Consistently, the rows of T_c are ∂c_i/∂q̇ "
    "(they multiply q̈), k_c,i = (∂c_i/∂q)·q̇ (zero when c_i depends on q̇ only) and k_t,i = dτ_i/dt.",
    "The paper writes both the virtual variable and its derivative as q̇_v. The virtual variable is "
    "v_i = c_i(q, q̇) + τ_i(t) (35); the WLN solution (40) gives its derivative v̇. The weights (43)–(44) "
    "use v_i − τ_c,i for the distance and the sign of v̇_i for the direction; since v̇ is this step's "
    "output, the direction comes from the previous step (see the choices above).",
    "A joint position limit through Proposition 1 with k = 1 is c_i = q̇_i, τ_i = q_i, τ_c,i = q_min,i "
    "(the text's 'q̇_min' is a typo), so v_i = q̇_i + q_i ≥ q_min,i, and the upper limit mirrors it. "
    "Each joint's pair of limits is one virtual joint with two thresholds: r = 7 in Table 3 and 14 "
    "with the velocity boxes (Remark 5).",
    "Case II's relative Jacobian includes the rotation of tool A's frame: with d = p_B − p_A, "
    "J_rel = R_Aᵀ [−J_pA + S(d) J_ωA, J_pB] (A's seven columns first), checked against finite "
    "differences in the tests.",
]


def _g(value: float) -> str:
    """A number as the prose writes it: 1e-6, not 1e-06."""
    return f"{value:g}".replace("e-0", "e-").replace("e+0", "e+")


def method_notes(results: list[StudyResult]) -> list[str]:
    """How each method of these results meets the constraints, from its class and its spec."""
    lines, seen = [], set()
    for res in results:
        for spec in res.study.methods:
            if spec.method in seen:
                continue
            seen.add(spec.method)
            try:
                cls = get_resolver_class(spec.resolver)
            except Exception as exc:  # an added plugin that is gone: say so, do not stop the report
                lines.append(f"- `{spec.method}`: resolver {spec.resolver!r} unavailable ({exc}).")
                continue
            summary = (inspect.getdoc(cls) or cls.description).split("\n\n")[0].replace("\n", " ")
            params = ", ".join(f"{k} = {v!r}" for k, v in spec.params.items()) or "its defaults"
            guarantee = (f"declares that it keeps the constraints, to within {_g(cls.constraint_tolerance)} "
                         "in their units" if cls.enforces_constraints
                         else "carries no guarantee of keeping the constraints")
            refused = [r.study.name for r in results
                       if spec.method in set(r.table["method"])
                       and r.table.set_index("method").loc[spec.method, "status"] == "unsupported"]
            note = paper.SETUP_NOTES.get(spec.method, "")
            lines.append(f"- `{spec.method}` (`{spec.resolver}` with {params}): {summary} It {guarantee}; "
                         f"its translation of the constraints is in the docstring of `{cls.__module__}`."
                         + (f" It refuses the constraints of {', '.join(refused)} (`supports()`)." if refused else "")
                         + (f" {note}" if note else ""))
    return lines
