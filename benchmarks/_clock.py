"""The clock of every benchmark here: CPU time, with the load printed beside it.

The machines these run on are shared and loaded, so wall time measures the neighbours as
much as the code.  :func:`cpu` is the CPU time of this process (all its threads) plus that
of its finished, waited-for child processes; :func:`load` is the line to print beside the
figures (``os.getloadavg``), so that a reader can tell a loaded run from a quiet one.
"""

from __future__ import annotations

import os
import resource
import time


def cpu() -> float:
    """Seconds of CPU: this process (every thread) and its reaped children."""
    ch = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + ch.ru_utime + ch.ru_stime


def load() -> str:
    """``load average 1.23 0.98 0.80 (1, 5, 15 min) on N CPUs``."""
    a, b, c = os.getloadavg()
    return f"load average {a:.2f} {b:.2f} {c:.2f} (1, 5, 15 min) on {os.cpu_count()} CPUs"


def tree_cpu() -> float:
    """Seconds of CPU of this process, its live descendants (pool or dask worker
    processes, recursively) and its reaped children: the CPU a multi-process run costs.
    Take differences only while the same processes are alive."""
    import psutil

    me = psutil.Process()
    total = cpu()
    for p in me.children(recursive=True):
        try:
            t = p.cpu_times()
            total += t.user + t.system
        except psutil.Error:        # exited meanwhile: counted by RUSAGE_CHILDREN if ours
            pass
    return total


def against_base(here, base, rounds, run):
    """Time this tree ``here`` and the commit ``base`` (a detached git worktree) side by side,
    ``rounds`` times in turn: ``run(tree, key)`` (``key`` is ``"base"`` or ``"this"``) returns
    ``{case: seconds, "_load": load}``.  Returns ``{"base": {...}, "this": {...}}``, the least
    time of each case over the rounds, and prints each round's load."""
    import subprocess
    import tempfile
    from pathlib import Path

    git = ["git", "-C", str(here)]
    best = {"base": {}, "this": {}}
    with tempfile.TemporaryDirectory() as tmp:
        wt = Path(tmp) / "base"
        subprocess.run(git + ["worktree", "add", "--detach", "-q", str(wt), base], check=True)
        try:
            for r in range(rounds):
                for key, tree in (("base", wt), ("this", here)):
                    res = run(tree, key)
                    print(f"round {r + 1} {key:4s}: load {res.pop('_load'):.2f}", flush=True)
                    for k, v in res.items():
                        best[key][k] = min(v, best[key].get(k, float("inf")))
        finally:
            subprocess.run(git + ["worktree", "remove", "--force", str(wt)], check=False)
    return best
