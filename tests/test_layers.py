"""The package's import structure, read from the source (``ast``, nothing imported):

* no import cycle between modules (a package's ``__init__`` importing its own submodules
  is an edge like any other, so a submodule that imports from its package's
  ``__init__`` closes a cycle);
* no module imports from a layer above its own.  The layers, bottom up:
  ``protocol`` and ``analytic`` -> ``model`` -> ``dynamics`` -> the outputs (``scenes``)
  -> the engine (``study``) -> the command line and the figures (``cli``, ``figures``,
  ``demo``, ``findings``, ``tradeoff``, ``__main__`` and the root package, whose
  ``__init__`` is the public facade).

Imports inside functions count (deferring an import hides a dependency, it does not
remove it); imports under ``if TYPE_CHECKING:`` do not (they never run).  The package's
``__version__`` and ``__commit__`` are constants of the root package (set at build time),
readable from every layer.
"""

from __future__ import annotations

import ast
import pathlib

import tumblerstudy

PKG = pathlib.Path(tumblerstudy.__file__).resolve().parent
ROOT = "tumblerstudy"

#: ``(prefix, layer)``: the longest matching prefix of a module's name gives its layer.
LAYERS = [("tumblerstudy.protocol", 0), ("tumblerstudy.analytic", 0), ("tumblerstudy.validate", 0),
          # plain data of the method registry and the numpy twin of the closed form: outside
          # the model package only so that importing them loads no Numba
          ("tumblerstudy.method_names", 0), ("tumblerstudy.points", 0),
          ("tumblerstudy.compile_cache", 0), ("tumblerstudy.native", 0),
          ("tumblerstudy.closed_form_numpy", 1), ("tumblerstudy.api_numpy", 1),
          ("tumblerstudy.model", 1), ("tumblerstudy.dynamics", 2), ("tumblerstudy.scenes", 3),
          ("tumblerstudy.study", 4), ("tumblerstudy.cli", 5), ("tumblerstudy.figures", 5),
          ("tumblerstudy.demo", 5), ("tumblerstudy.findings", 5), ("tumblerstudy.tradeoff", 5),
          ("tumblerstudy.__main__", 5), ("tumblerstudy", 5)]
LAYER_NAMES = {0: "protocol/analytic", 1: "model", 2: "dynamics", 3: "outputs (scenes)",
               4: "engine (study)", 5: "CLI/figures"}

#: Names of the root package that any layer may import (constants, not the facade).
ROOT_CONSTANTS = {"__version__", "__commit__"}

#: ``(importer, imported): reason`` -- the only edges allowed across the rules above.
#: Keep it tiny; every entry says why it cannot simply be fixed here.
ALLOWED = {
    # get_output() loads the built-in outputs on first lookup; the loader walks the
    # package and lives in its __init__, which imports base (deferred, so it runs once
    # both are initialised).  Fix: the loader in base.py, re-exported by __init__.
    ("tumblerstudy.scenes.base", "tumblerstudy.scenes"):
        "the output registry's lazy loader lives in scenes/__init__",
    # an output module's ``if __name__ == "__main__":`` block (a small command line)
    # opens archives through the facade (tumblerstudy.open_archive: the engine)
    ("tumblerstudy.scenes.mixing", "tumblerstudy"): "its __main__ block reads archives",
}


def modules() -> dict:
    """``{module name: path}`` of every module of the package."""
    out = {}
    for path in sorted(PKG.rglob("*.py")):
        rel = path.relative_to(PKG.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _is_package(name, mods):
    return mods.get(name, pathlib.Path()).name == "__init__.py"


def _type_checking_nodes(tree) -> set:
    """The import nodes under ``if TYPE_CHECKING:`` (they never run)."""
    skip = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If):
            t = node.test
            name = t.id if isinstance(t, ast.Name) else getattr(t, "attr", None)
            if name == "TYPE_CHECKING":
                for sub in node.body:
                    skip.update(id(n) for n in ast.walk(sub))
    return skip


def imports_of(name, path, mods) -> set:
    """The package modules ``name`` imports (``from X import m``: ``X.m`` if it is a
    module, else ``X``; ``from tumblerstudy import __version__``: no edge)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    skip = _type_checking_nodes(tree)
    here = name if _is_package(name, mods) else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here.split(".")
                base = base[:len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            names = [a.name for a in node.names]
            if target == ROOT and set(names) <= ROOT_CONSTANTS:
                continue
            subs = [f"{target}.{n}" for n in names if f"{target}.{n}" in mods]
            found.update(subs)
            if len(subs) < len(names):
                found.add(target)
    out = set()
    for imp in found:
        if imp == ROOT or imp.startswith(ROOT + "."):
            while imp not in mods and "." in imp:       # an attribute path: its module
                imp = imp.rpartition(".")[0]
            if imp != name:
                out.add(imp)
    return out


def graph() -> dict:
    mods = modules()
    return {name: imports_of(name, path, mods) for name, path in mods.items()}


def layer(name) -> int:
    """The layer of module ``name`` (its longest prefix in :data:`LAYERS`)."""
    return next(lay for pre, lay in sorted(LAYERS, key=lambda x: -len(x[0]))
                if name == pre or name.startswith(pre + "."))


def cycles(g) -> list:
    """Strongly connected components of more than one module (Tarjan, iterative)."""
    index, low, on, stack, out = {}, {}, set(), [], []
    counter = [0]
    for root in g:
        if root in index:
            continue
        work = [(root, iter(sorted(g[root])))]
        index[root] = low[root] = counter[0]
        counter[0] += 1
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            for w in it:
                if w not in g:
                    continue
                if w not in index:
                    index[w] = low[w] = counter[0]
                    counter[0] += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(g[w]))))
                    break
                if w in on:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on.discard(w)
                        comp.append(w)
                        if w == v:
                            break
                    if len(comp) > 1:
                        out.append(sorted(comp))
    return out


def _without_allowed(g) -> dict:
    return {m: {i for i in imps if (m, i) not in ALLOWED} for m, imps in g.items()}


def test_no_import_cycle_between_modules():
    found = cycles(_without_allowed(graph()))
    assert not found, "import cycles: " + "; ".join(" <-> ".join(c) for c in found)


def test_no_module_imports_from_a_layer_above_its_own():
    bad = []
    for m, imps in _without_allowed(graph()).items():
        for i in sorted(imps):
            if layer(i) > layer(m):
                bad.append(f"{m} ({LAYER_NAMES[layer(m)]}) imports {i} ({LAYER_NAMES[layer(i)]})")
    assert not bad, "imports from a layer above:\n" + "\n".join(bad)


def test_every_allowed_edge_is_still_needed():
    g = graph()
    stale = [f"{a} -> {b}" for a, b in ALLOWED if b not in g.get(a, ())]
    assert not stale, "allow-list entries no longer needed (remove them): " + ", ".join(stale)


def test_the_reader_finds_deferred_and_relative_imports(tmp_path):
    """The reader itself: a deferred relative import inside a function is an edge, one
    under ``if TYPE_CHECKING:`` is not."""
    src = ("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from ..cli import main\n"
           "def f():\n    from ..scenes.base import Output\n    from .. import __version__\n")
    p = tmp_path / "x.py"
    p.write_text(src)
    mods = modules()
    got = imports_of("tumblerstudy.study.x", p, {**mods, "tumblerstudy.study.x": p})
    assert got == {"tumblerstudy.scenes.base"}


#: the longest a module of the package may be (issue: modules of one idea, none over 500 lines)
MAX_MODULE_LINES = 500


def test_no_module_over_500_lines():
    long = {name: n for name, path in modules().items()
            if (n := len(path.read_text(encoding="utf-8").splitlines())) > MAX_MODULE_LINES}
    assert not long, f"modules over {MAX_MODULE_LINES} lines: {long}"
