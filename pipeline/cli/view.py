"""The ``trunkstab view`` subcommand: a subject's MCAP log in rerun (docs/viewer.md); the
reading and logging are pipeline/viewer/.

``trunkstab view --subject sub-XX [--root DIR] | --mcap FILE`` with one sink:
``--save FILE.rrd`` (write a recording with its default blueprint), ``--spawn`` (start the native
viewer; needs a GPU) or ``--serve-web`` (serve the web viewer and a gRPC stream; prints the URL
and serves until Ctrl-C or ``--serve-seconds``). ``--task TASK`` keeps one task.

What is served stays on this machine: the gRPC stream (the recording's data, in this process)
and the web viewer (the ``rerun`` executable of the rerun-sdk wheel, started as a child process
for the page only) listen on ``--bind``, 127.0.0.1 by default. ``--bind ADDRESS`` (e.g. the
machine's LAN address or 0.0.0.0) shares both with the network on purpose, with a warning:
neither has authentication, so anyone who can reach the address can read the participant's
recordings while it runs. (rerun's own ``serve_web_viewer`` always listens on all interfaces,
hence the child; rerun 0.41's ``--bind`` applies to it.)

``--mcap`` also opens the MCAP of a recorded trial analysed frame by frame (``trunkstab frames
... --mcap FILE``, recognised by its ``/frames/summary`` channel): the model, muscles and loads
animated on a ``trial_time`` timeline with the L5-S1 moment and compression plotted
(:mod:`pipeline.viewer.frames`); ``--subject`` and ``--task`` do not apply to it either.

``--mcap`` also opens the MCAP of a whole-body-vibration run (``trunkstab wbv ... --out DIR``:
``DIR/wbv.mcap``, recognised by its ``/wbv/summary`` channel), shown on a ``sim_time`` timeline by
:mod:`pipeline.viewer.wbv`; ``--subject`` and ``--task`` do not apply to such a file (exit 2).

Exit codes: 0 done; 2 bad arguments, a missing or unreadable MCAP, a bad params file (one line
on stderr naming the argument or the file).
"""

from __future__ import annotations

import argparse
import ipaddress
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.parse
from pathlib import Path

from pipeline.cli.parser import run_subcommands
from pipeline.errors import UsageError

__all__ = ["add_parser", "main", "run_view", "subject_mcap"]

_SUBJECT_RE = re.compile(r"^sub-[A-Za-z0-9]+$")
_SPAWN_FLUSH_S = 30.0
_WEB_START_S = 30.0       # the web viewer process must be listening within this time
LOOPBACK = "127.0.0.1"


def _warn(notes: list[str]) -> None:
    for note in notes:
        print(f"trunkstab view: warning: {note}", file=sys.stderr)




def subject_mcap(root: str | Path, participant_id: str) -> Path:
    """``<root>/build/stability/sub-XX/sub-XX.mcap``."""
    from pipeline.paths import stage_dir

    return stage_dir("stability", participant_id, root) / f"{participant_id}.mcap"


def add_parser(subparsers, parser_class: type[argparse.ArgumentParser] | None = None
               ) -> argparse.ArgumentParser:
    """Register ``view`` on ``subparsers`` (from ``add_subparsers``); ``parser_class`` is the
    class its parser must have (e.g. the CLI's one-line-error parser)."""
    kwargs = {"help": "a subject's MCAP log in rerun: spine, muscles, loads, modes, EMG",
              "description": "Read a subject's MCAP (build/stability/sub-XX/sub-XX.mcap) and "
                             "log it to rerun with a default blueprint."}
    saved = subparsers._parser_class
    if parser_class is not None and parser_class is not saved:
        subparsers._parser_class = parser_class  # argparse offers no per-parser class option
    try:
        v = subparsers.add_parser("view", **kwargs)
    finally:
        subparsers._parser_class = saved
    source = v.add_mutually_exclusive_group(required=True)
    source.add_argument("--subject", metavar="sub-XX", help="participant id: reads "
                        "ROOT/build/stability/sub-XX/sub-XX.mcap")
    source.add_argument("--mcap", metavar="FILE", help="open this MCAP file directly")
    v.add_argument("--root", metavar="DIR", default=".", help="project or workspace root for "
                   "--subject (default: the current directory); its params.yaml is used if "
                   "present")
    v.add_argument("--task", metavar="TASK", help="only this task (e.g. shoulder10): its model "
                   "state and recordings")
    sink = v.add_mutually_exclusive_group(required=True)
    sink.add_argument("--save", metavar="FILE.rrd", help="write the recording to FILE.rrd "
                      "(open it with: rerun FILE.rrd)")
    sink.add_argument("--spawn", action="store_true", help="start the native rerun viewer "
                      "(needs a GPU)")
    sink.add_argument("--serve-web", action="store_true", help="serve the web viewer "
                      "(http://localhost:WEB_PORT) and the data over gRPC")
    v.add_argument("--web-port", type=int, default=9090, help="--serve-web: HTTP port "
                   "(default 9090)")
    v.add_argument("--grpc-port", type=int, default=9876, help="--serve-web: gRPC port "
                   "(default 9876)")
    v.add_argument("--serve-seconds", type=float, metavar="S", help="--serve-web: stop after S "
                   "seconds (default: serve until Ctrl-C)")
    v.add_argument("--bind", metavar="ADDRESS", default=LOOPBACK,
                   help="--serve-web: the IP address the web viewer and its data stream listen "
                   "on (default 127.0.0.1: this machine only). WARNING: another address (e.g. "
                   "0.0.0.0) shares the participant's recordings with everyone who can reach "
                   "it, without authentication, while it runs")
    v.add_argument("--params", metavar="FILE", help="YAML/JSON parameters over the defaults "
                   "(the anatomy used for the drawing; default: ROOT/params.yaml if present)")
    v.set_defaults(run=run_view)
    return v


def _status_reason(mcap: Path) -> str:
    status = mcap.with_name(f"{mcap.stem}_status.json")
    try:
        data = json.loads(status.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return "run dvc repro in ROOT, or give --mcap FILE"
    if data.get("status") == "excluded":
        return f"the stability stage excluded {data.get('participant_id')}: {data.get('reason')}"
    return "run dvc repro in ROOT, or give --mcap FILE"


def _resolve(args) -> tuple[Path, dict]:
    from pipeline.config import load_params

    root = Path(args.root)
    if args.subject is not None:
        if not _SUBJECT_RE.match(args.subject):
            raise UsageError(f"--subject: '{args.subject}' is not a participant id (sub-XX)")
        mcap = subject_mcap(root, args.subject)
        if not mcap.is_file():
            raise UsageError(f"{mcap}: no such file ({_status_reason(mcap)})")
    else:
        mcap = Path(args.mcap)
        if not mcap.is_file():
            raise UsageError(f"--mcap: {mcap}: no such file")
    params_file = args.params
    if params_file is None and args.subject is not None and (root / "params.yaml").is_file():
        params_file = root / "params.yaml"
    if params_file is not None and not Path(params_file).is_file():
        raise UsageError(f"--params: {params_file}: no such file")
    return mcap, load_params(params_file)


def _check_frames_arguments(args, mcap: Path) -> None:
    """A frames MCAP holds one trial; it draws what it logged (no anatomy parameters)."""
    if args.task is not None:
        raise UsageError(f"--task: {mcap} is a frames MCAP (trunkstab frames), which has no "
                         "tasks; drop --task")
    if args.params is not None:
        _warn([f"--params: not used for a frames MCAP ({mcap})"])


def _check_wbv_arguments(args, mcap: Path) -> None:
    """A WBV MCAP has no subject and no tasks; the anatomy parameters are not used."""
    if args.subject is not None:
        raise UsageError(f"--subject: {mcap} is a whole-body-vibration MCAP (trunkstab wbv), not "
                         f"a subject's; open it with --mcap {mcap}")
    if args.task is not None:
        raise UsageError(f"--task: {mcap} is a whole-body-vibration MCAP, which has no tasks; "
                         "drop --task")
    if args.params is not None:
        _warn([f"--params: not used for a whole-body-vibration MCAP ({mcap})"])


def _rerun_on_path() -> None:
    """The rerun-sdk wheel installs the ``rerun`` viewer beside the interpreter (the venv's
    bin/); --spawn looks it up on PATH, which need not hold an unactivated venv."""
    here = Path(sys.executable).parent
    if shutil.which("rerun") is None and (here / "rerun").is_file():
        os.environ["PATH"] = f"{here}{os.pathsep}{os.environ.get('PATH', '')}"


def run_view(args) -> int:
    from pipeline.config import ConfigError
    from pipeline.viewer import frames as vf
    from pipeline.viewer import wbv as vw
    from pipeline.viewer.blueprint import default_blueprint
    from pipeline.viewer.log import log_subject
    from pipeline.viewer.read import ViewerError, read_subject_log
    from pipeline.viewer.recording import open_recording, save_recording

    try:
        if args.save is not None and not args.save.endswith(".rrd"):
            raise UsageError(f"--save: {args.save} must end in .rrd (rerun opens files by "
                             "their extension)")
        for name in ("web_port", "grpc_port"):
            port = getattr(args, name)
            if not 0 < port < 65536:
                raise UsageError(f"--{name.replace('_', '-')}: {port} is not a port number")
        if args.serve_seconds is not None and not args.serve_seconds > 0:
            raise UsageError(f"--serve-seconds: {args.serve_seconds} must be > 0")
        try:
            bind = ipaddress.ip_address(args.bind)
        except ValueError:
            raise UsageError(f"--bind: '{args.bind}' is not an IP address (e.g. 127.0.0.1, "
                             "or this machine's network address to share on purpose)") from None
        mcap, params = _resolve(args)
        if args.mcap is not None and vf.is_frames_mcap(mcap):
            _check_frames_arguments(args, mcap)
            if args.save is not None:
                flog = vf.save_frames_recording(mcap, args.save)
                print(f"wrote {args.save}: {flog.label}; open it with: rerun {args.save}")
                return 0
            flog = vf.read_frames_log(mcap)
            label = flog.label
            rec, blueprint = vf.open_recording(flog), vf.default_blueprint(flog)

            def send() -> list[str]:
                return vf.log_frames(rec, flog)
        elif vw.is_wbv_mcap(mcap):
            _check_wbv_arguments(args, mcap)
            if args.save is not None:
                wlog = vw.save_wbv_recording(mcap, args.save)
                _warn(wlog.warnings)
                print(f"wrote {args.save}: {wlog.label}, {wlog.counts['/wbv/seat']} steps; "
                      f"open it with: rerun {args.save}")
                return 0
            wlog = vw.read_wbv_log(mcap)
            label = wlog.label
            rec, blueprint = vw.open_recording(wlog), vw.default_blueprint(wlog)

            def send() -> list[str]:
                return vw.log_wbv(rec, wlog)
        else:
            if args.save is not None:
                log = save_recording(mcap, args.save, task=args.task, params=params)
                _warn(log.notes)
                print(f"wrote {args.save}: {log.participant_id}, {len(log.tasks)} task(s) with "
                      f"a model state, {len(log.emg_channels)} EMG channels; open it with: "
                      f"rerun {args.save}")
                return 0
            log = read_subject_log(mcap, task=args.task)
            label = log.participant_id
            rec, blueprint = open_recording(log), default_blueprint(log)

            def send() -> list[str]:
                return log_subject(rec, log, params=params)
    except (UsageError, ViewerError, ConfigError) as exc:
        print(f"trunkstab view: error: {exc}", file=sys.stderr)
        return 2
    if args.spawn:
        if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY")
                                                     or os.environ.get("WAYLAND_DISPLAY")):
            print("trunkstab view: error: --spawn: no display (DISPLAY and WAYLAND_DISPLAY are "
                  "unset), the native viewer cannot open a window; use --save FILE.rrd or "
                  "--serve-web", file=sys.stderr)
            return 2
        _rerun_on_path()
        try:
            rec.spawn(default_blueprint=blueprint)
        except RuntimeError as exc:  # no viewer executable
            print(f"trunkstab view: error: --spawn: {str(exc).splitlines()[0]}", file=sys.stderr)
            return 2
        _warn(send())
        try:
            rec.flush(timeout_sec=_SPAWN_FLUSH_S)
        except Exception:  # rerun raises a plain error on a flush timeout
            print(f"trunkstab view: error: --spawn: the native viewer did not take the data "
                  f"within {_SPAWN_FLUSH_S:g} s (it needs a display and a GPU; use --save FILE.rrd "
                  "or --serve-web)", file=sys.stderr)
            return 2
        print(f"sent {label} to the native viewer")
        return 0
    return _serve_web(args, rec, blueprint, send, label, bind)


def _rerun_executable() -> Path | None:
    """The ``rerun`` binary of the rerun-sdk wheel (not its Python wrapper, which would leave
    the binary running when stopped)."""
    try:
        import rerun_cli
    except ImportError:
        return None
    path = Path(rerun_cli.__file__).parent / ("rerun.exe" if os.name == "nt" else "rerun")
    return path if path.is_file() else None


def _listening(host: str, port: int) -> bool:
    try:
        with socket.create_connection((host, port), timeout=0.5):
            return True
    except OSError:
        return False


def _die_with_parent() -> None:
    """In the web viewer's child (Linux): SIGTERM when this process dies, however it dies."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def _serve_web(args, rec, blueprint, send, label: str, bind) -> int:
    import rerun as rr

    shared = not bind.is_loopback
    host = LOOPBACK if bind.is_unspecified else str(bind)
    url_host = f"[{host}]" if bind.version == 6 and not bind.is_unspecified else host
    if shared:
        _warn([f"--bind {bind}: the web viewer and the recording's data are served to the "
               f"network at {bind} without authentication; anyone who can reach it can read "
               "them while this runs"])
    exe = _rerun_executable()
    if exe is None:
        print("trunkstab view: error: --serve-web: the rerun executable of the rerun-sdk wheel "
              "is missing (pip install rerun-sdk)", file=sys.stderr)
        return 2
    for name, port in (("--grpc-port", args.grpc_port), ("--web-port", args.web_port)):
        if _listening(host, port):
            print(f"trunkstab view: error: {name}: {host}:{port} is already in use",
                  file=sys.stderr)
            return 2
    sink = rr.GrpcServerSink(bind_ip=str(bind), port=args.grpc_port)
    rec.set_sinks(sink, default_blueprint=blueprint)
    uri = f"rerun+http://{url_host}:{args.grpc_port}/proxy"
    web = subprocess.Popen([str(exe), "--serve-web", "--bind", str(bind), "--web-viewer-port",
                            str(args.web_port), uri], stdin=subprocess.DEVNULL,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                           preexec_fn=_die_with_parent if sys.platform.startswith("linux")
                           else None)
    previous = signal.signal(signal.SIGTERM, _interrupt)  # stop as on Ctrl-C: clean up
    try:
        deadline = time.monotonic() + _WEB_START_S
        while not _listening(host, args.web_port):
            if web.poll() is not None or time.monotonic() > deadline:
                print(f"trunkstab view: error: --web-port: the web viewer did not start on "
                      f"{bind}:{args.web_port}", file=sys.stderr)
                return 2
            time.sleep(0.1)
        _warn(send())
        rec.flush()
        url = f"http://{url_host}:{args.web_port}/?url={urllib.parse.quote(uri, safe='')}"
        print(f"serving {label} on {bind}{' (shared with the network)' if shared else ''}: "
              f"open {url}", flush=True)
        try:
            if args.serve_seconds is not None:
                time.sleep(args.serve_seconds)
            else:
                while True:
                    time.sleep(3600)
        except KeyboardInterrupt:
            pass
    finally:
        signal.signal(signal.SIGTERM, previous)
        if web.poll() is None:
            web.terminate()         # the child this command started, by its pid
            try:
                web.wait(timeout=5)
            except subprocess.TimeoutExpired:
                web.kill()
                web.wait()
        rec.disconnect()
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m pipeline.cli.view view ...`` (the same subcommand without the CLI)."""
    return run_subcommands(add_parser, argv)


if __name__ == "__main__":
    raise SystemExit(main())
