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
from pathlib import Path

CHAPTERS = (3, 4, 5, 6)


def build(number: int, directory, fast: bool = False):
    """Write chapter ``number``'s README.md and figures into ``directory``; returns its path.

    ``fast`` thins the chapter's own computations (the excess-zero paths, the pole path) for the
    smoke run and draws its figures at :data:`~ppftool.chapters.figures.DRAFT_DPI`.
    """
    if int(number) not in CHAPTERS:
        raise ValueError(f"no chapter {number}: the chapters are {CHAPTERS}")
    from ppftool.chapters import figures

    module = importlib.import_module(f"ppftool.chapters.chapter{int(number)}")
    if not fast:
        return module.build(directory, fast=fast)
    with figures.resolution(figures.DRAFT_DPI):
        return module.build(directory, fast=fast)


def summary_lines(out_dir) -> list[str]:
    """One line per chapter under ``out_dir`` (``make chapters`` prints them at the end).

    Each names the page and counts its stage files and figures; the time is from the oldest of
    them to the page (with ``make -j2`` the chapters' spans overlap), so a page rebuilt alone
    from old stage files shows the age of those files.
    """
    lines = []
    for number in CHAPTERS:
        folder = Path(out_dir) / f"chapter{number}"
        page = folder / "README.md"
        if not page.is_file():
            lines.append(f"chapter{number}: not built (no {page})")
            continue
        stage_files, figures = sorted(folder.glob("*.h5")), sorted(folder.glob("*.png"))
        oldest = min(p.stat().st_mtime for p in [page, *stage_files, *figures])
        span = page.stat().st_mtime - oldest
        lines.append(
            f"chapter{number}: {page} from {_count(stage_files, 'stage file')} and "
            f"{_count(figures, 'figure')}, {span:.0f} s from the oldest to the page"
        )
    return lines


def _count(items, noun: str) -> str:
    return f"{len(items)} {noun}{'' if len(items) == 1 else 's'}"
