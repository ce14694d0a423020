"""Fit the polynomial coefficients of ``tumblerstudy/model/fastmath.py`` (mpmath Remez).

    python tools/fit_fastmath.py [--digits 40]

Prints the coefficients (rounded to double) of the three reduced-range kernels

* ``sin r = r + r z S(z)``,                ``z = r^2``, ``|r| <= pi/4``;
* ``cos r = 1 - z/2 + z^2 C(z)``,          ``z = r^2``, ``|r| <= pi/4``;
* ``atan t = t + t z P(z)``,               ``z = t^2``, ``|t| <= tan(pi/8)``;

each a minimax fit of the *relative* error of the final function (the weight turns
the error of ``S``, ``C``, ``P`` into units of the function value).  The Remez exchange
runs on the exact functions, summed from their power series in mpmath (exact to the
working precision on these ranges; the closed forms would cancel as z -> 0).  The
interval is widened by 2 % so that the rounding of the argument reduction (which can
push ``r`` or ``t`` a hair past the nominal bound) stays inside the fitted range.
Re-run this only to change a degree; ``tumblerstudy/model/fastmath.py`` holds the
printed numbers and ``tests/test_fastmath.py`` measures the resulting ulp error.
"""

from __future__ import annotations

import argparse

import mpmath as mp


def remez(f, w, a, b, n, iters=30, grid=4000):
    """Minimax polynomial ``p`` of degree ``n`` minimising ``max |w (f - p)|`` on ``[a, b]``."""
    # initial reference: Chebyshev extrema
    ref = [(a + b) / 2 - (b - a) / 2 * mp.cos(mp.pi * i / (n + 1)) for i in range(n + 2)]
    xs = [a + (b - a) * mp.mpf(k) / grid for k in range(grid + 1)]
    fx = [f(x) for x in xs]
    wx = [w(x) for x in xs]
    coef = None
    last = None
    for _ in range(iters):
        M = mp.matrix(n + 2, n + 2)
        rhs = mp.matrix(n + 2, 1)
        for i, x in enumerate(ref):
            for k in range(n + 1):
                M[i, k] = x ** k
            M[i, n + 1] = (-1) ** i / w(x)
            rhs[i] = f(x)
        sol = mp.lu_solve(M, rhs)
        coef = [sol[k] for k in range(n + 1)]
        E = sol[n + 1]
        err = [wx[j] * (fx[j] - mp.polyval(coef[::-1], xs[j])) for j in range(len(xs))]
        # local extrema of the error with alternating sign: one per sign run
        runs = []
        cur = [0]
        for j in range(1, len(xs)):
            if mp.sign(err[j]) == mp.sign(err[cur[0]]) or err[j] == 0:
                cur.append(j)
            else:
                runs.append(cur)
                cur = [j]
        runs.append(cur)
        ext = [max(r, key=lambda j: abs(err[j])) for r in runs]
        while len(ext) > n + 2:  # drop the smaller end
            if abs(err[ext[0]]) < abs(err[ext[-1]]):
                ext = ext[1:]
            else:
                ext = ext[:-1]
        if len(ext) < n + 2:
            break
        ref = [xs[j] for j in ext]
        emax = max(abs(e) for e in err)
        if last is not None and abs(emax - abs(E)) < mp.mpf("1e-3") * emax:
            break
        last = emax
    emax = max(abs(e) for e in err)
    return coef, emax


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--digits", type=int, default=40)
    ap.add_argument("--sin", type=int, default=5, help="degree of S in z")
    ap.add_argument("--cos", type=int, default=5, help="degree of C in z")
    ap.add_argument("--atan", type=int, default=10, help="degree of P in z")
    ap.add_argument("--widen", type=float, default=1.02)
    args = ap.parse_args()
    mp.mp.dps = args.digits
    wd = mp.mpf(args.widen)
    tiny = mp.mpf("1e-30")

    # sin: S(z) = (sin r - r) / (r z); relative error of sin ~ z * dS (sin r ~ r)
    zs = (mp.pi / 4 * wd) ** 2

    def S(z):  # sum_{k>=1} (-1)^k z^(k-1) / (2k+1)!
        return mp.fsum((-1) ** k * z ** (k - 1) / mp.factorial(2 * k + 1) for k in range(1, 40))

    def wS(z):
        r = mp.sqrt(max(z, tiny))
        return r * z / mp.sin(r)

    # cos: C(z) = (cos r - 1 + z/2) / z^2; relative error ~ z^2 dC / cos r
    def C(z):  # sum_{k>=2} (-1)^k z^(k-2) / (2k)!
        return mp.fsum((-1) ** k * z ** (k - 2) / mp.factorial(2 * k) for k in range(2, 40))

    def wC(z):
        r = mp.sqrt(max(z, tiny))
        return z * z / mp.cos(r)

    # atan: P(z) = (atan t - t) / (t z); relative error ~ z dP t / atan t
    za = (mp.tan(mp.pi / 8) * wd) ** 2

    def P(z):  # sum_{k>=1} (-1)^k z^(k-1) / (2k+1)
        return mp.fsum((-1) ** k * z ** (k - 1) / (2 * k + 1) for k in range(1, 200))

    def wP(z):
        t = mp.sqrt(max(z, tiny))
        return t * z / mp.atan(t)

    for name, f, w, hi, n in (("SIN", S, wS, zs, args.sin), ("COS", C, wC, zs, args.cos),
                              ("ATAN", P, wP, za, args.atan)):
        floor = w(hi) * mp.mpf("1e-2")  # the weight vanishes at 0: keep the system regular

        def wf(z, w=w, floor=floor):
            return max(w(z), floor)

        coef, emax = remez(f, wf, mp.mpf(0), hi, n)
        print(f"# {name}: degree {n} in z on [0, {mp.nstr(hi, 8)}], max weighted (relative) "
              f"error {mp.nstr(emax, 4)}")
        print(f"_{name} = (")
        for c in coef:
            print(f"    {float(c)!r},")
        print(")")


if __name__ == "__main__":
    main()
