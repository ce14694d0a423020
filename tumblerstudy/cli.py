"""Command line: ``tumblerstudy {run, plan, info, demo, ...}``; every command is also a Python function.

Exit status (docs/errors.md): 0 success; 2 invalid input (one line on stderr naming
the file and the key, with the allowed range or the offending value; nothing
written); 1 a fault of the environment (disk full, out of memory, a scheduler that
went away) or an internal error; 3 ``run`` finished but some points failed (the
archive is written; ``--allow-partial`` makes that 0); 130 interrupted (Ctrl-C;
finished chunks are kept and a rerun resumes), 143 terminated (SIGTERM).  Every
failure is one line on stderr; ``--debug`` (anywhere on the command line) or the
environment variable ``TUMBLERSTUDY_DEBUG=1`` shows the traceback instead.

Extension point: other modules add subcommands by adding one entry to
:data:`EXTERNAL_COMMANDS`, ``name -> ("module:function", "one-line help")``.  The
function receives the remaining ``argv`` list (it parses its own options, e.g. with
its own ``argparse`` parser whose ``prog`` is ``tumblerstudy NAME``) and returns an
exit status (``None`` means 0).  The module is imported only when the command runs.
"""

from __future__ import annotations

import argparse
import errno
import importlib
import os
import io
import signal
import sys
import warnings

from .study.errors import clip

#: Subcommands implemented elsewhere: name -> ("module:function", help).
EXTERNAL_COMMANDS: dict[str, tuple[str, str]] = {
    "tradeoff": ("tumblerstudy.tradeoff:main", "measure speed against accuracy of the integrators "
                 "(exact, exact32, rk4, dopri5)"),
    "demo": ("tumblerstudy.demo:main", "smoke test: the symmetric-case invariant and a bowl depth, no study file"),
    "compare": ("tumblerstudy.study.compare:main", "compare numerics with the paper's analytic results"),
    "figure": ("tumblerstudy.figures:main", "draw one of the paper's figures (or --all) as PNG"),
    "findings": ("tumblerstudy.findings:main", "recompute the numbers quoted in the docs and check the text"),
}

EXIT_OK, EXIT_ENV, EXIT_INPUT, EXIT_PARTIAL, EXIT_INT, EXIT_TERM = 0, 1, 2, 3, 130, 143

#: errno values that mean the environment failed (not the user's input).
ENV_ERRNOS = {errno.ENOSPC, errno.EIO, errno.EROFS, errno.ENOMEM, errno.EMFILE, errno.ENFILE,
              getattr(errno, "EDQUOT", errno.ENOSPC), errno.ECONNRESET, errno.EPIPE}


class Terminated(KeyboardInterrupt):
    """SIGTERM, turned into an exception so that the run cleans up like on Ctrl-C."""


def _study_error():
    from .study.spec import StudyError

    return StudyError


from .cli_parser import MAX_CONNECT_TIMEOUT, _points, _timeout, _workers  # noqa: E402,F401


# --------------------------------------------------------------------------- commands

def _preload_plugins(argv):
    """Import the ``--plugin MODULE`` modules of ``argv`` before the parser is built."""
    from .study.plugins import load_plugin

    for i, a in enumerate(argv):
        if a == "--plugin" and i + 1 < len(argv):
            load_plugin(argv[i + 1])
        elif a.startswith("--plugin="):
            load_plugin(a[len("--plugin="):])


def _load_plugins(args):
    from .study.plugins import load_plugin

    for mod in getattr(args, "plugin", None) or ():
        load_plugin(mod)


def cmd_run(args) -> int:
    from .study import run_study
    from .study.runner import default_output
    from .study.spec import load_spec

    _load_plugins(args)
    spec = load_spec(args.study, max_points=args.max_points)
    if args.device:
        from .study.spec.method import spec_with_device

        spec = spec_with_device(spec, args.device)
    out = args.output or default_output(spec)
    from .study import guard

    guard.check_run_output(out, spec, overwrite=args.overwrite, explicit=args.output is not None)
    from .study.executors import in_process_executors

    local = in_process_executors()
    if args.scheduler and args.executor in local:
        raise _study_error()(args.study, "--executor", f"{args.executor} runs in this process; "
                             f"give either --scheduler or --executor {'/'.join(local)}, not both")
    ds = run_study(spec, output=args.output, scheduler=args.scheduler, workers=args.workers,
                   quiet=True if args.quiet else False, connect_timeout=args.connect_timeout,
                   overwrite=args.overwrite, executor=args.executor, result="attrs")
    a = ds
    if not args.quiet:
        print(f"wrote {out}: {a['points_total']} grid points "
              f"({a['points_computed']} computed, {a['points_reused']} reused, "
              f"{a['points_failed']} failed)")
    if a["points_failed"] and not args.allow_partial:
        print(f"{args.study}: run: {a['points_failed']} of {a['points_total']} grid points failed "
              f"(their status and error are in {out}); rerun to retry them, or pass --allow-partial "
              "to accept partial results", file=sys.stderr)
        return EXIT_PARTIAL
    return EXIT_OK


def cmd_plan(args) -> int:
    from .study import describe_plan, load_spec, make_plan
    from .study.plan import check_budget

    _load_plugins(args)
    spec = load_spec(args.study, max_points=args.max_points)
    if args.device:
        from .study.spec.method import spec_with_device

        spec = spec_with_device(spec, args.device)
    # run's verdict, from the cost model first: time, memory and the disk of the default
    # archive (NAME.nc here), before any pilot is spent on a study run would refuse
    from .study.runner import default_output

    here = os.path.dirname(os.path.abspath(default_output(spec)))
    model = make_plan(spec, args.workers, pilot=False, executor=args.executor)
    check_budget(model, here)
    plan = None
    if not args.no_pilot:
        plan = _bounded_pilot(spec, args.workers, args.pilot_timeout, args.executor)
    if plan is None:
        plan = model
    check_budget(plan, here)         # a task that cannot fit a worker: one line, exit 2
    print(describe_plan(plan))
    return 0


def _bounded_pilot(spec, workers, limit, executor=None):
    """``make_plan(..., pilot=True)`` with a wall-clock bound; ``None`` when it ran over.

    The pilot runs in a daemon thread (a numba kernel cannot be stopped, but it releases
    the GIL): the main thread stays responsive to Ctrl-C and gives up after ``limit``
    seconds, falling back to the cost model.
    """
    import threading

    from .study import make_plan

    box = {}

    def _go():
        try:
            box["plan"] = make_plan(spec, workers, pilot=True, executor=executor)
        except BaseException as exc:  # noqa: BLE001 - re-raised in the main thread
            box["error"] = exc

    th = threading.Thread(target=_go, name="tumblerstudy-pilot", daemon=True)
    th.start()
    th.join(limit)
    if th.is_alive():
        print(f"tumblerstudy: warning: the pilot ran over {limit:g} s; the estimate below comes from "
              "the cost model (--no-pilot)", file=sys.stderr)
        return None
    if "error" in box:
        raise box["error"]
    return box["plan"]


def cmd_info(args) -> int:
    from .study import describe_archive
    from .study.guard import archive_attrs
    from .study.spec import StudyError

    if not os.path.exists(args.archive):
        raise StudyError(args.archive, "archive", "no such file")
    if not os.path.isfile(args.archive):
        raise StudyError(args.archive, "archive", "not a regular file")
    if archive_attrs(args.archive) is None:
        raise StudyError(args.archive, "archive", "not a tumblerstudy archive (not netCDF, damaged, "
                         "or written by another tool)")
    from .study.archive.reading import INFO_READ_BYTES, info_read_bytes

    try:
        need = info_read_bytes(args.archive)
    except (OSError, ValueError, KeyError, RuntimeError) as exc:
        raise StudyError(args.archive, "archive", "not a readable tumblerstudy archive ("
                         + clip(exc, 160) + ")") from None
    if need > INFO_READ_BYTES:
        raise StudyError(args.archive, "archive", f"its coordinates and status tables claim "
                         f"{need / 2**30:.3g} GiB (the file has {os.path.getsize(args.archive)} "
                         f"bytes); more than info reads ({INFO_READ_BYTES / 2**30:g} GiB): damaged or "
                         "not written by tumblerstudy")
    try:
        text = describe_archive(args.archive)
    except (OSError, ValueError, KeyError, RuntimeError) as exc:
        raise StudyError(args.archive, "archive", "not a readable tumblerstudy archive ("
                         + clip(exc, 160) + ")") from None
    print(text)
    return 0


# --------------------------------------------------------------------------- external commands

def _external(name: str, argv) -> int:
    spec = EXTERNAL_COMMANDS[name][0]
    mod, _, fn = spec.partition(":")
    try:
        module = importlib.import_module(mod)
    except ModuleNotFoundError as exc:
        if exc.name and mod.startswith(exc.name):
            print(f"tumblerstudy: command not available ({mod} is not installed)", file=sys.stderr)
            return 1
        raise
    from .cli_checks import precheck

    precheck(name, list(argv))
    rc = getattr(module, fn)(list(argv))
    return 0 if rc is None else int(rc)


from .cli_parser import Parser as _Parser  # noqa: E402 - one-line errors with "did you mean"


def version_line() -> str:
    """``tumblerstudy VERSION (commit HASH)``, as the archive records them."""
    from .study.archive.provenance import package_commit, package_version

    commit = package_commit()
    where = f"commit {commit}" if commit else ("commit unknown: built without git metadata, "
                                                "e.g. from a plain tarball")
    return f"tumblerstudy {package_version()} ({where})"


class _VersionAction(argparse.Action):
    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        print(version_line())
        parser.exit(0)


DEVICE_HELP = "where the period loop runs (overrides [method] device; cuda: docs/gpu.md)"


def build_parser() -> argparse.ArgumentParser:
    from .study.executors import executor_choices

    executors = executor_choices()     # the executor registry
    p = _Parser(prog="tumblerstudy", description="Parameter studies of the blinking spherical tumbler. "
                "Add --debug to any command for a traceback instead of the one-line error.")
    p.add_argument("--version", action=_VersionAction,
                   help="print the version and the commit this package was built from, and exit")
    p.add_argument("--debug", action="store_true",
                   help="show the traceback instead of the one-line error (anywhere on the line)")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")

    r = sub.add_parser("run", help="run a study file and write its netCDF archive")
    r.add_argument("study", help="study file (TOML); keys documented in studies/README.md")
    r.add_argument("-o", "--output", help="archive path (default: NAME.nc in the current directory)")
    r.add_argument("--scheduler", metavar="ADDRESS", help="use an existing dask scheduler, e.g. tcp://host:8786")
    r.add_argument("--workers", type=_workers, help="worker processes of the embedded cluster (default: CPUs)")
    r.add_argument("--quiet", action="store_true", help="no progress, no summary")
    r.add_argument("--max-points", type=_points, help="override [run] max_points")
    r.add_argument("--executor", choices=executors, default=None,
                   help="threads: a thread pool in this process; cluster: dask (embedded LocalCluster "
                        "or --scheduler); inline: serial; auto (default, or [run] executor): threads "
                        "when the estimated kernel time is short, else cluster")
    r.add_argument("--connect-timeout", type=_timeout, default=10.0, metavar="SECONDS",
                   help="how long to try reaching --scheduler (default 10)")
    r.add_argument("--device", choices=("cpu", "cuda"), default=None, help=DEVICE_HELP)
    r.add_argument("--plugin", action="append", metavar="MODULE",
                   help="import MODULE (and on every worker) for outputs of your own; repeatable")
    r.add_argument("--allow-partial", action="store_true",
                   help="exit 0 even if some grid points failed (default: exit 3)")
    r.add_argument("--overwrite", action="store_true",
                   help="replace an existing file at -o that is not this study's archive")
    r.set_defaults(func=cmd_run)

    pl = sub.add_parser("plan", help="show grid size, kernels, tasks and estimated cost; computes nothing "
                        "but one pilot point per kernel output")
    pl.add_argument("study", help="study file (TOML); keys documented in studies/README.md")
    pl.add_argument("--workers", type=_workers,
                    help="worker processes to plan for (default: CPUs)")
    pl.add_argument("--max-points", type=_points, help="override [run] max_points")
    pl.add_argument("--no-pilot", action="store_true", help="estimate from the calibrated cost model only")
    pl.add_argument("--executor", choices=executors, default=None,
                    help="plan for this executor (as for run; default: auto or [run] executor)")
    pl.add_argument("--pilot-timeout", type=_timeout, default=60.0, metavar="SECONDS",
                    help="give up the pilot after this long and use the cost model (default 60)")
    pl.add_argument("--device", choices=("cpu", "cuda"), default=None, help=DEVICE_HELP)
    pl.add_argument("--plugin", action="append", metavar="MODULE", help="import MODULE for outputs of your own")
    pl.set_defaults(func=cmd_plan)

    i = sub.add_parser("info", help="summarise an archive")
    i.add_argument("archive", help="netCDF archive written by 'tumblerstudy run'")
    i.set_defaults(func=cmd_info)

    for name, (_, help_) in EXTERNAL_COMMANDS.items():
        sub.add_parser(name, help=help_, add_help=False)
    return p


# --------------------------------------------------------------------------- one line per failure

def _one_line(exc) -> str:
    msg = " ".join(str(exc).split())
    return clip(f"{type(exc).__name__}: {msg}" if msg else type(exc).__name__, 300)


def _report(exc) -> int:
    """Print the one-line message for ``exc`` and return the exit status."""
    StudyError = _study_error()
    from .study.runner import StudyInterrupted

    if isinstance(exc, StudyError):
        print(str(exc), file=sys.stderr)
        return EXIT_INPUT
    if isinstance(exc, StudyInterrupted):
        what = "terminated" if isinstance(exc.__context__, Terminated) else "interrupted"
        if exc.chunks:
            saved = (f"{exc.chunks} finished chunks ({exc.points} points) are saved in "
                     f"{os.path.basename(exc.output)}.parts; rerun the same command to resume")
        else:
            saved = "no chunk had finished yet, so nothing was saved; a rerun starts afresh"
        print(f"tumblerstudy: {what}; {saved}", file=sys.stderr)
        return EXIT_TERM if what == "terminated" else EXIT_INT
    if isinstance(exc, Terminated):
        print("tumblerstudy: terminated; finished chunks of a run are saved, rerun to resume",
              file=sys.stderr)
        return EXIT_TERM
    if isinstance(exc, KeyboardInterrupt):
        print("tumblerstudy: interrupted; finished chunks of a run are saved, rerun to resume",
              file=sys.stderr)
        return EXIT_INT
    if isinstance(exc, MemoryError):
        print("tumblerstudy: out of memory; shrink the grid or the knobs (tumblerstudy plan shows "
              "the sizes)", file=sys.stderr)
        return EXIT_ENV
    if isinstance(exc, OSError):
        where = f" ({exc.filename})" if getattr(exc, "filename", None) else ""
        why = exc.strerror or _one_line(exc)
        if exc.errno in ENV_ERRNOS or exc.errno is None:
            print(f"tumblerstudy: environment fault{where}: {why}; nothing was replaced "
                  "(free space or fix the device, then rerun)", file=sys.stderr)
            return EXIT_ENV
        print(f"tumblerstudy: cannot use{where}: {why}", file=sys.stderr)
        return EXIT_INPUT
    text = _one_line(exc)
    if "HDF error" in text or "NetCDF: " in text:
        print(f"tumblerstudy: writing or reading netCDF failed ({text}); the disk may be full or the "
              "file damaged; nothing was replaced", file=sys.stderr)
        return EXIT_ENV
    if type(exc).__module__.split(".")[0] in ("distributed", "tornado", "asyncio") or \
            isinstance(exc, (ConnectionError, TimeoutError)):
        print(f"tumblerstudy: the dask cluster failed ({text}); finished chunks are saved, "
              "rerun to resume", file=sys.stderr)
        return EXIT_ENV
    print(f"tumblerstudy: internal error: {text} (rerun with --debug for the traceback and "
          "please report it)", file=sys.stderr)
    return EXIT_ENV


def _showwarning(message, category, filename, lineno, file=None, line=None):
    text = " ".join(str(message).split())
    head = f"{filename}: "
    if text.startswith(head) and not str(filename).endswith(".py"):
        text = f"{filename}:{lineno}: {text[len(head):]}"    # a study file's line
    print(f"tumblerstudy: warning: {text}", file=sys.stderr)


def _on_sigterm(signum, frame):
    raise Terminated()


def _debug_requested(argv) -> bool:
    return "--debug" in argv or os.environ.get("TUMBLERSTUDY_DEBUG", "") not in ("", "0")


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = _debug_requested(argv)
    argv = [a for a in argv if a != "--debug"]
    if not debug:
        # distributed logs every lost connection and cancelled task at WARNING/ERROR;
        # the one line below says what happened
        os.environ.setdefault("DASK_LOGGING__DISTRIBUTED", "critical")
    old_term = None
    if sys.modules.get("threading") is None or __import__("threading").current_thread() is \
            __import__("threading").main_thread():
        try:
            old_term = signal.signal(signal.SIGTERM, _on_sigterm)
        except (ValueError, OSError):  # pragma: no cover
            old_term = None
    old_show = warnings.showwarning
    warnings.showwarning = _showwarning
    try:
        return _main(argv)
    except SystemExit:
        raise
    except BaseException as exc:  # noqa: BLE001 - every failure becomes one line
        if debug:
            raise
        if isinstance(exc, BrokenPipeError):  # e.g. ``tumblerstudy info A.nc | head``
            try:
                devnull = os.open(os.devnull, os.O_WRONLY)
                os.dup2(devnull, sys.stdout.fileno())
            except (OSError, ValueError):
                pass
            return EXIT_OK
        try:
            return _report(exc)
        except BrokenPipeError:  # pragma: no cover
            return EXIT_ENV
    finally:
        warnings.showwarning = old_show
        if old_term is not None:
            try:
                signal.signal(signal.SIGTERM, old_term)
            except (ValueError, OSError):  # pragma: no cover
                pass


def _stdout_closed() -> bool:
    if sys.stdout is None:
        return True
    try:
        fd = sys.stdout.fileno()
    except (ValueError, AttributeError, OSError):     # a stream without a descriptor (tests)
        return False
    try:
        os.fstat(fd)
    except OSError:
        return True
    return False


def _main(argv) -> int:
    if _stdout_closed():
        if argv and argv[0] in ("info", "plan"):     # their output is what they print
            print(f"tumblerstudy: standard output is closed; {argv[0]} has nowhere to print",
                  file=sys.stderr)
            return EXIT_ENV
        sys.stdout = open(os.devnull, "w")          # the other commands' summaries are dropped
    if argv and argv[0] in EXTERNAL_COMMANDS:
        return _external(argv[0], argv[1:])
    if argv and argv[0] in ("run", "plan"):
        _preload_plugins(argv[1:])    # an executor a plugin registers is a choice of --executor
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    rc = args.func(args)
    sys.stdout.flush()
    return rc


def entry() -> int:
    """The ``tumblerstudy`` console script and ``python -m tumblerstudy``: :func:`main`, then
    Ctrl-C is ignored while the interpreter shuts down.  The command has finished and its exit
    status stands; a SIGINT landing in dask's exit handlers would otherwise end the process
    with an unhandled KeyboardInterrupt (death by signal, no message)."""
    import signal

    # one BLAS thread in this process, as on the cluster's workers (executors.cluster.WORKER_ENV):
    # the threads executor runs its tasks here, and OpenBLAS's own thread pool costs ~0.07 s of
    # CPU at numpy's import (a third of a small study's fixed cost, issue 22); a value the
    # user set is kept
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    rc = main()
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    except (ValueError, OSError):  # pragma: no cover - not the main thread
        pass
    return rc


if __name__ == "__main__":  # pragma: no cover
    sys.exit(entry())
