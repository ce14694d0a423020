"""Recompute the tables of ``docs/fill_fraction.md`` from the reference closed form.

    python tools/fill_fraction_tables.py [periods|window|det|core|corner ...]

No argument prints all five (a few minutes of CPU on one core: the core table iterates
3000 tracers x 30 periods per row in plain Python).  Fixed seeds.
"""

from __future__ import annotations

import math
import sys

import numpy as np

from tumblerstudy.model import fill_closed_form as fc


def _filled(rng, n, ys):
    out = np.empty((0, 3))
    while out.shape[0] < n:
        p = rng.uniform(-1, 1, size=(8 * n, 3))
        out = np.vstack([out, p[(np.einsum("ij,ij->i", p, p) < 1) & (p[:, 1] < ys)]])
    return out[:n]


def periods():
    print("period range of the central section z = 0, in units of pi")
    for eps in (0.1, 0.2):
        ys_star = eps / math.sqrt(1 + eps * eps)
        print(f"eps = {eps}: non-twist central section above ys = {ys_star:.4f} "
              f"(f* = {fc.fill_of_surface(ys_star):.4f})")
        for f in (0.2, 0.3, 0.4, 0.5, 0.55, 0.6, 0.7, 0.8):
            lo, hi = fc.period_range(eps, fc.surface_height(f), 0.0)
            print(f"  f = {f:<5} [{lo / math.pi:.2f}, {hi / math.pi:.2f}]")


def window():
    print("fills (step 0.0025) where theta = pi has bulk period-one circles")
    for eps in (0.1, 0.15, 0.2):
        fs = [f for f in np.arange(0.2, 0.9001, 0.0025)
              if any(fc.bowl_radius(z, eps, math.pi, fc.surface_height(f))
                     for z in np.linspace(-0.99, 0.99, 199))]
        print(f"  eps = {eps}: f in [{min(fs):.4f}, {max(fs):.4f}]")


def det():
    print("det D Phi, (theta_z, theta_x) = (2.0, 2.5), 20000 uniform points")
    rng = np.random.default_rng(4)
    for f in (0.3, 0.5, 0.7):
        ys = fc.surface_height(f)
        for eps in (0.1, 0.2):
            d = []
            for p in _filled(rng, 20000, ys):
                q, s1 = fc.rotate_point(p, eps, ys, 2.0, "z")
                _, s2 = fc.rotate_point(q, eps, ys, 2.5, "x")
                if fc.CORNER in (s1, s2):
                    continue
                d.append(fc.volume_factor_rotation(p, eps, ys, 2.0, "z")
                         * fc.volume_factor_rotation(q, eps, ys, 2.5, "x"))
            d = np.array(d)
            print(f"  f = {f} eps = {eps}: mean {d.mean():.4f} +- {d.std() / math.sqrt(len(d)):.4f}"
                  f"  min {d.min():.3f}  max {d.max():.3f}  share det != 1 "
                  f"{(np.abs(d - 1) > 1e-12).mean():.2f}")


def _core_volume_z(eps, ys, n=4000):
    zl = math.sqrt(1 - ys * ys)
    z = (np.arange(n) + 0.5) / n * zl
    rc = np.clip(ys - eps * np.sqrt(1 - ys * ys - z * z), 0, None)
    return 2 * np.sum(math.pi * rc ** 2) * zl / n + 2 * math.pi * ((1 - zl) - (1 - zl ** 3) / 3)


def core():
    print("never-sheared volume fractions (3000 tracers, 30 periods)")
    rng = np.random.default_rng(3)
    for f in (0.6, 0.65, 0.7, 0.8, 0.9):
        ys = fc.surface_height(f)
        for eps in (0.1, 0.2):
            pts = _filled(rng, 3000, ys)
            inz = np.array([fc.in_core(p, eps, ys, "z") for p in pts])
            inx = np.array([fc.in_core(p, eps, ys, "x") for p in pts])
            rc = fc.core_ball_radius(eps, ys)
            never = []
            for tz, tx in ((math.pi, math.pi), (2.0, 2.7), (4.6, 5.1)):
                k = 0
                for p in pts:
                    q = p
                    ok = True
                    for _ in range(30):
                        if fc.touches_layer(q, eps, ys, tz, "z"):
                            ok = False
                            break
                        q, _ = fc.rotate_point(q, eps, ys, tz, "z")
                        if fc.touches_layer(q, eps, ys, tx, "x"):
                            ok = False
                            break
                        q, _ = fc.rotate_point(q, eps, ys, tx, "x")
                    k += ok
                never.append(k / len(pts))
            print(f"  f = {f} eps = {eps}: r_c {rc:.3f}  ball {rc ** 3 / f:.4f}  Core_z "
                  f"{_core_volume_z(eps, ys) / (f * 4 * math.pi / 3):.4f}  Core_z&x "
                  f"{(inz & inx).mean():.4f}  never (pi,pi) {never[0]:.4f}  (2.0,2.7) "
                  f"{never[1]:.4f}  (4.6,5.1) {never[2]:.4f}")


def corner():
    print("corner set of f < 1/2 (100000 uniform points)")
    rng = np.random.default_rng(80)
    for f in (0.2, 0.3, 0.4):
        ys = fc.surface_height(f)
        for eps in (0.1, 0.3):
            ws = fc.corner_width(eps, ys)
            zl = math.sqrt(1 - ys * ys)
            z = np.linspace(-zl, zl, 4001)
            L2 = np.clip(1 - ys * ys - z * z, 0, None)
            bound = np.trapezoid(eps * math.pi * np.minimum(ws * ws, L2) / 2, z)
            pts = _filled(rng, 100000, ys)
            k = sum(fc.streamline_state(p[0], p[1], p[2], eps, ys)[6] == fc.CORNER for p in pts)
            vf = f * 4 * math.pi / 3
            print(f"  f = {f} eps = {eps}: w* {ws:.4f}  corner fraction {k / len(pts):.5f} "
                  f"(lens bound {bound / vf:.5f})")


TABLES = {"periods": periods, "window": window, "det": det, "core": core, "corner": corner}

if __name__ == "__main__":
    for name in sys.argv[1:] or list(TABLES):
        if name not in TABLES:
            raise SystemExit(f"table: must be one of {', '.join(TABLES)}, got {name!r}")
        TABLES[name]()
