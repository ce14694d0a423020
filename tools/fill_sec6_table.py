"""The README's table of the section 6 answer, from the archive of studies/fill_fraction_sec6.toml.

    tumblerstudy run studies/fill_fraction_sec6.toml -o fill_sec6.nc
    python tools/fill_sec6_table.py fill_sec6.nc

Per fill fraction: the mean chaotic fraction and the median Lyapunov exponent of the chaotic
seeds over the 8 protocols (shell rbar = 0.6 / 0.85), the median non-symmetric escape rate over
the 4 angle pairs (rbar = 0.85) and the share of its tracers lost to the corner set, the mean
mixing tau and bias in the bed, and the share of the bed never sheared
(tumblerstudy.dynamics.never_sheared, 20000 tracers x 30 periods, eps_x = 0.165, theta = pi, pi).
"""

import math
import sys

import numpy as np

import tumblerstudy as ts
from tumblerstudy.dynamics.never_sheared import ball_fraction, never_sheared_fraction


def main(path):
    ds = ts.open_archive(path).load().isel(eps_z=0)
    P = ("eps_x", "theta_z", "theta_x")
    print("| f | chaotic fraction (rbar 0.6 / 0.85) | median exponent | escape rate (non-sym.) "
          "| lost to corner set | tau | bias | never sheared (pi, pi) | ball r_c |")
    print("|---|---|---|---|---|---|---|---|---|")
    for f in ds.fill.values:
        s = ds.sel(fill=f)
        cf = [float(s.chaotic_fraction.sel(rbar=r).mean(P)) for r in (0.6, 0.85)]
        lm = float(s.lyapunov_median.median())
        ns = s.sel(eps_x=0.165, rbar=0.85)
        er = float(ns.escape_rate.median())
        lost = float(np.isnan(ns.escape_slope).mean())
        m = s.sel(rbar=0.85)
        ne, se = never_sheared_fraction(0.15, 0.165, math.pi, math.pi, float(f), 20000, 30)
        print(f"| {f:.2f} | {cf[0]:.2f} / {cf[1]:.2f} | {lm:.3f} | {er:.1e} | {lost:.2f} | "
              f"{float(m.tau.mean(P)):.2f} | {float(m.bias.mean(P)):.3f} | {ne:.4f} ± {se:.4f} | "
              f"{ball_fraction(0.165, float(f)):.4f} |")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "fill_sec6.nc")
