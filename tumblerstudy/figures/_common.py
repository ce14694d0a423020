"""Shared helpers of the figure modules: archives, default studies, style, saving."""

from __future__ import annotations

import math
import os
import tempfile

import numpy as np

#: dots per inch of the written PNGs (figure sizes are in inches; no tight bbox, so a
#: PNG is exactly ``figsize * DPI`` pixels).
DPI = 90
HYP_COLOR = "tab:green"     # the paper's colours: green normally hyperbolic,
ELL_COLOR = "tab:blue"      # blue normally elliptic
PI = math.pi


class FigureError(ValueError):
    """The archive cannot draw this figure (missing output, wrong grid); one line."""


def use_agg():
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "module://matplotlib_inline.backend_inline"):
        try:
            matplotlib.use("Agg", force=False)
        except Exception:  # pragma: no cover - backend already fixed by the caller
            pass


def new_figure(figsize):
    """A figure not registered with pyplot (no GUI, garbage collected with its last reference)."""
    from matplotlib.figure import Figure

    return Figure(figsize=figsize, dpi=DPI)


def load(archive, default_study: str, name: str):
    """``(dataset, computed)``: the archive (path or Dataset) or ``default_study`` run here.

    The default study is run through the public API (``run_study`` in this process,
    ``client="inline"``) into a temporary directory and read back with
    ``open_archive``, so the default and the archive path draw the same data layout.
    """
    import xarray as xr

    import tumblerstudy as ts
    from ..study.spec import spec_from_text

    if archive is not None:
        if isinstance(archive, xr.Dataset):
            return archive, False
        if not os.path.isfile(archive):
            raise FigureError(f"{archive}: no such archive")
        return ts.open_archive(archive).load(), False
    spec = spec_from_text(default_study, label=f"<default study of figure {name}>")
    with tempfile.TemporaryDirectory(prefix="tumblerstudy-fig-") as tmp:
        path = os.path.join(tmp, f"{name}.nc")
        ts.run_study(spec, output=path, client="inline")
        ds = ts.open_archive(path).load()
        ds.close()
    return ds, True


def need(ds, variables, figure, output, grid=()):
    """Raise :class:`FigureError` unless ``ds`` has ``variables`` (and the grid dims ``grid``)."""
    missing = [v for v in variables if v not in ds]
    if missing:
        raise FigureError(f"figure {figure} needs the output {output!r} in the archive "
                          f"(missing variable {missing[0]})")
    lacking = [d for d in grid if d not in ds.dims]
    if lacking:
        raise FigureError(f"figure {figure} needs a product grid over {', '.join(grid)} "
                          f"(the archive has no dimension {lacking[0]!r})")


def protocol_of(point) -> tuple:
    """``(eps_z, eps_x, theta_z, theta_x)`` of a dataset point (scalars as coords)."""
    return tuple(float(point[p]) for p in ("eps_z", "eps_x", "theta_z", "theta_x"))


def pi_label(theta) -> str:
    """``theta`` as a fraction of pi for titles (``12\\pi/11``)."""
    from fractions import Fraction

    f = Fraction(theta / PI).limit_denominator(24)
    if abs(float(f) * PI - theta) > 1e-9:
        return f"{theta:.4g}"
    if f == 0:
        return "0"
    num = "" if f.numerator == 1 else str(f.numerator)
    return rf"{num}\pi" if f.denominator == 1 else rf"{num}\pi/{f.denominator}"


def hemisphere(ax, r=1.0, n=13, color="0.75", lw=0.4, alpha=0.6):
    """Wire-frame lower hemisphere ``|X| = r, y <= 0`` on a 3D axis (x, z horizontal, y up)."""
    u = np.linspace(0, 2 * PI, 2 * n + 1)
    v = np.linspace(0.5 * PI, PI, n // 2 + 1)
    U, V = np.meshgrid(u, v)
    X = r * np.sin(V) * np.cos(U)
    Z = r * np.sin(V) * np.sin(U)
    Y = r * np.cos(V)
    ax.plot_wireframe(X, Z, Y, color=color, linewidth=lw, alpha=alpha)


def setup_3d(ax, lim=1.0, elev=20, azim=-60):
    """3D axis with the paper's orientation: x and z horizontal, y (depth) vertical."""
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_zlim(-lim, 0.05)
    ax.set_xlabel("x")
    ax.set_ylabel("z")
    ax.set_zlabel("y")
    ax.view_init(elev=elev, azim=azim)
    try:
        ax.set_box_aspect((2 * lim, 2 * lim, lim + 0.05))
    except Exception:  # pragma: no cover - old matplotlib
        pass
    ax.tick_params(labelsize=6, pad=0)


def plot3(ax, pts, *args, **kw):
    """Plot ``(n, 3)`` points ``(x, y, z)`` with y vertical."""
    pts = np.asarray(pts)
    return ax.plot(pts[..., 0], pts[..., 2], pts[..., 1], *args, **kw)


def scatter3(ax, pts, **kw):
    pts = np.asarray(pts)
    return ax.scatter(pts[..., 0], pts[..., 2], pts[..., 1], **kw)


def save(fig, path, quantize=True):
    """Write ``fig`` as PNG at :data:`DPI` (size exactly ``figsize * DPI``).

    ``quantize``: store a 256-colour palette image (Pillow, a matplotlib dependency),
    which keeps scatter-heavy sections small (the gallery aims at <= 150 kB a file).
    """
    import io

    d = os.path.dirname(os.fspath(path))
    if d:
        os.makedirs(d, exist_ok=True)
    if not quantize:
        fig.savefig(path, dpi=DPI, format="png")
        return path
    from PIL import Image

    buf = io.BytesIO()
    fig.savefig(buf, dpi=DPI, format="png")
    buf.seek(0)
    with Image.open(buf) as im:
        im.convert("RGB").quantize(colors=256, method=Image.Quantize.MEDIANCUT).save(
            path, format="PNG", optimize=True)
    return path
