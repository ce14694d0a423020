"""The command line's argument parser: argparse, with one-line errors (exit status 2) and
"did you mean" for a misspelt subcommand, choice or option (difflib), and the types of
the options that take numbers."""

from __future__ import annotations

import argparse
import math
import re

from .validate import did_you_mean

_CHOICE = re.compile(r"invalid choice: '(?P<word>[^']*)' \(choose from (?P<choices>.*)\)")
_UNKNOWN = re.compile(r"unrecognized arguments: (?P<args>.*)")


class Parser(argparse.ArgumentParser):
    """``argparse.ArgumentParser`` whose error is one line with a suggestion."""

    def error(self, message):
        m = _CHOICE.search(message)
        if m:
            choices = [c.strip().strip("'") for c in m.group("choices").split(",")]
            hint = did_you_mean(m.group("word"), choices)
            if hint:
                message = f"{message}; {hint.strip()}"
        m = _UNKNOWN.search(message)
        if m:
            opts = sorted(_options(self))
            for word in m.group("args").split():
                hint = did_you_mean(word.split("=")[0], opts) if word.startswith("-") else ""
                if hint:
                    message = f"{message}; {word}: {hint.strip()}"
                    break
        self.exit(2, f"{self.prog}: {message}\n")


def _options(parser) -> set:
    """The option strings of ``parser`` and of its subcommands' parsers."""
    out = set()
    for a in parser._actions:
        out.update(a.option_strings)
        if isinstance(a, argparse._SubParsersAction):
            for sub in a.choices.values():
                out |= _options(sub)
    return out


#: the longest --connect-timeout (seconds)
MAX_CONNECT_TIMEOUT = 3600.0


# --------------------------------------------------------------------------- argument types

def _workers(text):
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid value {text!r}; expected an integer >= 1") from None
    from .study.guard import max_workers

    lim = max_workers()
    if not 1 <= v <= lim:
        raise argparse.ArgumentTypeError(f"{v} is out of range; expected an integer in [1, {lim}] "
                                         "(~150 MB of memory per worker on this machine)")
    return v


def _timeout(text):
    try:
        v = float(text)
    except ValueError:
        v = float("nan")
    if not (math.isfinite(v) and 0 < v <= MAX_CONNECT_TIMEOUT):
        raise argparse.ArgumentTypeError(f"invalid value {text!r}; expected seconds in "
                                         f"(0, {MAX_CONNECT_TIMEOUT:g}]")
    return v


def _points(text):
    try:
        v = int(text)
    except ValueError:
        v = 0
    if v < 1:
        raise argparse.ArgumentTypeError(f"invalid value {text!r}; expected an integer >= 1")
    return v
