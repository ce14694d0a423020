"""Why each output that is not computed at any fill refuses ``fill != 0.5`` (one line each,
appended to the study's refusal; docs/fill_fraction.md sections 7 and 11).  Outputs computed at
any fill declare ``Output.any_fill`` (and ``Output.fill_refusal`` for knobs that hold at 1/2
only); this table holds the reasons of the others, in one place."""

HALF_FULL_ONLY = {
    "bowl_depth": "it compares with Eq. c_bowls, whose quadric bowls (constant c) hold only at "
                  "fill = 1/2",
    "fixed_points": "its search is bracketed by the shell points' closed-form bounds (Eq. "
                    "case1_rb2_ineq, case2_inequality_final), which hold only at fill = 1/2",
    "period_one_curves": "the curves are the intersections of the half-full bowls (Eq. c_bowls) "
                         "and caps of constant depth d, which hold only at fill = 1/2",
    "islands": "its elliptic points are the half-full shell points of section 4.2 and its "
               "surface sheets the half-full lens cap (not generalised; lyapunov's chaotic "
               "fraction runs at any fill)",
    "connections": "its manifolds start at the half-full hyperbolic shell points and lens cap",
    "homoclinic_critical": "it follows the half-full normally hyperbolic period-one curve",
    "transport": "its regions are the half-full invariant surface's bulk shell and lens cap",
}


def half_full_reason(name: str) -> str | None:
    """The reason output ``name`` holds at fill = 1/2 only, or ``None``."""
    return HALF_FULL_ONLY.get(name)
