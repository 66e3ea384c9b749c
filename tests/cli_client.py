"""``python tests/cli_client.py SOCKET ARGS...``: run ``ppftool ARGS`` in :mod:`cli_server`.

Sends the arguments, the working folder, the environment and this process's stdin, stdout and
stderr to the server, and exits with the command's status (or by its signal).
"""

import json
import os
import signal
import socket
import sys


def main() -> None:
    """Forward this command line to the server and end as the command ended."""
    path, argv = sys.argv[1], sys.argv[2:]
    request = json.dumps({"argv": argv, "cwd": os.getcwd(), "env": dict(os.environ)})
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as connection:
        connection.connect(path)
        socket.send_fds(connection, [request.encode()], [0, 1, 2])
        reply = b""
        while not reply.endswith(b"\n"):
            chunk = connection.recv(64)
            if not chunk:
                sys.exit("cli_client: the server closed the connection")
            reply += chunk
    code = int(reply)
    if code < 0:
        signal.signal(-code, signal.SIG_DFL)
        os.kill(os.getpid(), -code)
    sys.exit(code)


if __name__ == "__main__":
    main()
