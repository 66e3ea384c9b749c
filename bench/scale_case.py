"""One case of ``bench_scale.py``, in a process of its own so that a slow case can be killed.

``python bench/scale_case.py FOLDER WARM_ARGS TIMED_ARGS`` (argument lists as JSON) runs
``ppftool WARM_ARGS`` (the same command on a small beam: loads what the command imports and its
compiled kernels), then ``ppftool TIMED_ARGS``, both through ``ppftool.cli.main`` in this process
in ``FOLDER``, and prints the second one's wall time in seconds.
"""

import json
import sys

from stages import in_process


def main(argv: list[str]) -> int:
    folder, warm, timed = argv[0], json.loads(argv[1]), json.loads(argv[2])
    in_process(warm, cwd=folder)
    print(in_process(timed, cwd=folder))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
