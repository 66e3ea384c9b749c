"""``python -m ppftool.chapters``: build a chapter page, or print a stage's options from the thesis.

```
python -m ppftool.chapters build 6 build/chapter6 [--fast]
python -m ppftool.chapters summary build
python -m ppftool.chapters options design two build/chapter6/id.h5
python -m ppftool.chapters options compensated two build/chapter6/id.h5
python -m ppftool.chapters options targets three build/chapter6/id.h5
python -m ppftool.chapters options sine two 3 build/chapter6/beam.h5 [--thesis-frequency]
python -m ppftool.chapters options six-mode-model build/chapter3/beam.h5
python -m ppftool.chapters options clamp-model build/chapter5/beam.h5
```
"""

import argparse
import shlex
import sys

from ppftool.chapters import build, options, summary_lines
from ppftool.chapters.common import load


def _stage(path):
    from pathlib import Path

    stage = load(Path(path).parent, Path(path).name)
    if stage is None:
        raise SystemExit(f"Error: {path}: no such file")
    return stage


def main(argv=None) -> None:
    """Build a chapter page (``build N DIR``), print a stage's options from the thesis, or one
    line per chapter page built under a folder (``summary DIR``)."""
    parser = argparse.ArgumentParser(prog="python -m ppftool.chapters")
    sub = parser.add_subparsers(dest="command", required=True)
    b = sub.add_parser("build", help="write a chapter's README.md and figures")
    b.add_argument("chapter", type=int, choices=(3, 4, 5, 6))
    b.add_argument("directory")
    b.add_argument("--fast", action="store_true", help="thinner computations (smoke run)")
    o = sub.add_parser("options", help="print a stage's command-line options")
    o.add_argument(
        "what",
        choices=("design", "compensated", "targets", "sine", "six-mode-model", "clamp-model"),
    )
    o.add_argument("args", nargs="+")
    o.add_argument("--thesis-frequency", action="store_true")
    s = sub.add_parser("summary", help="one line per chapter page built under a folder")
    s.add_argument("directory")
    a = parser.parse_args(argv)
    if a.command == "build":
        print(build(a.chapter, a.directory, fast=a.fast))
        return
    if a.command == "summary":
        print("\n".join(summary_lines(a.directory)))
        return
    try:
        words = _options(a)
    except BaseException:
        # make runs `ppftool design $(python -m ppftool.chapters options ...)`, and a failed
        # $(...) inside a command's arguments does not stop it: the stage would run on its
        # defaults. A word no command takes makes the stage fail too (its error names it).
        sys.stdout.write(f"{FAILED}\n")
        raise
    sys.stdout.write(shlex.join(words) + "\n")


FAILED = "--chapters-options-failed"
"""What ``options`` prints when it fails (see :func:`main`)."""


def _options(a) -> list[str]:
    if a.what in ("design", "compensated", "targets"):
        case, path = a.args
        compensation = "plant" if a.what == "compensated" else "none"
        targets_only = a.what == "targets"
        return options.design_options(case, _stage(path), targets_only, compensation)
    if a.what == "sine":
        case, mode, path = a.args
        return options.sine_options(case, int(mode), _stage(path), a.thesis_frequency)
    if a.what == "six-mode-model":
        return options.six_mode_options(_stage(a.args[0]))
    return options.clamp_options(_stage(a.args[0]))


if __name__ == "__main__":
    main()
