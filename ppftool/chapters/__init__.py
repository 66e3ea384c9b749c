"""The chapter reproductions: README pages of chapters 3-6 built from stage files and figures.

``chapters.mk`` builds each chapter's stage files with the ``ppftool`` command line into
``build/chapterN/``; ``python -m ppftool.chapters build N DIR`` then computes what the command line
does not (the scalar locus, the excess zeros, a pole's path), draws the chapter's own figures
(:mod:`ppftool.chapters.figures`) and writes ``DIR/README.md``, every number taken from a stage file
or computed from one, beside the thesis's own (``ppftool/data/thesis.json``).
``python -m ppftool.chapters options ...`` prints the command-line options a chapter's stage needs
from the thesis's numbers (ratios, damping, amplitudes) so that the Makefile types none of them.
"""

import importlib

CHAPTERS = (3, 4, 5, 6)


def build(number: int, directory, fast: bool = False):
    """Write chapter ``number``'s README.md and figures into ``directory``; returns its path.

    ``fast`` thins the chapter's own computations (the excess-zero paths, the pole path) for the
    smoke run.
    """
    if int(number) not in CHAPTERS:
        raise ValueError(f"no chapter {number}: the chapters are {CHAPTERS}")
    module = importlib.import_module(f"ppftool.chapters.chapter{int(number)}")
    return module.build(directory, fast=fast)
