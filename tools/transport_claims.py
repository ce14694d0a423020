"""The paper's transport claims and the mixing puzzle, in numbers (docs/transport.md).

``python tools/transport_claims.py [--periods 200] [--spacing 0.01]``: eps = 0.15,
theta_z = pi; per (theta_x, rbar) the transport output's numbers for the x = z and x = -z
hemispheres with the layer as a third region, islands against sea, and the species
composition of the x = z hemispheres (mixing split x = 0).
"""

import argparse
import math

import numpy as np

from tumblerstudy.dynamics.island_grid import sheet_grid
from tumblerstudy.dynamics.transport import transport
from tumblerstudy.scenes.transport import _lobes

EPS = 0.15


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--periods", type=int, default=200)
    ap.add_argument("--spacing", type=float, default=0.01)
    ap.add_argument("--islands", action="store_true",
                    help="also the island-to-island paths (dynamics.island_paths, ~20 s)")
    ap.add_argument("--only-islands", action="store_true", help="only those")
    ap.add_argument("--only-tangle", action="store_true",
                    help="only the lobe measure against the flux across the layer "
                         "pseudo-separatrix (~2 min)")
    a = ap.parse_args(argv)
    if a.only_islands:
        return island_claim()
    if a.only_tangle:
        return tangle_claim(a.periods, a.spacing)
    n = a.periods
    for tx, rbs in ((math.pi, (0.58, 0.62, 0.9)), (0.95 * math.pi, (0.56, 0.62))):
        for rb in rbs:
            lob = _lobes({"eps_z": EPS, "eps_x": EPS, "theta_z": math.pi, "theta_x": tx,
                          "rbar": rb}) if rb < 0.67 else np.full(2, np.nan)
            print(f"theta_x = {tx / math.pi:.3g} pi, rbar = {rb:g}: lobe area bulk {lob[0]:.3g}, "
                  f"layer {lob[1]:.3g}")
            parts = ("x=z", "x=-z") + (("barrier",) if tx == math.pi and rb < 0.67 else ())
            for part in parts:
                r = transport(EPS, math.pi, tx, rb, part, n, a.spacing, layer=True)
                f = r.flux
                direct = f[0, 1] + f[1, 0]
                via = f[0, 2] + f[1, 2]
                r2 = transport(EPS, math.pi, tx, rb, part, n, a.spacing, layer=False)
                print(f"  {part:7s} measure {r.area.round(3)}; per period: bowl->other bowl "
                      f"{direct:.2e}, bowl->layer {via:.2e}; exchange across the plane (layer "
                      f"not split off) {r2.exchange[0, 1]:.4f}; memory n=10, 100, {n}: "
                      f"{r2.same[9]:.3f} {r2.same[min(99, n - 1)]:.3f} {r2.same[-1]:.3f}")
            for sp in (0.02, a.spacing):
                r = transport(EPS, math.pi, tx, rb, "islands", n, sp, layer=False)
                print(f"  islands (grid {sp:g}): measure {r.area.round(4)}; flux per period "
                      f"{r.flux[1, 0]:.2e}; islands' tracers that ever left: {r.escaped[1]:.3f}")
    # species composition of the x = z hemispheres (mixing split x = 0): the plateau
    for rb in (0.62, 0.9):
        species(rb, a.spacing)
    if a.islands:
        island_claim()


def tangle_claim(periods, spacing):
    """Lobe measure against the measured flux where the cap is split by the layer
    pseudo-separatrix (partition "tangle"), theta = pi."""
    for rb in (0.58, 0.62):
        lob, meas = _lobes({"eps_z": EPS, "eps_x": EPS, "theta_z": math.pi, "theta_x": math.pi,
                            "rbar": rb}, measure=True)
        r = transport(EPS, math.pi, math.pi, rb, "tangle", periods, spacing, layer=True)
        two = transport(EPS, math.pi, math.pi, rb, "tangle", periods, spacing, layer=False)
        f = r.flux
        print(f"tangle, rbar = {rb:g}: layer lobe area {lob[1]:.3g}, as measure {meas[1]:.3g} "
              f"(bulk {meas[0]:.3g}); measure of bowl/cap sides {r.area.round(4)}; per period: "
              f"cap -> other cap side {f[2, 3]:.3g} / {f[3, 2]:.3g}, bowl -> other bowl side "
              f"{f[0, 1]:.3g} / {f[1, 0]:.3g}, bowl -> other side's cap {f[0, 3]:.3g} / "
              f"{f[1, 2]:.3g}, cap -> other side's bowl {f[2, 1]:.3g} / {f[3, 0]:.3g}; the two "
              f"sides exchange {two.flux[0, 1]:.3g} / {two.flux[1, 0]:.3g}; memory n=10, 100, "
              f"{periods}: {two.same[9]:.3f} {two.same[min(99, periods - 1)]:.3f} "
              f"{two.same[-1]:.3f}")


def island_claim():
    """The layer tangle carries the transport between the KAM islands (dynamics.island_paths)."""
    from tumblerstudy.dynamics.island_paths import island_paths

    for tx, rb in ((math.pi, 0.6), (math.pi, 0.62), (math.pi, 0.64), (0.95 * math.pi, 0.6),
                   (0.95 * math.pi, 0.62)):
        try:
            r = island_paths(EPS, math.pi, tx, rb, periods=1000, spacing=0.01, near=0.05)
        except ValueError as e:
            print(f"islands, theta_x = {tx / math.pi:.3g} pi, rbar = {rb:g}: {e}")
            continue
        print(f"islands, theta_x = {tx / math.pi:.3g} pi, rbar = {rb:g} ({r.barrier}, {r.seeds} "
              f"seeds): arrived {r.arrived:.3f} (median {r.median_arrival:.0f} periods), never on "
              f"the cap {r.arrived_without_cap:.3f}, a direct crossing {r.arrived_direct:.3f}, "
              f"last change via the cap {r.last_via_cap:.3f}; {r.switches} side changes, "
              f"{r.switch_from_cap:.2f} from the cap, {r.switch_near_tangle:.3f} within 0.01 of "
              f"the layer manifolds (measure there {r.measure_near_tangle:.3f})")


def species(rb, spacing):
    """Species x < 0 in the hemisphere x > z, weighted by the invariant measure."""
    from tumblerstudy.dynamics import surface as sf

    grids = [sheet_grid(rb, EPS, s, spacing) for s in (0, 1)]
    pts = np.concatenate([g[0] for g in grids])
    w = np.concatenate([g[1] for g in grids])
    w = w / np.array([np.linalg.norm(sf._label_grad(p[0], p[1], p[2], EPS)) for p in pts])
    side = pts[:, 0] - pts[:, 2] > 0
    c = w[side & (pts[:, 0] < 0)].sum() / w[side].sum()
    plateau = (0.5 - c) ** 2 / 0.25
    print(f"rbar {rb:g}: species x < 0 in the hemisphere x > z: {c:.3f} (invariant measure); a plateau of I with "
          f"each hemisphere mixed and none exchanged: (0.5 - c)^2 / 0.25 = {plateau:.3f}")


if __name__ == "__main__":
    main()
