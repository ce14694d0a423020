"""The paper's figures, drawn from archives (or from small default studies run here).

Every figure is a function ``NAME(archive=None, **options) -> (figure, data)``: a
matplotlib :class:`~matplotlib.figure.Figure` (not registered with pyplot) and a dict of
the data series it plotted, so they can be checked against the archive.  ``archive`` is a
path or an ``xarray.Dataset``; without it the figure runs its small default study
(through :func:`tumblerstudy.run_study`, in this process) first.

Command line: ``tumblerstudy figure NAME [--archive A] [-o FILE.png]`` and
``tumblerstudy figure --all -o DIR`` (the gallery: ``NAME.png`` and ``NAME.json``, a
fingerprint of the plotted data that ``tests/test_gallery.py`` compares with what the
current code draws).

=====================  ==================  =======================================
name                   paper (figure no.)  archive output needed
=====================  ==================  =======================================
``radial_change``      Fig. 3              none (model: ``tumblerstudy.trajectory``)
``period_one_curves``  Fig. 5              ``period_one_curves``
``poincare_sections``  Fig. 6              ``poincare`` (grid ``eps_x`` x ``rbar``)
``escape_rates``       Fig. 7              ``poincare`` (+ ``escape_rate``)
``saddle_node``        Fig. 9              ``poincare`` (grid ``rbar``)
``bowl_depths``        Fig. 10             ``bowl_depth`` (grid ``eps_z`` x ``theta_z``)
``kam_tubes``          Fig. 8              ``islands`` (grid ``rbar``)
``spexplain``          Fig. 4              none (analytic surfaces)
``chaos_map``          (new)               ``lyapunov`` / ``islands`` (angle x ``rbar``)
``manifolds``          Fig. 13             none (model: ``tumblerstudy.manifold``)
``barriers``           Fig. 14             none (model; ``connections`` for the status)
``homoclinic_critical`` (new, §5 open q.)  ``homoclinic_critical`` (grid theta_z x theta_x)
``fill_fraction``      (new, §6 outlook)   ``lyapunov``, ``escape_rate``, ``mixing`` (grid ``fill``)
=====================  ==================  =======================================
"""

from __future__ import annotations

import os
import sys
import time

from ..cli_parser import Parser
from ..validate import did_you_mean
from ._common import DPI, FigureError, save, write_fingerprint

FIGURES = {
    "radial_change": ("radial", "radial_change", "paper Fig. 3: 3D path and r vs angle"),
    "period_one_curves": ("period_one", "period_one_curves", "paper Fig. 5: period-one curves"),
    "poincare_sections": ("sections", "poincare_sections",
                          "paper Fig. 6: 3x3 Poincare sections"),
    "escape_rates": ("escape", "escape_rates", "paper Fig. 7: radius vs period"),
    "saddle_node": ("sections", "saddle_node",
                    "paper Fig. 9: sections from below as rbar -> sqrt(c1)+"),
    "bowl_depths": ("bowls", "bowl_depths", "paper Fig. 10: contours of c and sqrt(c)-eps"),
    "kam_tubes": ("chaos", "kam_tubes", "paper Fig. 8: stacked KAM islands and island area vs rbar"),
    "spexplain": ("chaos", "spexplain", "paper Fig. 4: bowls and caps of period-one points"),
    "chaos_map": ("chaos", "chaos_map", "chaotic fraction / island area over (theta, rbar)"),
    "tau_bias": ("mixing", "tau_bias", "mixing: tau-bias scatter coloured by a parameter"),
    "mixing_map": ("mixing", "mixing_map", "mixing: tau or bias over theta_z x theta_x"),
    "mixing_curves": ("mixing", "mixing_curves", "mixing: I(n) curves with floor and fit"),
    "manifolds": ("manifolds", "manifolds",
                  "paper Fig. 13: stable and unstable manifolds of layer and bulk points"),
    "barriers": ("manifolds", "barriers",
                 "paper Fig. 14: heteroclinic/homoclinic stable-manifold branches"),
    "fibres": ("manifolds", "fibres", "non-symmetric: fibres of the hyperbolic curve, section trace"),
    "homoclinic_critical": ("homoclinic", "homoclinic_critical",
                            "critical rbar of the bulk homoclinic connection over (theta_z, theta_x)"),
    "fill_fraction": ("fill", "fill_fraction",
                      "fill fraction (paper 6): chaos, escape, mixing and the unsheared volume vs f"),
}

__all__ = ["FIGURES", "FigureError", "figure", "main", "DPI", *FIGURES]


def _function(name):
    import importlib

    try:
        mod, fn, _ = FIGURES[name]
    except KeyError:
        raise FigureError(f"unknown figure {name!r} ({did_you_mean(name, FIGURES)}available: "
                          f"{', '.join(FIGURES)})") from None
    return getattr(importlib.import_module(f"{__name__}.{mod}"), fn)


def figure(name, archive=None, output=None, **options):
    """Draw figure ``name``; write it to ``output`` (PNG) if given; returns ``(fig, data)``."""
    fig, data = _function(name)(archive, **options)
    if output is not None:
        save(fig, output)
    return fig, data


def radial_change(archive=None, **options):
    """Fig. radial_change (model only); see :func:`tumblerstudy.figures.radial.radial_change`."""
    return _function("radial_change")(archive, **options)


def period_one_curves(archive=None, **options):
    """Fig. p1_curv_exmpl; see :func:`tumblerstudy.figures.period_one.period_one_curves`."""
    return _function("period_one_curves")(archive, **options)


def poincare_sections(archive=None, **options):
    """Fig. psecs_wns; see :func:`tumblerstudy.figures.sections.poincare_sections`."""
    return _function("poincare_sections")(archive, **options)


def escape_rates(archive=None, **options):
    """Fig. escape_rates; see :func:`tumblerstudy.figures.escape.escape_rates`."""
    return _function("escape_rates")(archive, **options)


def saddle_node(archive=None, **options):
    """Fig. psecs_dsnbf; see :func:`tumblerstudy.figures.sections.saddle_node`."""
    return _function("saddle_node")(archive, **options)


def bowl_depths(archive=None, **options):
    """Fig. bowl_depths; see :func:`tumblerstudy.figures.bowls.bowl_depths`."""
    return _function("bowl_depths")(archive, **options)


def kam_tubes(archive=None, **options):
    """Fig. kam_tubes (``islands`` archive over rbar)."""
    return _function("kam_tubes")(archive, **options)


def spexplain(archive=None, **options):
    """Fig. spexplain (analytic)."""
    return _function("spexplain")(archive, **options)


def chaos_map(archive=None, **options):
    """Chaos map (``lyapunov`` and/or ``islands`` archive over an angle and rbar)."""
    return _function("chaos_map")(archive, **options)


def fill_fraction(archive=None, **options):
    """The fill fraction against the section 6 question (``lyapunov``, ``escape_rate`` and
    ``mixing`` with ``domain = "bed"`` over a ``fill`` grid); see :mod:`.fill`."""
    return _function("fill_fraction")(archive, **options)


def main(argv=None) -> int:
    """``tumblerstudy figure``: exit 0 on success, 2 on bad input (one line on stderr)."""
    ap = Parser(
        prog="tumblerstudy figure",
        description="Draw the paper's figures from an archive (or a small default study) as PNG.",
        epilog="figures: " + "; ".join(f"{k} ({v[2]})" for k, v in FIGURES.items()))
    ap.add_argument("name", nargs="?", choices=list(FIGURES), metavar="NAME",
                    help="figure name: " + ", ".join(FIGURES))
    ap.add_argument("--archive", "-a", help="netCDF archive written by 'tumblerstudy run'")
    ap.add_argument("-o", "--output", help="PNG file (default NAME.png); with --all a directory")
    ap.add_argument("--all", action="store_true",
                    help="draw every figure (defaults) into -o DIR, with NAME.json data fingerprints")
    args = ap.parse_args(argv)
    from ._common import use_agg

    use_agg()
    if args.all:
        if args.name or args.archive:
            print("tumblerstudy figure: --all takes no NAME and no --archive", file=sys.stderr)
            return 2
        out = args.output or "gallery"
        for name in FIGURES:
            t0 = time.perf_counter()
            path = os.path.join(out, f"{name}.png")
            try:
                _, data = figure(name, output=path)
                write_fingerprint(data, os.path.join(out, f"{name}.json"), png=path)
            except FigureError as exc:
                print(f"tumblerstudy figure: {name}: {exc}", file=sys.stderr)
                return 2
            print(f"wrote {path} ({time.perf_counter() - t0:.1f} s)")
        return 0
    if not args.name:
        ap.print_usage(sys.stderr)
        print("tumblerstudy figure: give NAME or --all", file=sys.stderr)
        return 2
    out = args.output or f"{args.name}.png"
    try:
        figure(args.name, archive=args.archive, output=out)
    except FigureError as exc:
        print(f"tumblerstudy figure: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {out}")
    return 0
