"""Stage launcher: ``python stages/run.py STAGE [ARGS...]`` (what every dvc.yaml cmd calls).

A DVC stage is a fresh process, and importing numpy, scipy, pandas, pyarrow and the pipeline
costs about 1 s, far more than one subject's work. The launcher therefore hands the stage to a
warm *fork server*: a background process that has imported every stage module once and forks
a child per request. The child gets the caller's working directory, environment, argv and its
stdin/stdout/stderr (passed over a Unix socket), runs the stage's ``main`` and exits; the
launcher exits with the child's code. The launcher itself imports only the standard library.

- The server is keyed by the interpreter and by the size and modification time of every file
  of ``pipeline/`` and ``stages/``: after an edit a new server starts, an old one is never used
  (it exits after ``IDLE_S`` seconds without work).
- If the launcher dies (``dvc repro`` killed), the server kills the child at once; stages
  write every output atomically, so nothing half-written remains either way.
- ``TRUNKSTAB_NO_SERVER=1`` (or any failure to reach a server) runs the stage in this process,
  the plain way; the outputs are the same (a test compares them).
"""

from __future__ import annotations

import hashlib
import importlib
import json
import os
import select
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
STAGES = ("synth", "scale", "ingest", "solve", "stability", "lift", "cohort", "validate",
          "uncertainty", "report")
IDLE_S = 120.0
START_TIMEOUT_S = 30.0


def _code_key() -> str:
    h = hashlib.sha1(sys.executable.encode())
    h.update(str(ROOT).encode())
    for base in ("pipeline", "stages"):
        for dirpath, dirnames, filenames in os.walk(ROOT / base):
            dirnames[:] = sorted(d for d in dirnames if d != "__pycache__")
            for name in sorted(filenames):
                if name.endswith((".py", ".yaml", ".osim", ".json")):
                    st = os.stat(os.path.join(dirpath, name))
                    h.update(f"{dirpath}/{name}:{st.st_size}:{st.st_mtime_ns}".encode())
    return h.hexdigest()[:16]


def _socket_path(key: str) -> Path:
    base = Path(tempfile.gettempdir()) / f"trunkstab-{os.getuid()}"
    base.mkdir(mode=0o700, exist_ok=True)
    return base / f"stages-{key}.sock"


def run_in_process(argv: list[str]) -> int:
    """Import the stage module and run its ``main`` here."""
    if not argv or argv[0] not in STAGES:
        print(f"stages/run.py: error: expected a stage ({', '.join(STAGES)}), got "
              f"{argv[:1]}", file=sys.stderr)
        return 2
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    module = importlib.import_module(f"stages.{argv[0]}")
    return int(module.main(argv[1:]) or 0)


# ------------------------------------------------------------------------------ client


def _connect(path: Path) -> socket.socket | None:
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        s.connect(str(path))
        return s
    except OSError:
        s.close()
        return None


def _start_server(path: Path) -> None:
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    subprocess.Popen([sys.executable, str(Path(__file__).resolve()), "--serve", str(path)],
                     stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                     stderr=subprocess.DEVNULL, start_new_session=True, cwd=str(ROOT), env=env)


def _server_socket(path: Path) -> socket.socket | None:
    s = _connect(path)
    if s is not None:
        return s
    _start_server(path)
    deadline = time.monotonic() + START_TIMEOUT_S
    while time.monotonic() < deadline:
        time.sleep(0.02)
        s = _connect(path)
        if s is not None:
            return s
    return None


def client(argv: list[str]) -> int:
    if os.environ.get("TRUNKSTAB_NO_SERVER") == "1" or not hasattr(socket, "send_fds"):
        return run_in_process(argv)
    sock = _server_socket(_socket_path(_code_key()))
    if sock is None:
        return run_in_process(argv)
    request = json.dumps({"argv": argv, "cwd": os.getcwd(), "env": dict(os.environ)}).encode()
    try:
        socket.send_fds(sock, [len(request).to_bytes(8, "big") + request],
                        [sys.stdin.fileno(), sys.stdout.fileno(), sys.stderr.fileno()])
        reply = b""
        while not reply.endswith(b"\n"):
            chunk = sock.recv(4096)
            if not chunk:
                break
            reply += chunk
    except OSError:
        reply = b""
    finally:
        sock.close()
    if not reply:
        print("stages/run.py: error: the stage server went away; the stage did not finish",
              file=sys.stderr)
        return 70
    return int(json.loads(reply)["exit"])


# ------------------------------------------------------------------------------ server


def _child(request: dict, fds: list[int]) -> None:
    try:
        for target, fd in zip((0, 1, 2), fds, strict=True):
            os.dup2(fd, target)
        for fd in fds:
            os.close(fd)
        sys.stdin = open(0, closefd=False)  # noqa: SIM115 - rebound to the caller's streams
        sys.stdout = open(1, "w", closefd=False)  # noqa: SIM115
        sys.stderr = open(2, "w", closefd=False)  # noqa: SIM115
        os.chdir(request["cwd"])
        os.environ.clear()
        os.environ.update(request["env"])
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        sys.argv = ["stages/run.py", *request["argv"]]
        code = run_in_process(request["argv"])
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
    except BaseException:
        import traceback

        traceback.print_exc()
        code = 1
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    finally:
        os._exit(code)


def _serve_one(conn: socket.socket) -> None:
    head, fds, _, _ = socket.recv_fds(conn, 1 << 20, 3)
    size = int.from_bytes(head[:8], "big")
    data = head[8:]
    while len(data) < size:
        more = conn.recv(size - len(data))
        if not more:
            return
        data += more
    request = json.loads(data)
    pid = os.fork()
    if pid == 0:
        conn.close()
        _child(request, fds)
    for fd in fds:
        os.close(fd)
    pidfd = os.pidfd_open(pid)
    try:
        while True:
            ready, _, _ = select.select([conn, pidfd], [], [])
            if pidfd in ready:
                _, status = os.waitpid(pid, 0)
                code = os.waitstatus_to_exitcode(status)
                conn.sendall(json.dumps({"exit": code if code >= 0 else 128 - code}).encode()
                             + b"\n")
                return
            if conn in ready and not conn.recv(1, socket.MSG_PEEK):
                # the launcher is gone (dvc repro killed): stop the stage now
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
                return
    finally:
        os.close(pidfd)


def serve(path: Path) -> None:
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    for name in STAGES:  # the whole point: import once
        importlib.import_module(f"stages.{name}")
    path.unlink(missing_ok=True)
    server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    server.bind(str(tmp))
    os.chmod(tmp, 0o600)
    server.listen(8)
    os.replace(tmp, path)  # clients only ever see a listening socket
    inode = os.stat(path).st_ino
    server.settimeout(IDLE_S)
    try:
        while True:
            try:
                conn, _ = server.accept()
            except TimeoutError:
                break
            with conn:
                try:
                    _serve_one(conn)
                except OSError:
                    pass
    finally:
        server.close()
        try:
            if os.stat(path).st_ino == inode:  # not a newer server's socket
                path.unlink()
        except OSError:
            pass


def main() -> int:
    if len(sys.argv) == 3 and sys.argv[1] == "--serve":
        serve(Path(sys.argv[2]))
        return 0
    return client(sys.argv[1:])


if __name__ == "__main__":
    raise SystemExit(main())
