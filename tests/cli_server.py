"""A fork server for the example scripts: ``ppftool`` commands without a new interpreter each.

``python tests/cli_server.py SOCKET`` imports ppftool's stages once and listens on the Unix
socket ``SOCKET``. Each connection (from :mod:`cli_client`) sends its argument list, working
folder and environment with its own stdin, stdout and stderr file descriptors; the server forks,
the child runs ``ppftool.cli.main`` on those descriptors, as the console script would (real pipes,
a closed pipe's SIGPIPE), and the client gets its exit status back. Shell pipelines of several
commands run concurrently, each in its own forked process.
"""

import json
import os
import signal
import socket
import sys


def _serve_one(connection: socket.socket) -> None:
    """In a forked child: run one command on the client's descriptors, report its status."""
    message, fds, _, _ = socket.recv_fds(connection, 1 << 20, 3)
    request = json.loads(message)
    signal.signal(signal.SIGCHLD, signal.SIG_DFL)  # this process waits for its command
    pid = os.fork()
    if pid == 0:  # the command's own process, so that a signal ends it alone
        for target, fd in enumerate(fds):
            os.dup2(fd, target)
            os.close(fd)
        connection.close()
        signal.signal(signal.SIGPIPE, signal.SIG_DFL)
        os.chdir(request["cwd"])
        os.environ.clear()
        os.environ.update(request["env"])
        sys.stdin = open(0, encoding="utf-8", closefd=False)  # noqa: SIM115
        sys.stdout = open(1, "w", encoding="utf-8", closefd=False)  # noqa: SIM115
        sys.stderr = open(2, "w", encoding="utf-8", closefd=False)  # noqa: SIM115
        from ppftool.cli import main

        status = 1
        try:
            main(request["argv"])
        except SystemExit as stop:
            status = stop.code if isinstance(stop.code, int) else (0 if stop.code is None else 1)
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
        os._exit(status)
    for fd in fds:
        os.close(fd)
    _, wait_status = os.waitpid(pid, 0)
    if os.WIFSIGNALED(wait_status):
        code = -os.WTERMSIG(wait_status)
    else:
        code = os.WEXITSTATUS(wait_status)
    connection.sendall(f"{code}\n".encode())


def serve(path: str) -> None:
    """Import the stages, listen on ``path`` and fork a child for each connection."""
    import ppftool.cli  # noqa: F401
    import ppftool.plotting.model  # noqa: F401  (matplotlib loaded once, before the forks)
    from ppftool import design, discretize, identify, measure, model, run  # noqa: F401

    signal.signal(signal.SIGCHLD, signal.SIG_IGN)  # children are reaped as they end
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    listener.bind(path)
    listener.listen(64)
    print("ready", flush=True)
    while True:
        connection, _ = listener.accept()
        if os.fork() == 0:
            listener.close()
            try:
                _serve_one(connection)
            finally:
                os._exit(0)
        connection.close()


if __name__ == "__main__":
    serve(sys.argv[1])
