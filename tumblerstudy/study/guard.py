"""Refusals that protect the user's files and machine, shared by every command.

* :func:`check_run_output` / :func:`check_new_output`: an output path is refused when
  it is a symbolic link, a FIFO, a device, a socket or a directory, when it is one of
  the command's inputs (the study file, the archive read), when an existing file there
  is of another kind (not a netCDF archive written by tumblerstudy, not a PNG), or --
  for ``run`` -- when it holds the archive of *another* study (another ``[study]
  name``, or the same name from another study file).  ``overwrite=True`` (``run
  --overwrite``) lifts only the last two.
* :func:`check_workers`: ``--workers`` between 1 and :func:`max_workers`.
* :func:`unguarded_script_call`: is ``run_study`` being called from the top level of
  a script without an ``if __name__ == "__main__":`` guard?  Dask's spawned workers
  would re-run that script; :func:`~tumblerstudy.study.runner.run_study` then uses
  threads instead of worker processes.
"""

from __future__ import annotations

import ast
import os
import stat
import sys

from .errors import StudyError

#: Bytes of memory a dask worker process takes before any work (measured ~150 MB).
WORKER_BYTES = 150 * 2**20
#: Absolute upper bound on ``--workers``.
MAX_WORKERS_ABS = 1024
#: Longest archive file name accepted (bytes); part and temporary names add ~40.
MAX_BASENAME = 200

HDF5_MAGIC = b"\x89HDF\r\n\x1a\n"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _magic(path, n=8):
    try:
        with open(path, "rb") as fh:
            return fh.read(n)
    except OSError:
        return b""


def netcdf_attrs(path):
    """Global attributes of the netCDF file at ``path``, or ``None`` if it is not one."""
    head = _magic(path)
    if not (head.startswith(HDF5_MAGIC) or head[:3] == b"CDF"):
        return None
    try:
        import netCDF4

        with netCDF4.Dataset(path, "r") as nc:
            attrs = {k: nc.getncattr(k) for k in nc.ncattrs()}
            attrs["_data_model"] = nc.data_model
    except Exception:
        return None
    return attrs


def archive_attrs(path):
    """Global attributes of a tumblerstudy archive at ``path``, or ``None`` if it is not one."""
    attrs = netcdf_attrs(path)
    if attrs is None or "study_fingerprint" not in attrs:
        return None
    return attrs


def _same(a, b):
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def _kind_of(st_mode):
    for test, word in ((stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"),
                       (stat.S_ISDIR, "a directory")):
        if test(st_mode):
            return word
    return None


def _basic(path, label, inputs, key):
    """Refusals common to every output: links, special files, inputs, over-long names."""
    ap = os.path.abspath(path)
    base = os.path.basename(ap)
    if not base:
        raise StudyError(label, key, f"{path!r} names a directory; give a file name")
    if len(base.encode("utf-8", "surrogateescape")) > MAX_BASENAME:
        raise StudyError(label, key, f"file name of {len(base.encode('utf-8', 'surrogateescape'))} "
                         f"bytes; at most {MAX_BASENAME} (the filesystem limit is 255 and "
                         "temporary names add to it)")
    if os.path.islink(ap):
        raise StudyError(label, key, f"{path} is a symbolic link; give the real path "
                         f"({os.path.realpath(ap)}) if that file is to be replaced")
    try:
        st = os.stat(ap)
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise StudyError(label, key, f"cannot write {path}: {exc.strerror}") from None
    if st is not None:
        what = _kind_of(st.st_mode)
        if what == "a directory":
            raise StudyError(label, key, f"{path} is a directory")
        if what:
            raise StudyError(label, key, f"{path} is {what}; give the path of a regular file")
    for i in inputs:
        if i is not None and st is not None and _same(ap, i):
            raise StudyError(label, key, f"{path} is an input of this command; writing there would "
                             "destroy it (choose another output path)")
    return st


def check_run_output(path, spec, *, overwrite=False, explicit=True):
    """Refuse an archive path ``run`` must not write (see the module docstring).

    ``explicit``: the path was given (``-o``); a default path ``NAME.nc`` is also
    refused when its archive was written from another study file of the same name."""
    label = spec.label
    study_file = label if os.path.isfile(label) else None
    st = _basic(path, label, [study_file], "output")
    parts = os.path.abspath(path) + ".parts"
    if os.path.lexists(parts) and (os.path.islink(parts) or not os.path.isdir(parts)):
        raise StudyError(label, "output", f"{parts} exists and is not a directory of part files")
    if st is None or overwrite:
        return
    attrs = archive_attrs(path)
    if attrs is None:
        raise StudyError(label, "output", f"{path} exists and is not a tumblerstudy archive; "
                         "remove it, choose another -o, or pass --overwrite")
    other = str(attrs.get("title", ""))
    if other != spec.name:
        raise StudyError(label, "output", f"{path} holds the archive of study {other!r}, not "
                         f"{spec.name!r}; choose another -o or pass --overwrite")
    prev_file = str(attrs.get("study_file", ""))
    if (not explicit and study_file is not None and prev_file
            and prev_file != os.path.basename(study_file)):
        raise StudyError(label, "output", f"{path} was written from study file {prev_file!r} "
                         f"(same [study] name {spec.name!r}); give this study another name or -o, "
                         "or pass --overwrite")  # noqa: E501


def check_work_file(work, spec, *, overwrite=False):
    """Refuse (one line) to reuse or discard the interrupted work file of *another* study
    (its ``title``, another ``[study] name``); ``overwrite`` lifts this.  Call under the
    run lock, after :meth:`~tumblerstudy.study.store.WorkDir.check_entries`."""
    if overwrite or not os.path.lexists(work):
        return
    attrs = netcdf_attrs(work)
    other = None if attrs is None else attrs.get("title")
    if other is not None and str(other) != spec.name:
        parts = os.path.basename(os.path.dirname(work))
        raise StudyError(spec.label, "output", f"{parts}/work.nc is the interrupted run of study "
                         f"{str(other)!r}, not {spec.name!r}; rerun that study to finish it, choose "
                         "another -o, or pass --overwrite")


def check_new_output(path, *, label, inputs=(), kind="archive", key="output", overwrite_same_kind=True):
    """Refuse an output path of ``compare`` (``kind="archive"``: an existing file there must
    be an earlier ``compare`` output), ``figure`` (``kind="png"``: a PNG) or ``tradeoff``
    (``kind="tradeoff"``: an earlier tradeoff archive)."""
    st = _basic(path, label, list(inputs), key)
    if st is None:
        d = os.path.dirname(os.path.abspath(path))
        if not os.path.isdir(d):
            raise StudyError(label, key, f"cannot write {path}: directory "
                             f"{os.path.dirname(path) or '.'} does not exist")
        return
    if not overwrite_same_kind:
        raise StudyError(label, key, f"{path} exists; choose another path")
    if kind == "png":
        if _magic(path) != PNG_MAGIC and st.st_size > 0:
            raise StudyError(label, key, f"{path} exists and is not a PNG image; it would be "
                             "overwritten (choose another -o)")
    elif kind == "tradeoff":
        attrs = netcdf_attrs(path)
        if attrs is None or "trade-off" not in str(attrs.get("title", "")):
            raise StudyError(label, key, f"{path} exists and is not an archive of this command; it "
                             "would be overwritten (choose another -o)")
    else:
        from .archive.writer import COMPARE_OUTPUT_ATTR

        attrs = netcdf_attrs(path)
        if attrs is None or COMPARE_OUTPUT_ATTR not in attrs:
            # a study archive compared --in-place holds the comparison too: still the
            # study's archive, never replaced by another comparison
            raise StudyError(label, key, f"{path} exists and is not the output of an earlier "
                             "compare -o; it would be overwritten (choose another -o)")


def max_workers() -> int:
    """Largest ``--workers``: the memory for ~150 MB per worker process, at most 1024."""
    try:
        mem = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        mem = 16 * 2**30
    return int(max(1, min(MAX_WORKERS_ABS, mem // WORKER_BYTES)))


def check_workers(workers, label):
    if workers is None:
        return
    lim = max_workers()
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= lim:
        raise StudyError(label, "--workers", f"got {workers!r}; expected an integer in [1, {lim}] "
                         f"(~{WORKER_BYTES // 2**20} MB of memory per worker on this machine)")


def unguarded_script_call() -> bool:
    """True when called (through ``run_study``) from module-level code of a script
    ``__main__`` that is not inside an ``if __name__ == "__main__":`` block."""
    main = sys.modules.get("__main__")
    fname = getattr(main, "__file__", None)
    if main is None or not fname or not os.path.isfile(fname):
        return False
    frame = sys._getframe(1)
    while frame is not None:
        if frame.f_code.co_name == "<module>" and frame.f_globals is vars(main):
            break
        frame = frame.f_back
    if frame is None:
        return False  # called from a function: the function may be called under a guard
    try:
        with open(fname, "rb") as fh:
            tree = ast.parse(fh.read())
    except (OSError, SyntaxError, ValueError):
        return True
    line = frame.f_lineno
    for node in tree.body:
        if isinstance(node, ast.If) and _is_main_test(node.test):
            if node.lineno <= line <= (node.end_lineno or node.lineno):
                return False
    return True


def _is_main_test(test) -> bool:
    if not isinstance(test, ast.Compare) or len(test.ops) != 1 or not isinstance(test.ops[0], ast.Eq):
        return False
    sides = [test.left, test.comparators[0]]
    names = [s for s in sides if isinstance(s, ast.Name) and s.id == "__name__"]
    consts = [s for s in sides if isinstance(s, ast.Constant) and s.value == "__main__"]
    return bool(names and consts)


def announce_dashboard(client, quiet):
    """Print the dask dashboard address of a cluster we started (unless ``quiet``)."""
    link = getattr(client, "dashboard_link", None)
    if link and quiet is not True:
        print(f"tumblerstudy: dask dashboard at {link}", file=sys.stderr, flush=True)


__all__ = ["check_run_output", "check_new_output", "check_workers", "max_workers",
           "unguarded_script_call", "archive_attrs", "announce_dashboard"]
