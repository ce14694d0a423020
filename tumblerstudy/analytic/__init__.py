"""Closed forms of the paper (Christov, Lueptow, Ottino & Sturman 2014), plain numpy.

Every function broadcasts over numpy arrays and xarray ``DataArray`` objects (xarray
in, xarray out), names the paper's equation label(s) in its docstring, and states the
domain where the formula describes real period-one points of the map.  Outside that
domain the formula's value is still returned; the companion flags
(:func:`bowl_valid`, ``ShellFixedPoints.valid``/``.exists``, :func:`kappa_valid`,
:func:`r_final_valid`) say where it means something.

* :mod:`.bowls` -- Eq. c_bowls (phi, c, d), bowl depths, Eq. y0_p1_fl (caps),
  resonant bowls, section 4.4 (optimal angles), Appendix B (c1 vs c3).
* :mod:`.shells` -- section 4.2: Eqs. xyz_soln_case1/2, case1_rb2_ineq,
  case2_inequality_final, the count of bulk period-one points on a shell.
* :mod:`.radial` -- section 3: Eqs. kappa_y2_ex_ez, psi_fl_x_rot, r_final.
"""

from .bowls import (AppendixB, bowl_depth, bowl_depth_below_layer, bowl_valid, c,
                    c1_less_than_c3_case, cap_y0, d, one_minus_c, optimal_theta, phi,
                    resonant_bowl_depths, worst_theta)
from .radial import kappa, kappa_from_point, kappa_valid, r_final, r_final_valid
from .shells import (DEGENERATE_TOL, ELLIPTIC, HYPERBOLIC, PARABOLIC, ShellFixedPoints,
                     shell_bounds, shell_bounds_case1, shell_bounds_case2,
                     shell_fixed_point_count, shell_fixed_points)

__all__ = [
    "phi", "c", "one_minus_c", "d", "bowl_valid", "bowl_depth", "bowl_depth_below_layer",
    "resonant_bowl_depths", "cap_y0", "optimal_theta", "worst_theta",
    "c1_less_than_c3_case", "AppendixB",
    "shell_fixed_points", "ShellFixedPoints", "shell_fixed_point_count", "shell_bounds",
    "shell_bounds_case1", "shell_bounds_case2", "DEGENERATE_TOL",
    "HYPERBOLIC", "ELLIPTIC", "PARABOLIC",
    "kappa", "kappa_valid", "kappa_from_point", "r_final", "r_final_valid",
]
