"""``penwalk record --web``: the take comes from a page on a touch screen (``penwalk.web``).

Serves the page on ``--host`` (loopback by default) and ``--port``, prints the URL with
the take's token (and, on a LAN address, the addresses and a QR code to scan), and
records like a tablet take: TAKE.pointer.jsonl receives every message as it arrives;
TAKE.footprints.json and the exports are written when the take ends (Esc in the
window, Ctrl-C, --duration, or Finish on the page).
"""

from __future__ import annotations

import argparse
import dataclasses
import secrets
import sys
import threading
from typing import IO, Any

from ..errors import ParameterError
from ._run import run_take_command
from ._takeopts import config_from_args

# aiohttp and the page are imported by run_web, not here: `penwalk --help` needs neither.

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765
POINTER_LOG_SUFFIX = ".pointer.jsonl"


def add_web_arguments(p: argparse.ArgumentParser) -> None:
    """``--web``, ``--host``, ``--port`` of ``penwalk record``."""
    p.add_argument("--web", action="store_true",
                   help="record from a browser on a touch screen: serve the floor plan page (penwalk.web)")
    p.add_argument("--host", default=DEFAULT_HOST, metavar="ADDR",
                   help=f"with --web: address to serve on (default {DEFAULT_HOST}, this machine only; "
                        "0.0.0.0 for a phone or tablet on the same network)")
    p.add_argument("--port", type=int, default=DEFAULT_PORT, metavar="N",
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


def announce(url: str, lan_urls: list[str], out: IO[str]) -> None:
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
    """Record a take from the page; 0 on success."""
    from ..sources.web import WebSource, virtual_tablet
    from ..web.pointerlog import PointerLogWriter
    from ..web.server import WebServer, bind_socket, is_loopback

    if args.duration is not None and not args.duration > 0:
        raise ParameterError(f"--duration must be positive seconds, not {args.duration}")
    if not 0 <= args.port <= 65535:
        raise ParameterError(f"--port must be 0..65535, not {args.port}")
    feet = web_feet(args.feet)
    config = _with_feet(config_from_args(args), feet)
    log_path = config.path(POINTER_LOG_SUFFIX)
    assert log_path is not None  # -o is required
    if log_path.exists():
        raise ParameterError(f"{log_path} exists; a take is never overwritten",
                             hint="give another -o TAKE, or move the old take away")
    try:
        sock = bind_socket(args.host, args.port)
    except OSError as exc:
        raise ParameterError(f"--host {args.host} --port {args.port}: cannot serve there ({exc.strerror or exc})",
                             hint="pick another --port (0 = any free one) or an address of this machine") from None
    spec = virtual_tablet()
    server = WebServer(sock, token=secrets.token_urlsafe(18), floorplan=args.floorplan, page_config={
        "width_mm": spec.width_mm, "height_mm": spec.height_mm, "scale": config.scale,
        "leg_length_m": config.leg_length_m,
    })
    try:
        log_path.parent.mkdir(parents=True, exist_ok=True)
        log = PointerLogWriter(log_path, tablet=spec.to_json(), feet=feet)
    except BaseException:
        sock.close()
        raise
    session: Any = None
    try:
        source = WebSource(spec, server=server, log=log)
        timer = None
        if args.duration is not None:
            timer = threading.Timer(args.duration, source.request_stop)
            timer.daemon = True
            timer.start()
        lan_urls = [] if is_loopback(server.bound_host) else [server.url_for(a) for a in server.lan]
        announce(server.url, lan_urls, sys.stderr)
        print(f"penwalk: recording the page's pointers into {log_path} "
              "(Finish on the page, Esc or Ctrl-C to stop)", file=sys.stderr, flush=True)
        try:
            session = run_take_command(source, spec, config, args, device="web page", live=True,
                                       configure=source.bind_session)
        finally:
            if timer is not None:
                timer.cancel()
    finally:
        log.close()
        sock.close()
        print(f"  wrote {log_path}", file=sys.stderr)
    return 0 if session is not None else 1


def run_pointer_replay(args: argparse.Namespace) -> int:
    """``penwalk replay TAKE.pointer.jsonl``: the browser take again, through the same pipeline."""
    from ..sources import parse_speed
    from ..sources.web import PointerLogReplaySource
    from ._takeopts import display_available

    windowed = not args.no_window and display_available()
    speed = parse_speed(args.speed if args.speed is not None else ("realtime" if windowed else "max"))
    source = PointerLogReplaySource(args.capture, speed=speed)
    config = _with_feet(config_from_args(args), web_feet(args.feet))
    pace = "as fast as possible" if speed == 0 else ("at recorded speed" if speed == 1 else f"at {speed:g}x")
    print(f"penwalk: replaying the browser take {args.capture} {pace} (Ctrl-C stops and saves)",
          file=sys.stderr, flush=True)
    run_take_command(source, source.spec, config, args, device=f"replay of {args.capture}",
                     configure=source.bind_session)
    return 0
