"""Length and cyclomatic complexity of every function of some modules, read with ``ast``.

    python tools/complexity.py tumblerstudy/study/runner.py [MORE.py ...] [--over N]

Complexity is McCabe's count: 1, plus one per ``if``/``elif``, loop, ``except``,
conditional expression, ``assert`` and comprehension (and its ``if`` clauses), plus the
operands of each ``and``/``or`` beyond the first.  ``--over N`` lists only functions of
complexity above ``N``.  Nested functions are counted in their own right and inside their
parent.
"""

from __future__ import annotations

import ast
import sys


def complexity(fn) -> int:
    n = 1
    for node in ast.walk(fn):
        if isinstance(node, (ast.If, ast.For, ast.AsyncFor, ast.While, ast.IfExp,
                             ast.ExceptHandler, ast.Assert)):
            n += 1
        elif isinstance(node, ast.comprehension):
            n += 1 + len(node.ifs)
        elif isinstance(node, ast.BoolOp):
            n += len(node.values) - 1
    return n


def main(argv) -> int:
    over = -1
    if "--over" in argv:
        i = argv.index("--over")
        over = int(argv[i + 1])
        argv = argv[:i] + argv[i + 2:]
    for path in argv:
        with open(path, encoding="utf-8") as fh:
            tree = ast.parse(fh.read(), path)
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                c = complexity(node)
                if c > over:
                    print(f"{path}:{node.lineno} {node.name}: {node.end_lineno - node.lineno + 1} "
                          f"lines, complexity {c}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
