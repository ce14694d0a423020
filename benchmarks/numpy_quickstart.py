"""The quickstart study as a plain vectorised numpy script (what a user might write instead).

    python benchmarks/numpy_quickstart.py

24 protocols (eps_x in 6 steps from 0.15 to 0.165, rbar 0.6..0.9) x 20 tracers on the shell
rbar x 1000 periods of the closed form of Appendix A (numpy's libm sin/cos/arctan2, all lanes
at once), then the least-squares slope of each tracer's bulk radius: the baseline of
``benchmarks/bench_first_contact.py``.  Not a reference for the numbers (the framework's
escape_rate uses the transect seeding and a windowed estimator); the same work.
"""

import numpy as np


def advance(a, y, b, eps, theta):
    L2 = (1 - b) * (1 + b)
    dlt = eps * np.sqrt(np.maximum(L2 - a * a, 0))
    u = y + dlt
    lay = u > 0
    e2 = eps * eps
    W = 1 - (a * a + y * y + b * b)
    W = np.where(W < 1e-15, 0, W)
    D = np.clip(np.where(lay, -y * (u + dlt) / e2, W / (1 - e2)), 0, L2)
    A2 = np.clip(np.where(lay, a * a + (u / eps) ** 2, a * a + (-y - dlt) * (-y + dlt) / (1 - e2)), 0, L2)
    A = np.sqrt(A2)
    al = np.arctan2(A, eps * np.sqrt(D))
    T = eps * np.pi + 2 * al
    ang = np.arctan2(a, np.where(lay, u / eps, -y))
    s = np.where(lay, np.minimum(eps * (ang + np.pi / 2), eps * np.pi),
                 np.clip(eps * np.pi + al - ang, eps * np.pi, T))
    rb = np.sqrt(np.where(lay, np.maximum(1 - (1 - e2) * D, 0), a * a + y * y + b * b))
    s = np.mod(s + theta, T)
    inl = s < eps * np.pi
    ph = np.where(inl, s / eps - np.pi / 2, al - (s - eps * np.pi))
    sn, cs = np.sin(ph), np.cos(ph)
    c = A * cs
    rt = np.sqrt(np.where(inl, D + c * c, A2 + e2 * D))
    den = c + rt
    yl = np.where(den > 0, -eps * D / np.where(den > 0, den, 1), 0)
    an = np.where(inl, A, rt) * sn
    yn = np.where(inl, yl, -rt * cs)
    deg = L2 <= 0
    return np.where(deg, 0, an), np.where(deg, 0, yn), rb


def main(tracers=20, periods=1000):
    ex, rbar = np.meshgrid(np.linspace(0.15, 0.165, 6), [0.6, 0.7, 0.8, 0.9], indexing="ij")
    ex, rbar = np.repeat(ex.ravel(), tracers), np.repeat(rbar.ravel(), tracers)
    ez = np.full_like(ex, 0.15)
    k = np.arange(ex.size) % tracers
    phi = np.pi * (k + 0.5) / tracers                     # a transect on the shell, bulk side
    x, y, z = rbar * np.cos(phi) * 0.5, -rbar * np.sqrt(1 - 0.25 * np.cos(phi) ** 2), 0 * phi
    z = rbar * 0.5 * np.sin(phi) * 0
    R = np.empty((periods, ex.size))
    for n in range(periods):
        x, y, R[n] = advance(x, y, z, ez, np.pi)
        z, y, _ = advance(z, y, x, ex, np.pi)
    t = np.arange(periods) - (periods - 1) / 2
    slope = t @ (R - R.mean(0)) / (t @ t)
    return np.median(np.abs(slope.reshape(24, tracers)), axis=1)


if __name__ == "__main__":
    print(main())
