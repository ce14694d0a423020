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
    """Agg for pyplot in a command-line process; never in IPython or Jupyter, where the
    user's backend (inline, widget, ...) stays as it is.  The package's own figures need
    no backend at all (:func:`new_figure`)."""
    import sys

    import matplotlib

    ip = sys.modules.get("IPython")
    if ip is not None and getattr(ip, "get_ipython", lambda: None)() is not None:
        return
    if matplotlib.get_backend().lower() not in ("agg", "module://matplotlib_inline.backend_inline"):
        try:
            matplotlib.use("Agg", force=False)
        except Exception:  # pragma: no cover - backend already fixed by the caller
            pass


#: The paper's figure numbers, by LaTeX label, in the order of its figure environments
#: (LaTeX numbers figures in that order; the paper has 15): titles say "Fig. 5 of the
#: paper", never the label.
PAPER_FIGURES = {"biaxsphere": 1, "sym_nonsymm": 2, "radial_change": 3, "spexplain": 4,
                 "p1_curv_exmpl": 5, "psecs_wns": 6, "escape_rates": 7, "kam_tubes": 8,
                 "psecs_dsnbf": 9, "bowl_depths": 10, "sepr_perturb": 11, "lobe_dynamics": 12,
                 "3d_manifolds": 13, "barriers": 14, "circ_tumb": 15}


def paper_fig(label) -> str:
    """``"Fig. 5 of the paper"`` for the paper's LaTeX label ``p1_curv_exmpl``."""
    return f"Fig. {PAPER_FIGURES[label]} of the paper"


def plain_log_ticks(axis):
    """Label a log ``axis`` at 1, 2, 5 times the powers of ten as plain numbers (``2``,
    ``50``, ``0.1``) instead of crowded ``2x10^0`` minor labels."""
    from matplotlib.ticker import FuncFormatter, LogLocator

    plain = FuncFormatter(lambda v, _: f"{v:g}")
    axis.set_major_locator(LogLocator(base=10.0, subs=(1.0, 2.0, 5.0)))
    axis.set_major_formatter(plain)
    axis.set_minor_locator(LogLocator(base=10.0, subs=tuple(range(1, 10))))
    axis.set_minor_formatter(FuncFormatter(lambda v, _: ""))


def new_figure(figsize):
    """A figure not registered with pyplot (no GUI, garbage collected with its last
    reference) that Jupyter shows as an image (:class:`ShownFigure`)."""
    return _figure_class()(figsize=figsize, dpi=DPI)


_SHOWN = None


def _figure_class():
    """:class:`matplotlib.figure.Figure` with ``_repr_png_``: IPython displays a figure that
    pyplot never saw (so no inline backend registered a formatter for it) as its PNG,
    not as the text ``<Figure size 540x405 with 2 Axes>``."""
    global _SHOWN
    if _SHOWN is None:
        from matplotlib.figure import Figure

        class ShownFigure(Figure):
            def _repr_png_(self):
                import io

                buf = io.BytesIO()
                self.savefig(buf, format="png", dpi=self.dpi)
                return buf.getvalue()

        _SHOWN = ShownFigure
    return _SHOWN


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


# --------------------------------------------------------------------------- gallery data
#: Figures whose data are orbits of the chaotic map over hundreds of periods: beyond a few
#: periods their positions depend on the last bit of every operation (compiler, CPU), so
#: the gallery check compares their first periods exactly and the rest by statistics.
TRAJECTORY_FIGURES = ("poincare_sections", "escape_rates", "saddle_node")

_HEAD, _SAMPLE = 16, 64


def _leaves(obj, path=""):
    """``(path, value)`` for every array/number/string in the nested figure data."""
    import xarray as xr

    if isinstance(obj, dict):
        for k in sorted(obj, key=str):
            yield from _leaves(obj[k], f"{path}/{k}")
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            yield from _leaves(v, f"{path}[{i}]")
    elif isinstance(obj, xr.Dataset):
        for k in sorted(obj.variables):
            yield from _leaves(obj[k].values, f"{path}/{k}")
    elif isinstance(obj, xr.DataArray):
        yield from _leaves(obj.values, path)
    elif isinstance(obj, str):
        yield path, obj
    else:
        a = np.asarray(obj)
        if a.dtype.kind in "USOM":      # labels, times: compared as text
            yield path, " ".join(map(str, a.ravel().tolist()))
        else:
            yield path, a


def _num(v):
    return None if not np.isfinite(v) else float(v)


def fingerprint(data) -> dict:
    """A small JSON-able summary of a figure's ``data`` dict, leaf by leaf: shape, count
    of non-finite entries, mean/std/min/max of the finite ones, the first 16 values (in C
    order) and 64 values at evenly spaced flat indices."""
    out = {}
    for path, v in _leaves(data):
        if isinstance(v, str):
            out[path] = {"text": v}
            continue
        a = np.asarray(v, dtype=float).ravel()
        fin = a[np.isfinite(a)]
        idx = np.unique(np.linspace(0, a.size - 1, min(a.size, _SAMPLE)).round().astype(int)) \
            if a.size else np.zeros(0, int)
        out[path] = {
            "shape": list(np.shape(v)), "nonfinite": int(a.size - fin.size),
            "stats": [_num(f(fin)) if fin.size else None
                      for f in (np.mean, np.std, np.min, np.max)],
            "head": [_num(x) for x in a[:_HEAD]], "sample": [_num(x) for x in a[idx]]}
    return out


def _close(a, b, atol, rtol):
    if (a is None) != (b is None):
        return False
    return a is None or abs(a - b) <= atol + rtol * abs(b)


def compare_fingerprints(old, new, trajectory=False, atol=1e-8, rtol=1e-8, stats_atol=0.05):
    """List of the differences between two :func:`fingerprint` dicts (empty: they match).

    Every leaf must exist in both with the same shape, the same number of non-finite
    entries and values within ``atol + rtol |value|``.  With ``trajectory`` (the chaotic
    orbits of :data:`TRAJECTORY_FIGURES`) only the first values of each leaf (its first
    periods) are held to that; the statistics to ``stats_atol`` and the late samples not
    at all.
    """
    bad = []
    for k in sorted(set(old) | set(new)):
        if k not in old or k not in new:
            bad.append(f"{k}: only in the {'new' if k in new else 'stored'} data")
            continue
        o, n = old[k], new[k]
        if "text" in o or "text" in n:
            if o.get("text") != n.get("text"):
                bad.append(f"{k}: text {o.get('text')!r} -> {n.get('text')!r}")
            continue
        if o["shape"] != n["shape"] or o["nonfinite"] != n["nonfinite"]:
            bad.append(f"{k}: shape/non-finite {o['shape']}/{o['nonfinite']} -> "
                       f"{n['shape']}/{n['nonfinite']}")
            continue
        fields = [("head", atol, rtol)]
        fields += [("stats", stats_atol, 0.0)] if trajectory else \
            [("stats", atol, rtol), ("sample", atol, rtol)]
        for f, at, rt in fields:
            for i, (a, b) in enumerate(zip(n[f], o[f])):
                if not _close(a, b, at, rt):
                    bad.append(f"{k}: {f}[{i}] {b} -> {a}")
                    break
    return bad


def write_fingerprint(data, path, png=None):
    """Write :func:`fingerprint` of ``data`` as JSON; with ``png`` also its sha256, which
    ties the JSON to the PNG drawn in the same run."""
    import hashlib
    import json

    doc = {"data": fingerprint(data)}
    if png is not None:
        with open(png, "rb") as fh:
            doc["png_sha256"] = hashlib.sha256(fh.read()).hexdigest()
    with open(path, "w", encoding="utf-8") as fh:
        json.dump(doc, fh, indent=0, sort_keys=True)
        fh.write("\n")
    return path
