"""Record a take on a real tablet: footprints live, every report kept.

Opens the Wacom Intuos/Intuos2 (``-d NODE``, or the only one connected), switches it to
Wacom mode and reads it natively: the window shows the pens and footprints live; TAKE.hid
receives every report as it arrives; the footprints and exports are written when the take
ends (Esc or Ctrl-C, --duration, SIGTERM or SIGHUP, an unplug).  With --web the take comes
from a page on a touch screen (docs/web.md).  A take that exists is never overwritten
(docs/outputs.md); --force, interrupts, a full disk and the exit statuses: docs/cli.md.
"""

from __future__ import annotations

import argparse
import json
import os
import stat
import sys
import threading
from typing import IO, Any, cast

from ..devices.hidraw_info import device_header_for
from ..errors import OutputError, ParameterError
from ..formats.guarded import GuardedWriter
from ..formats.hidrecord import CaptureWriter
from ..run.fileio import OutputPlan, output_error
from ..run.record import CaptureTee, mark_pauses, save_checked_take
from ..sources import FdSource, HidapiSource
from . import _evdevcli
from ._blender import add_blender_argument
from ._run import add_output_arguments, plan_take_outputs, run_take_command
from ._takeopts import add_take_arguments, config_from_args, warn_unknown_left_serial
from ._validate import option_name, refuse_given
from ._web import add_web_arguments

# The system call the capture is written with (tests swap in one that fills the disk).
capture_write = os.write


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``penwalk record``."""
    p.add_argument("-d", "--device", metavar="NODE",
                   help="the tablet's node: a hidraw node, or /dev/input/eventN for an evdev pen tablet, touch "
                        "screen or touchpad (default: the only Intuos connected, else the device `penwalk devices` "
                        "says record uses)")
    p.add_argument("--duration", type=float, metavar="S", help="stop after S seconds (default: Esc / Ctrl-C)")
    p.add_argument("--hidapi", action="store_true",
                   help="read through hidapi on a thread instead of the native reader on the hidraw node "
                        "(the default where there is no hidraw node)")
    p.add_argument("--fast-rate", action="store_true",
                   help="also send OpenTabletDriver's 04 00 init (UNVERIFIED: may trade dual track for rate)")
    _evdevcli.add_record_arguments(p)
    add_web_arguments(p)
    add_take_arguments(p)
    add_output_arguments(p)
    add_blender_argument(p)


def _is_hidraw(fd: int) -> bool:
    """A character device: the native reader may issue HIDIOCGFEATURE on it itself."""
    try:
        return stat.S_ISCHR(os.fstat(fd).st_mode)
    except OSError:
        return False


def device_service(tablet: Any) -> Any:
    """Upkeep on the wakes that need it (each wake in the pure build): answer GET_FEATURE 5, redo a lost mode switch."""

    def service(source: FdSource) -> None:
        reader = source.reader
        if reader.take_mode_lost():
            print("penwalk: the tablet fell back to boot-mouse mode; switching it back", file=sys.stderr)
            tablet.redo_mode_switch()
        if not source.reader.hidraw and hasattr(reader, "take_feature5_requests"):
            tablet.recover_tools(reader)

    return service


def _count_reports(path: str) -> int:
    """Whole ``E:`` lines in a capture file (what a full disk let it keep; a cut last line is not one)."""
    with open(path, "rb") as f:
        data = f.read()
    data = data[: data.rfind(b"\n") + 1]
    return data.count(b"\nE:") + data.startswith(b"E:")


# The options that choose a device or how it is read (argparse destination -> option): a --web take has none.
_DEVICE_OPTIONS = {"device": "-d", "device_name": "--device-name", "hidapi": "--hidapi", "fast_rate": "--fast-rate",
                   "grab": "--grab"}


def check_input_options(args: argparse.Namespace) -> None:
    """Refuse the options of one input given with another's: they would be left out without a word.

    Raises:
        ParameterError: a device option with ``--web`` (the page is the input), or ``--host`` or
            ``--port`` without it.
    """
    if args.web:
        refuse_given([option for dest, option in _DEVICE_OPTIONS.items() if getattr(args, dest) not in (None, False)],
                     "a device, not with --web (the page is the take's input)",
                     hint="leave them out with --web, or leave --web out to record from the device")
    else:
        refuse_given([option_name(dest) for dest in ("host", "port") if getattr(args, dest) is not None],
                     "--web, which is not given",
                     hint="add --web to record from a page on a touch screen (docs/web.md)")


def run(args: argparse.Namespace) -> int:
    """Record until the user stops, the duration ends or the tablet goes away."""
    from ..devices import wacom as device

    check_input_options(args)
    if args.web:  # the take comes from a page on a touch screen, not from a tablet
        from ._web import run_web

        return run_web(args)
    if _evdevcli.wants_evdev(args):  # an evdev pen tablet, touch screen or touchpad
        return _evdevcli.record(args)
    if args.duration is not None and not args.duration > 0:
        raise ParameterError(f"--duration must be positive seconds, not {args.duration}")
    config = config_from_args(args)
    plan = plan_take_outputs(config, args, inputs=[args.floorplan])  # before the tablet is even opened
    hid_path = config.path(".hid")
    assert hid_path is not None  # -o is required
    tablet = device.open_tablet(args.device, fast_rate=args.fast_rate)
    try:
        native_path = not args.hidapi and sys.platform.startswith("linux")
        fd = tablet.fileno() if native_path else None
        hidraw = fd is not None and _is_hidraw(fd)
        header = device_header_for(fd if hidraw else None, tablet.spec)
        live = LiveCapture(plan, hid_path)
        # GuardedWriter has what CaptureWriter uses of a stream it does not own: write, flush, name.
        writer = live.open_writer(lambda sink: CaptureWriter(cast("IO[bytes]", sink), header.descriptor, header.name,
                                                            header.bus, header.vendor_id, header.product_id,
                                                            header.phys))
        writer.comment("penwalk record " + json.dumps(tablet.describe(), sort_keys=True))
        source: Any
        if fd is not None:
            source = FdSource(fd, hidraw=hidraw, tee=CaptureTee(writer), service=device_service(tablet))
        else:
            source = HidapiSource(tablet, tee=CaptureTee(writer))
        print(f"penwalk: recording from {tablet.spec.model} on {tablet.node} into {live.describe()} "
              "(Esc or Ctrl-C to stop)", file=sys.stderr)
        session, status = live.run(source, tablet.spec, config, args, device=f"{tablet.spec.model} {tablet.node}")
    finally:
        tablet.close()
    warn_unknown_left_serial(args, session.take)
    return status or (1 if session.lost else 0)


class LiveCapture:
    """A live take's capture: it grows as the take goes, and a full disk stops it but not the take.

    Shared by every live input (``record`` on a tablet, on an evdev node): the file is one
    of the take's planned outputs, created exclusively at its own name (or staged beside
    an old take with ``--force``) and never staged, so a crash keeps it; writes go through
    a ``GuardedWriter``, so a full disk stops the capture (said at once) while the take
    goes on in memory; ``run`` runs the take, marks its pauses in the capture, stops it at
    ``--duration`` and says what a full disk kept.

    Args:
        plan: the take's output plan (``penwalk.run.fileio.OutputPlan``).
        path: the capture's name (``TAKE.hid``, ``TAKE.evemu``).
    """

    def __init__(self, plan: OutputPlan, path: Any) -> None:
        self.plan = plan
        self.path = path
        out_fd, self.file = plan.create_in_place(path)
        self.sink = GuardedWriter(out_fd, str(self.file), write=capture_write, on_error=self._disk_full)
        self.writer: Any = None

    def _disk_full(self, exc: OSError) -> None:
        print(f"penwalk: cannot write {self.file} ({exc.strerror}): the capture stops here; the take "
              "goes on in memory and its footprints are written when it ends", file=sys.stderr, flush=True)

    def open_writer(self, make: Any) -> Any:
        """``make(sink)``: the format's writer on the guarded file (the file is closed if it fails)."""
        try:
            self.writer = make(self.sink)
        except BaseException:
            self.sink.close()
            raise
        return self.writer

    def describe(self) -> str:
        """Where the capture goes, for the start message."""
        if self.file == self.path:
            return str(self.file)
        return f"{self.file} (replaces {self.path} and its take when it ends)"

    def run(self, source: Any, spec: Any, config: Any, args: argparse.Namespace, *, device: str,
            configure: Any = None) -> tuple[Any, int]:
        """Run the take from ``source``; ``(session, exit status)``.

        Raises:
            OutputError: a file could not be written; after a full disk, saying what was kept.
        """
        sessions: list[Any] = []
        timer = None
        if args.duration is not None:
            # Ends the take as a normal stop: the reader stops, the consumer drains and finishes.
            timer = threading.Timer(args.duration, source.request_stop)
            timer.daemon = True
            timer.start()

        def on_session(session: Any) -> None:
            sessions.append(session)
            # Space pauses/resumes: mark it in the capture so a replay reproduces the take.
            mark_pauses(session, self.writer)
            if configure is not None:
                configure(session)

        def end_capture(session: Any) -> None:
            if timer is not None:
                timer.cancel()
            self.writer.close()
            self.sink.close()

        try:
            session, status = run_take_command(source, spec, config, args, device=device, live=True, plan=self.plan,
                                               configure=on_session, on_take_end=end_capture)
        except OutputError as exc:
            if self.sink.error is None or not sessions:
                raise
            raise _disk_full_error(self.sink, self.path, sessions[0], config, str(exc), self.plan) from exc
        finally:
            if timer is not None:
                timer.cancel()
        if self.sink.error is not None:
            raise _disk_full_error(self.sink, self.path, session, config, None, self.plan)
        return session, status


def _disk_full_error(sink: GuardedWriter, hid_path: Any, session: Any, config: Any,
                     outputs_failed: str | None, plan: OutputPlan, *, holds: str | None = None) -> OutputError:
    """Say what a take that hit a full disk kept; write its footprints alone if the take's files failed.

    The footprints alone go through the take's plan (``OutputPlan.checkpoint``): never onto
    a name someone else took during the take.  ``holds``: what the capture kept (default:
    its whole reports, counted); a browser take's pointer log says its messages
    (``penwalk.cli._web``).
    """
    if holds is None:
        holds = f"holds only its first {_count_reports(sink.name)} reports"
    where = sink.name if str(sink.name) == str(hid_path) else f"{sink.name} (not renamed to {hid_path})"
    n = len(session.take.footprints)
    if outputs_failed is None:
        saved = f"the take's other files hold all {n} footprints"
    else:
        fp_path = config.footprints_path
        try:
            with plan.checkpoint() as alone:
                save_checked_take(session.take, fp_path)
            saved = f"{alone.written[0]} holds all {n} footprints (the exports did not fit: {outputs_failed})"
        except OutputError as again:
            saved = f"the footprints could not be written either ({again})"
    assert sink.error is not None  # both callers checked: the capture stopped on this error
    error = output_error(sink.error, sink.name)
    return OutputError(f"{error}: the capture {where} {holds}; {saved}",
                       hint=f"free space, then `penwalk replay {sink.name}` recovers the footprints it holds")
