"""Benchmark of the command line's start-up (issue 16): every command, and the six-stage pipe.

Per command, on a small case (the ``make smoke`` beam: 12 modes, a 120 s measurement):

- ``ppftool COMMAND --help`` in a subprocess (and ``ppftool --version``, ``ppftool --help``),
  against the interpreter's own start-up (``python -c pass``); target 0.35 s;
- the command's whole wall time in a subprocess against the same argument list run through
  ``ppftool.cli.main`` in this process once it is warm (imports and compiled kernels loaded):
  their difference is the command's start-up, target 0.35 s.

Then the README's six-stage thesis pipe (model | measure | identify | design, three targets |
discretize | run) through real pipes, against the same six stages run in this process on files;
target 4 s. Every side is the best of the same number of runs (``timing.REPEATS``).
"""

import shlex
import sys

from stages import folder, in_process
from timing import (
    REPEATS,
    TIMEOUT_S,
    at_most,
    best_command,
    best_of,
    ppftool_command,
    row,
    skipped,
)

STARTUP_TARGET_S = 0.35
PIPE_TARGET_S = 4.0
PIPE_TIMEOUT_S = max(TIMEOUT_S, 300.0)  # a guard against a hang, not a target

#: (command, its small case's arguments), in the order that makes each one's input
SMALL_CASES = (
    ("model", ["model", "--modes", "12", "-o", "beam.h5"]),
    (
        "measure",
        [
            "measure",
            "beam.h5",
            "--duration",
            "120",
            "--nperseg",
            "32768",
            "--quiet",
            "-o",
            "frf.h5",
        ],
    ),
    ("identify", ["identify", "frf.h5", "-o", "id.h5"]),
    ("design", ["design", "id.h5", "--target", "33", "-o", "d.h5"]),
    ("discretize", ["discretize", "d.h5", "--fs", "2500", "-o", "z.h5"]),
    ("run", ["run", "z.h5", "--disturbance", "sine:33.2:0.3", "--duration", "4", "-o", "r.h5"]),
    ("show", ["show", "r.h5"]),
    ("plot", ["plot", "beam.h5", "-o", "beam.png"]),
    ("export", ["export", "frf.h5", "--what", "frf", "-o", "frf.csv"]),
    ("import", ["import", "frf", "frf.csv", "-o", "imported.h5"]),
)

#: the README's first pipeline with three targets: (stage arguments), stdin to stdout
THESIS_PIPE = (
    ["model"],
    ["measure"],
    ["identify"],
    ["design", "--target", "33", "--target", "75", "--target", "133"],
    ["discretize", "--fs", "2500"],
    ["run", "--disturbance", "sine:33.2:0.3"],
)


def _help_rows(ppftool) -> list[dict]:
    python = best_command(REPEATS, [sys.executable, "-c", "pass"])
    rows = []
    for options in (["--version"], ["--help"], *([c, "--help"] for c, _ in SMALL_CASES)):
        case = "ppftool " + " ".join(options)
        done = best_command(REPEATS, [*ppftool, *options])
        if not done.ok:
            rows.append(skipped("start-up", case, done.why()))
            continue
        target, met = at_most(done.wall_s, STARTUP_TARGET_S)
        rows.append(
            row(
                "start-up",
                case,
                done.wall_s,
                "python -c pass",
                python.wall_s,
                target=target,
                met=met,
            )
        )
    return rows


def _command_rows(ppftool) -> list[dict]:
    """Each small case in a subprocess beside the same case in this process (warm)."""
    rows = []
    work = folder() / "startup"
    work.mkdir(exist_ok=True)
    for command, args in SMALL_CASES:
        case = " ".join(args[1:])[:44]
        try:
            in_process(args, cwd=work)  # makes the next case's input; loads what it imports
            inside, _ = best_of(REPEATS, lambda a=args: in_process(a, cwd=work))
        except RuntimeError as error:
            rows.append(skipped(command, case, str(error)[:70]))
            continue
        done = best_command(REPEATS, [*ppftool, *args], cwd=work)
        if not done.ok:
            rows.append(skipped(command, case, done.why()))
            continue
        startup = done.wall_s - inside
        target, met = at_most(startup, STARTUP_TARGET_S)
        rows.append(
            row(
                command,
                case,
                done.wall_s,
                "in-process, warm",
                inside,
                target=f"start-up {startup:.2f} s {target}",
                met=met,
                startup_s=startup,
            )
        )
    return rows


def _pipe_row(ppftool) -> dict:
    work = folder() / "pipe"
    work.mkdir(exist_ok=True)
    program = " ".join(shlex.quote(p) for p in ppftool)
    line = " | ".join(f"{program} {shlex.join(stage)}" for stage in THESIS_PIPE) + " -o run.h5"
    names = ["beam.h5", "frf.h5", "id.h5", "d.h5", "z.h5", "run.h5"]

    def six_stages():
        total = 0.0
        for k, stage in enumerate(THESIS_PIPE):
            source = [names[k - 1]] if k else []
            total += in_process([stage[0], *source, *stage[1:], "-o", names[k]], cwd=work)
        return total

    case = "six-stage thesis pipe (README, 3 targets)"
    try:
        six_stages()  # loads what the stages import, as the commands rows do
        inside = min(six_stages() for _ in range(REPEATS))
    except RuntimeError as error:
        return skipped("pipe", case, str(error)[:70])
    done = best_command(REPEATS, line, cwd=work, timeout=PIPE_TIMEOUT_S)
    if not (done.ok or done.timed_out):
        return skipped("pipe", case, done.why())
    target, met = at_most(done.wall_s, PIPE_TARGET_S)
    baseline = "the six stages in-process"
    return row(
        "pipe",
        case,
        done.wall_s,
        baseline,
        inside,
        target=target,
        met=met,
        timeout_s=PIPE_TIMEOUT_S,
    )


def run() -> list[dict]:
    ppftool = ppftool_command()
    return [*_help_rows(ppftool), *_command_rows(ppftool), _pipe_row(ppftool)]


if __name__ == "__main__":
    from run_all import print_table

    print_table(run())
