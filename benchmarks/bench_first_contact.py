"""First contact (issue 22): the CPU time of the first commands a new user types, side by side.

    python benchmarks/bench_first_contact.py [--repeat 3]

Each command runs in a fresh process (warm caches: one untimed run first); its CPU time is
``RUSAGE_CHILDREN`` (the process and its reaped children), the least of ``--repeat``.  Printed
beside the targets of issue 22, with the load average: ``python -c "import tumblerstudy"``,
``tumblerstudy --help`` (<= 0.2 s), ``plan``, ``info`` on the quickstart archive (<= 0.4 s),
``compare``, the warm quickstart ``tumblerstudy run`` (<= 0.7 s and no more than the plain
numpy script of the same study, ``benchmarks/numpy_quickstart.py``, run beside it, as typed
and with one OpenBLAS thread: the command line sets ``OPENBLAS_NUM_THREADS=1`` for itself
unless the user did, which saves it ~0.07 s of numpy's import; and beside it the same run with
the map from the numpy lanes rather than the shipped object code, ``TUMBLERSTUDY_NATIVE=0``:
``tumblerstudy/native.py``), and the
first quickstart on a cold Numba cache (an empty ``NUMBA_CACHE_DIR`` before each run: what
the first run after ``pip install .`` meets, <= 5 s), beside the same run with the numpy lanes
switched off (``TUMBLERSTUDY_NUMPY_LANES=0``: every kernel compiled, timed once; skip it with
``--no-compiled``), notebook 05's first study (``studies/figure_psecs_wns.toml``, poincare)
on a cold cache, and the README's first lines of Python (``ts.iterate``, ``ts.orbit``,
``ts.bulk_radius``: ``tumblerstudy/api_numpy.py``) on a cold cache, beside the same lines on
the numpy lanes and with every call compiled, on a warm cache and (unless ``--no-compiled``) a cold one; with those,
once, the README's whole first Python block on a cold cache.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _clock import load  # noqa: E402

ROOT = HERE.parent
STUDY = str(ROOT / "studies" / "quickstart.toml")
PSECS = str(ROOT / "studies" / "figure_psecs_wns.toml")


def readme_block() -> str:
    """The first Python block of the README's "Using it"."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    part = text[text.index("## Using it"):]
    start = part.index("```python\n") + len("```python\n")
    return part[start:part.index("```", start)]


def first_python() -> str:
    """The README block's import and its first paragraph (ts.iterate, ts.orbit,
    ts.bulk_radius, a bowl depth)."""
    paras = readme_block().split("\n\n")
    return paras[0] + "\n" + paras[1] + "\n"


def child_cpu(args, before=None):
    a = resource.getrusage(resource.RUSAGE_CHILDREN)
    if before:
        before()
    subprocess.run(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)   # compare may exit 1-2
    b = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (b.ru_utime - a.ru_utime) + (b.ru_stime - a.ru_stime)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-compiled", action="store_true",
                    help="skip the cold quickstart with every kernel compiled (~15 s of CPU)")
    a = ap.parse_args(argv)
    py = sys.executable
    ts = [py, "-m", "tumblerstudy"]
    first = first_python()
    with tempfile.TemporaryDirectory() as d:
        arc = os.path.join(d, "quickstart.nc")
        out = os.path.join(d, "q2.nc")
        subprocess.run(ts + ["run", STUDY, "-o", arc, "--quiet"], check=True)

        cache = os.path.join(d, "numba-cache")

        def rm():
            if os.path.exists(out):
                os.remove(out)

        def cold():
            rm()
            shutil.rmtree(cache, ignore_errors=True)
            os.mkdir(cache)
        cold_env = ["env", f"NUMBA_CACHE_DIR={cache}"]
        cases = [("python -c 'import tumblerstudy'", [py, "-c", "import tumblerstudy"], None, None),
                 ("tumblerstudy --help", ts + ["--help"], None, 0.2),
                 ("tumblerstudy plan quickstart.toml", ts + ["plan", STUDY], None, None),
                 ("tumblerstudy info quickstart.nc", ts + ["info", arc], None, 0.4),
                 ("tumblerstudy compare a.nc a.nc", ts + ["compare", arc, arc], None, None),
                 ("tumblerstudy run quickstart.toml (warm)", ts + ["run", STUDY, "-o", out, "--quiet"],
                  rm, 0.7),
                 # the map from numpy rather than the shipped object (tumblerstudy/native.py)
                 ("  the same, numpy lanes (no object)",
                  ["env", "TUMBLERSTUDY_NATIVE=0"] + ts + ["run", STUDY, "-o", out, "--quiet"],
                  rm, None),
                 ("numpy script of the same study", [py, str(HERE / "numpy_quickstart.py")], None,
                  None),
                 # the same script with one OpenBLAS thread, as the command line runs itself
                 ("  the same, OPENBLAS_NUM_THREADS=1",
                  ["env", "OPENBLAS_NUM_THREADS=1", py, str(HERE / "numpy_quickstart.py")], None,
                  None),
                 ("tumblerstudy run quickstart.toml (cold)",
                  cold_env + ts + ["run", STUDY, "-o", out, "--quiet"], cold, 5.0),
                 # notebook 05's first study (poincare, Fig. psecs_wns) on a cold Numba cache
                 ("tumblerstudy run figure_psecs_wns.toml (cold)",
                  cold_env + ts + ["run", PSECS, "-o", out, "--quiet"], cold, None),
                 # the README's first lines of Python (tumblerstudy/api_numpy.py), cold and
                 # with every call compiled on a warm cache
                 ("README's first Python lines (cold)", cold_env + [py, "-c", first], cold,
                  None),
                 ("  the same, numpy lanes (no object)",
                  cold_env + ["TUMBLERSTUDY_NATIVE=0", py, "-c", first], cold, None),
                 ("  the same compiled, warm cache",
                  ["env", "TUMBLERSTUDY_NUMPY_LANES=0", py, "-c", first], None, None)]
        for _, args, pre, _ in cases:                       # warm everything once
            if pre:
                pre()
            subprocess.run(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        print(load())
        res = {}
        for name, args, pre, target in cases:
            t = min(child_cpu(args, pre) for _ in range(a.repeat))
            res[name] = t
            tg = "" if target is None else f"  target <= {target} s [{'met' if t <= target else 'NOT met'}]"
            print(f"{name:42s} {t:6.3f} s CPU{tg}")
        if not a.no_compiled:
            name = "  the same, every kernel compiled"
            t = child_cpu(cold_env + ["TUMBLERSTUDY_NUMPY_LANES=0"] + ts
                          + ["run", STUDY, "-o", out, "--quiet"], cold)
            print(f"{name:42s} {t:6.3f} s CPU (once)")
            name = "README's first Python lines, compiled cold"
            t = child_cpu(cold_env + ["TUMBLERSTUDY_NUMPY_LANES=0", py, "-c", first], cold)
            print(f"{name:42s} {t:6.3f} s CPU (once)")
            # the README's whole Python block (run_study writes into the folder: a copy of
            # studies/ in a scratch one), cold: what a new user's first session costs
            work = os.path.join(d, "readme")
            shutil.copytree(ROOT / "studies", os.path.join(work, "studies"))
            a0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            cold()
            subprocess.run(cold_env + [py, "-c", readme_block()], cwd=work,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
            b0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            t = (b0.ru_utime - a0.ru_utime) + (b0.ru_stime - a0.ru_stime)
            print(f"{'README Python block, cold cache':42s} {t:6.3f} s CPU (once)")
        q, n = res["tumblerstudy run quickstart.toml (warm)"], res["numpy script of the same study"]
        n1 = res["  the same, OPENBLAS_NUM_THREADS=1"]
        print(f"quickstart / numpy script: {q / n:.2f} [{'met' if q <= n else 'NOT met'}] "
              f"({q / n1:.2f} against the script with one BLAS thread); {load()}")


if __name__ == "__main__":
    main()
