"""The command line's argument parser: argparse, with one-line errors (exit status 2) and
"did you mean" for a misspelt subcommand, choice or option (difflib)."""

from __future__ import annotations

import argparse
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
