"""Refusals that the external commands' own parsers do not make (``tumblerstudy figure``,
``tradeoff``, ``demo``): output paths that must not be overwritten, archives that must
exist, value ranges; one :class:`~tumblerstudy.study.errors.StudyError` line each
(exit 2), before the command's module runs."""

from __future__ import annotations

import argparse
import math
import os


def _opt(argv, *names):
    """Value of option ``names`` in ``argv`` (``-o X``, ``--output X``, ``--output=X``)."""
    for i, a in enumerate(argv):
        for n in names:
            if a == n and i + 1 < len(argv):
                return argv[i + 1]
            if n.startswith("--") and a.startswith(n + "="):
                return a[len(n) + 1:]
    return None


def precheck(name, argv):
    """Refusals the external commands' own parsers do not make (output paths, ranges)."""
    from .study import guard
    from .study.spec import StudyError, parse_expr

    label = f"tumblerstudy {name}"
    if name == "figure" and "--all" not in argv and not any(a in ("-h", "--help") for a in argv):
        out = _opt(argv, "-o", "--output")
        archive = _opt(argv, "--archive", "-a")
        if archive is not None:
            if not os.path.exists(archive):
                raise StudyError(archive, "archive", "no such file")
            if not os.path.isfile(archive):
                raise StudyError(archive, "archive", "not a regular file")
            if guard.archive_attrs(archive) is None:
                raise StudyError(archive, "archive", "not a tumblerstudy archive (not netCDF, damaged, "
                                 "or written by another tool)")
        if out is not None:
            guard.check_new_output(out, label=label, inputs=[archive], kind="png", key="-o")
    elif name == "figure" and "--all" in argv:
        out = _opt(argv, "-o", "--output")
        if out is not None and os.path.lexists(out) and (os.path.islink(out) or not os.path.isdir(out)):
            raise StudyError(label, "-o", f"{out} exists and is not a directory (--all writes a directory)")
    elif name == "tradeoff" and not any(a in ("-h", "--help") for a in argv):
        out = _opt(argv, "-o", "--output") or "tradeoff.nc"
        study = _opt(argv, "--study")
        guard.check_new_output(out, label=label, inputs=[study], kind="tradeoff", key="-o")
        guard.check_new_output(os.path.splitext(out)[0] + ".png", label=label, inputs=[study],
                               kind="png", key="-o")
    elif name == "demo":
        p = argparse.ArgumentParser(add_help=False)
        p.add_argument("--eps"), p.add_argument("--theta"), p.add_argument("--tracers")
        p.add_argument("--periods")
        a, _ = p.parse_known_args(argv)
        checks = [("--eps", a.eps, float, 0.0, 1.0, "(0, 1)"),
                  ("--tracers", a.tracers, int, 0, 10**6, "[1, 1000000]"),
                  ("--periods", a.periods, int, 0, 10**7, "[1, 10000000]")]
        for key, val, typ, lo, hi, rng in checks:
            if val is None:
                continue
            try:
                v = typ(val)
            except (ValueError, OverflowError):
                v = None
            if v is None or not (lo < v <= hi) or (typ is float and (not math.isfinite(v) or v >= hi)):
                raise StudyError(label, key, f"got {val!r}; allowed range {rng}")
        if a.theta is not None:
            try:
                th = parse_expr(a.theta)
            except ValueError as exc:
                raise StudyError(label, "--theta", str(exc)) from None
            from .study.spec import THETA_MAX

            if not 0 <= th <= THETA_MAX:
                raise StudyError(label, "--theta", f"{th!r} is out of range (allowed [0, {THETA_MAX:g}] radians)")
