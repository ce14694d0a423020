"""``tumblerstudy compare``: numerics against the paper's analytic results, per grid point.

What is compared (each only where the archive holds the variables)
------------------------------------------------------------------
``bowl_z`` / ``bowl_x`` (output ``bowl_depth``)
    numeric bowl depth on the column ``x = z = 0`` against ``sqrt(c)`` (Eq. c_bowls).
    Agreement: both finite and ``|numeric - analytic| <= bowl_tol``.  Categories of
    disagreement: ``no streamline of period theta`` (numeric NaN: ``theta`` outside
    ``[eps*pi, (1+eps)*pi]``, where the formula still gives a value) and
    ``depth differs``.  Added: ``bowl_depth_{z,x}_abs_error``, ``bowl_{z,x}_agree``.
``resonant_bowls_z`` / ``resonant_bowls_x``
    informational: the number of resonant bowls (period ``theta/k``, ``k >= 2``) the
    numerics find, which the paper's analysis (``k = 1`` only) does not describe.
    Added: ``bowl_{z,x}_resonant_count``.  Counted as disagreement (the single-axis
    rotation fixes more bowls than the analytic result describes).
``fixed_points`` (output ``fixed_points``)
    ``n_fixed_points`` (numeric, ``T = theta`` for both rotations) against
    ``n_fixed_points_analytic`` (Eqs. case1_rb2_ineq / case2_inequality_final).
    ``fixed_points_all`` compares the analytic count with *all* points fixed by both
    rotations (``n_fixed_points + n_fixed_points_resonant``).  Categories split the
    grid into the region where the paper proves its result (symmetric, both bowls
    valid), where the bowls are invalid, and the non-symmetric case (no analytic
    result: "not covered", which counts as disagreement: the analytic results do not
    describe the map there).  Added: ``fixed_points_count_agree``,
    ``fixed_points_all_count_agree`` (1 agree, 0 disagree, -1 not comparable).
    Positions: ``fixed_points_position_error`` (Hausdorff distance) where counts agree,
    against ``position_tol``.  Stability types: ``fixed_points_types_agree`` compares the
    numeric hyperbolic/elliptic/parabolic counts with the paper's types (``xz > 0``
    hyperbolic, ``xz < 0`` elliptic, tangent shell parabolic) where the counts agree;
    points whose FD Jacobian fails the volume check are reported as unresolved.
``escape_rate`` (output ``escape_rate``)
    the paper's §3 result: in the symmetric case every tracer keeps its bulk radius, so
    ``escape_rate <= escape_tol``; the non-symmetric case has no analytic prediction
    (not covered, informational).  Added: ``escape_rate_agree``.

The archive with the agreement variables added is written to a new file,
``ARCHIVE_compared.nc`` or ``-o OUT`` (refused if that is the input, a file of another
kind, a link or a special file); ``--in-place`` rewrites the archive itself, only one
written by tumblerstudy, under the run lock (atomically: temporary file, fsync, rename;
the original is untouched if anything fails).  A summary table lists, per comparison and category, the number of grid
points and the parameter ranges they span.  :func:`compare` returns the dataset and
the table; the CLI exits 0, or 1 with ``--strict`` when anything disagrees.
"""

from __future__ import annotations

import os

from ..scenes.comparing import AGREE_ATTRS, VERDICTS, Row, rows_for, set_variable  # noqa: F401
from .errors import clip

BOWL_TOL = 1e-10
ESCAPE_TOL = 1e-12
POSITION_TOL = 1e-9


def compare_dataset(ds, *, bowl_tol=BOWL_TOL, escape_tol=ESCAPE_TOL, position_tol=POSITION_TOL,
                    **other_tols):
    """Add the agreement variables to ``ds`` (in place) and return the summary rows.

    Runs every comparison hook the outputs registered
    (:func:`tumblerstudy.scenes.comparing.register_comparison`), in their order, each with its
    tolerance (keyword ``hook.tolerance``; the hook's default where not given).
    """
    from ..scenes import load_builtin_outputs
    from ..scenes.comparing import comparisons

    load_builtin_outputs()
    tols = dict(other_tols, bowl_tol=bowl_tol, escape_tol=escape_tol, position_tol=position_tol)
    rows: list[Row] = []
    used = {}
    for c in comparisons():
        tol = tols.get(c.tolerance, c.default)
        used[c.tolerance] = tol
        c.hook(ds, rows, tol)
    ds.attrs["compare_tolerances"] = " ".join(f"{k}={v:g}" for k, v in sorted(used.items()))
    ds.attrs["compare_disagreements"] = int(sum(r.n for r in rows if r.verdict == "differ"))
    ds.attrs["compare_uncovered"] = int(sum(r.n for r in rows if r.verdict == "uncovered"))
    ds.attrs["compare_failed"] = int(sum(r.n for r in rows if r.verdict == "failed"))
    return rows


def format_table(rows) -> str:
    """The summary table: comparison, verdict, category, count, parameter ranges."""
    if not rows:
        from ..scenes.comparing import comparisons

        outs = sorted({c.output for c in comparisons()})
        return ("nothing to compare (the archive holds no " + ", ".join(outs[:-1])
                + (" or " if len(outs) > 1 else "") + outs[-1] + ")")
    lines = []
    head = f"{'comparison':<34} {'verdict':<8} {'points':>7}  category / parameter ranges"
    lines.append(head)
    lines.append("-" * len(head))
    for r in rows:
        verdict = {"agree": "agree", "differ": "DIFFER", "uncovered": "UNCOVER",
                   "info": "info", "failed": "FAILED"}[r.verdict]
        lines.append(f"{r.comparison:<34} {verdict:<8} {r.n:>7}  {r.category}")
        if r.ranges:
            parts = []
            for p, (lo, hi, n) in r.ranges.items():
                if n == 1:
                    parts.append(f"{p}={lo:.6g}")
                else:
                    parts.append(f"{p}∈[{lo:.6g}, {hi:.6g}] ({n} values)")
            lines.append(" " * 53 + "; ".join(parts))
    n_bad = sum(r.n for r in rows if r.verdict == "differ")
    n_unc = sum(r.n for r in rows if r.verdict == "uncovered")
    lines.append("")
    n_fail = sum(r.n for r in rows if r.verdict == "failed")
    lines.append(f"disagreements: {n_bad} point-comparisons; not covered by the analytic "
                 f"results: {n_unc}" + (f"; failed points (no value): {n_fail}" if n_fail else ""))
    return "\n".join(lines)


def compared_path(path) -> str:
    """Default output of ``compare``: ``A_compared.nc`` beside ``A.nc``."""
    root, ext = os.path.splitext(os.fspath(path))
    return f"{root}_compared{ext or '.nc'}"


def compare(path, out=None, *, in_place=False, **tols):
    """Compare the archive at ``path``; write the result to ``out``.

    ``out`` defaults to :func:`compared_path` (``A_compared.nc``); ``in_place=True``
    rewrites ``path`` itself, only if it is an archive written by tumblerstudy, and
    holds the archive's run lock meanwhile (a ``run`` writing the same archive is
    refused, and vice versa).  Returns ``(dataset, rows)``.  The write is atomic
    (temporary file and rename), so no file is ever left half written.
    """
    from .archive import open_archive
    from .guard import archive_attrs, check_new_output
    from .spec import StudyError
    from .archive.writer import COMPARE_OUTPUT_ATTR
    from .store import PartStore, write_archive

    path = os.fspath(path)
    if in_place and out is not None:
        raise StudyError(path, "-o", "give either -o OUT or --in-place, not both")
    store = None
    if in_place:
        target = path
        store = PartStore(path, path)
        store.lock()       # the ownership check under the lock, and again before the rename

        def check():
            if os.path.islink(path) or archive_attrs(path) is None:
                raise StudyError(path, "archive", "not an archive written by tumblerstudy; "
                                 "--in-place rewrites only those (give -o OUT to write the "
                                 "comparison elsewhere)")
    else:
        target = os.fspath(out) if out is not None else compared_path(path)

        def check():
            check_new_output(target, label=path, inputs=[path], kind="archive", key="-o")
    try:
        check()
        with open_archive(path) as src:
            ds = src.load()
        ds = ds.copy()
        rows = compare_dataset(ds, **tols)
        for c in src.coords:                 # the comparison keeps the coordinates' metadata
            if c in ds.coords and not ds[c].attrs:
                ds[c].attrs.update(src[c].attrs)
        if not in_place:
            ds.attrs[COMPARE_OUTPUT_ATTR] = os.path.basename(path)
        write_archive(ds, target, check=check)
    finally:
        if store is not None:
            store.unlock()
    return ds, rows


def main(argv=None) -> int:
    """``tumblerstudy compare ARCHIVE.nc [--strict] [-o OUT | --in-place]``; returns the exit status.

    0: compared (also with disagreements, unless ``--strict``); 1: ``--strict`` and
    something disagrees, is not covered, or failed (no value to compare); 2: invalid input (one line on stderr).
    """
    import argparse
    import math
    import sys

    from .spec import StudyError

    class _P(argparse.ArgumentParser):
        def error(self, message):
            self.exit(2, f"{self.prog}: {message}\n")

    def tol(text):
        try:
            v = float(text)
        except ValueError:
            v = float("nan")
        if not (math.isfinite(v) and v >= 0):
            raise argparse.ArgumentTypeError(f"invalid value {text!r}; expected a finite number >= 0")
        return v

    p = _P(prog="tumblerstudy compare",
           description="Write ARCHIVE with numeric-vs-analytic agreement variables added to "
                       "ARCHIVE_compared.nc (or -o OUT, or back into ARCHIVE with --in-place), and "
                       "print where numerics and the paper's analytic results agree and disagree, "
                       "as parameter ranges.")
    p.add_argument("archive", help="study archive (.nc)")
    p.add_argument("-o", "--output", default=None,
                   help="write the result here (default: ARCHIVE_compared.nc)")
    p.add_argument("--in-place", action="store_true",
                   help="add the variables to ARCHIVE itself (atomically, under the run lock)")
    p.add_argument("--strict", action="store_true",
                   help="exit 1 on any disagreement (including regions the analytic results "
                        "do not cover)")
    p.add_argument("--bowl-tol", type=tol, default=BOWL_TOL,
                   help=f"bowl depth agreement tolerance (default {BOWL_TOL:g})")
    p.add_argument("--escape-tol", type=tol, default=ESCAPE_TOL,
                   help=f"symmetric-case escape rate tolerance (default {ESCAPE_TOL:g})")
    p.add_argument("--position-tol", type=tol, default=POSITION_TOL,
                   help=f"fixed point position tolerance (default {POSITION_TOL:g})")
    args = p.parse_args(list(sys.argv[1:] if argv is None else argv))
    if not os.path.exists(args.archive):
        print(f"{args.archive}: archive: no such file", file=sys.stderr)
        return 2
    if not os.path.isfile(args.archive):
        print(f"{args.archive}: archive: not a regular file", file=sys.stderr)
        return 2
    try:
        _, rows = compare(args.archive, args.output, in_place=args.in_place, bowl_tol=args.bowl_tol,
                          escape_tol=args.escape_tol, position_tol=args.position_tol)
    except StudyError as exc:
        print(str(exc), file=sys.stderr)
        return 2
    except OSError as exc:
        import errno

        if exc.errno in (errno.ENOSPC, errno.EIO, errno.EROFS, getattr(errno, "EDQUOT", -1)):
            raise  # an environment fault: the command line reports it (exit 1)
        print(f"{args.archive}: archive: cannot compare ({type(exc).__name__}: "
              + clip(exc, 160) + ")", file=sys.stderr)
        return 2
    except (ValueError, KeyError, RuntimeError) as exc:
        if "HDF error" in str(exc):
            raise
        print(f"{args.archive}: archive: cannot compare ({type(exc).__name__}: "
              + clip(exc, 160) + ")", file=sys.stderr)
        return 2
    print(format_table(rows))
    target = args.archive if args.in_place else (args.output or compared_path(args.archive))
    print(f"wrote {target}" + (" (the agreement variables added in place)" if args.in_place else
                               f" ({os.path.basename(args.archive)} with the agreement variables added)"))
    bad = [r for r in rows if r.verdict in ("differ", "uncovered", "failed")]
    if bad and args.strict:
        n = {v: sum(r.n for r in bad if r.verdict == v) for v in ("differ", "uncovered", "failed")}
        print(f"{args.archive}: compare --strict: {n['differ']} point-comparisons disagree, "
              f"{n['uncovered']} are not covered by the analytic results, {n['failed']} have no "
              "value (failed points)", file=sys.stderr)
        return 1
    return 0
