"""``penwalk record --web``: the take comes from a page on a touch screen (``penwalk.web``).

Serves the page on ``--host`` (loopback by default) and ``--port``, prints the URL with
the take's token (and, on a LAN address, the addresses and a QR code to scan), and
records like a tablet take: TAKE.pointer.jsonl receives every message as it arrives;
TAKE.footprints.json and the exports are written when the take ends (Esc in the
window, Ctrl-C, --duration, or Finish on the page).  A full disk stops the log, not the
take, as on a tablet (``penwalk.cli.record``): said at once on stderr and on the page, the
log keeps its whole lines (the messages the take decoded first, so its replay gives the
footprints up to there), the take goes on in memory, its files are written when it ends,
and the run exits 2 saying what the log kept (docs/web.md).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import secrets
import sys
import threading
from typing import Any, TextIO

from ..errors import OutputError, ParameterError
from ..formats.guarded import GuardedWriter
from ._run import run_take_command
from ._takeopts import config_from_args

# aiohttp and the page are imported by run_web, not here: `penwalk --help` needs neither.

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765
POINTER_LOG_SUFFIX = ".pointer.jsonl"

# The system call the pointer log is written with (tests swap in one that fills the disk).
log_write = os.write


def add_web_arguments(p: argparse.ArgumentParser) -> None:
    """``--web``, ``--host``, ``--port`` of ``penwalk record``."""
    p.add_argument("--web", action="store_true",
                   help="record from a browser on a touch screen: serve the floor plan page (penwalk.web)")
    # None when not given (DEFAULT_HOST/PORT then): record refuses either typed without --web, the default too.
    p.add_argument("--host", metavar="ADDR",
                   help=f"with --web: address to serve on (default {DEFAULT_HOST}, this machine only; "
                        "0.0.0.0 for a phone or tablet on the same network)")
    p.add_argument("--port", type=int, metavar="N",
                   help=f"with --web: TCP port (default {DEFAULT_PORT}; 0 = any free port)")


def web_feet(feet: str) -> str:
    """The feet mode of a browser take: every touch is a tool of its own, so feet alternate.

    ``--feet auto`` (the default) is ``alternate`` here from the first footprint, so the
    page gets its footprints as they are made; ``--feet serial`` cannot tell feet by touches.

    Raises:
        ParameterError: ``--feet serial``.
    """
    if feet == "serial":
        raise ParameterError("--feet serial does not work in the browser: every touch is a new tool",
                             hint="leave --feet out (alternate: the feet take turns)")
    return "alternate"


def _with_feet(config: Any, feet: str) -> Any:
    return dataclasses.replace(config, params=dataclasses.replace(config.params, feet=feet))


def announce(url: str, lan_urls: list[str], out: TextIO) -> None:
    """The URL to open; on a LAN address also every address and a QR code of the URL (segno)."""
    print(f"penwalk: open {url} on the touch device", file=out)
    if not lan_urls:
        return
    import segno

    for other in lan_urls:
        print(f"penwalk:   on this network: {other}", file=out)
    print("penwalk: or scan this code with the phone or tablet's camera:", file=out)
    segno.make(url, error="m").terminal(out=out, compact=True)
    out.flush()


def run_web(args: argparse.Namespace) -> int:
    """Record a take from the page; 0 on success.

    The same take safety as a tablet's take (``penwalk.cli.record``): every output is
    checked before the server starts, the pointer log is created exclusively (or staged
    beside an old take with ``--force``) and grows as the take goes, and the take's other
    files are written all or none when it ends.
    """
    from ..formats.pointerlog import PointerLogWriter
    from ..sources.web import WebSource, virtual_tablet
    from ..web.server import WebServer, bind_socket, is_loopback
    from ._run import plan_take_outputs
    from .record import _disk_full_error

    host = DEFAULT_HOST if args.host is None else args.host
    port = DEFAULT_PORT if args.port is None else args.port
    if not 0 <= port <= 65535:
        raise ParameterError(f"--port must be 0..65535, not {port}")
    feet = web_feet(args.feet)
    config = _with_feet(config_from_args(args, capture_suffix=POINTER_LOG_SUFFIX), feet)
    plan = plan_take_outputs(config, args, inputs=[args.floorplan])  # before the server is even started
    log_path = config.path(POINTER_LOG_SUFFIX)
    assert log_path is not None  # -o is required
    try:
        sock = bind_socket(host, port)
    except OSError as exc:
        raise ParameterError(f"--host {host} --port {port}: cannot serve there ({exc.strerror or exc})",
                             hint="pick another --port (0 = any free one) or an address of this machine") from None
    spec = virtual_tablet()
    server = WebServer(sock, token=secrets.token_urlsafe(18), floorplan=args.floorplan, page_config={
        "width_mm": spec.width_mm, "height_mm": spec.height_mm, "scale": config.scale,
        "leg_length_m": config.leg_length_m,
    })
    try:
        # Not staged on purpose: the log grows as the take goes, so a crash keeps it.  Written
        # through a GuardedWriter: a full disk stops the log, not the take.
        out_fd, log_file = plan.create_in_place(log_path)
        sink = GuardedWriter(out_fd, str(log_file), write=log_write, on_error=lambda exc: _log_stopped(log_file, exc))
        log = PointerLogWriter(sink, tablet=spec.to_json(), feet=feet)
    except BaseException:
        sock.close()
        raise
    sessions: list[Any] = []

    def configure(session: Any) -> None:
        sessions.append(session)
        source.bind_session(session)

    try:
        source = WebSource(spec, server=server, log=log)
        timer = None
        if args.duration is not None:
            timer = threading.Timer(args.duration, source.request_stop)
            timer.daemon = True
            timer.start()
        lan_urls = [] if is_loopback(server.bound_host) else [server.url_for(a) for a in server.lan]
        announce(server.url, lan_urls, sys.stderr)
        print(f"penwalk: recording the page's pointers into {log_file} "
              "(Finish on the page, Esc or Ctrl-C to stop)", file=sys.stderr, flush=True)

        def end_log(session: Any) -> None:
            if timer is not None:
                timer.cancel()
            log.close()

        try:
            session, status = run_take_command(source, spec, config, args, device="web page", live=True, plan=plan,
                                               configure=configure, on_take_end=end_log)
        except OutputError as exc:
            if log.error is None or not sessions:
                raise
            raise _disk_full_error(sink, log_path, sessions[0], config, str(exc), plan, holds=_holds(log)) from exc
    finally:
        log.close()
        sock.close()
    if log.error is not None:
        raise _disk_full_error(sink, log_path, session, config, None, plan, holds=_holds(log))
    return status


def _log_stopped(path: Any, exc: OSError) -> None:
    print(f"penwalk: cannot write {path} ({exc.strerror}): the pointer log stops here; the take goes on in "
          "memory (the page says so) and its footprints are written when it ends", file=sys.stderr, flush=True)


def _holds(log: Any) -> str:
    """What a pointer log stopped by a full disk kept: whole lines, the messages the take decoded first."""
    return f"holds only its first {log.messages} messages"
