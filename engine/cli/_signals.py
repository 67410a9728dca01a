"""What SIGINT, SIGTERM and SIGHUP do to a verb: end a take gracefully, or abort a job cleanly.

* During a take (``record``, ``replay``, ``demo``) the first of them ends the take like
  Esc: the source stops, what it published is consumed, every file is written
  (``take_stop_signals``); a second one interrupts at once (the files are still
  written).  While the take's own files (footprints, capture) are written, signals wait
  (``signals_deferred``); one during its exports drops the exports not yet finished and
  the take is saved without them (``signals_raise``; exit 128 + its number, Ctrl-C too).
* Anywhere else SIGTERM and SIGHUP raise ``Interrupted`` (a ``KeyboardInterrupt``, as
  Ctrl-C does) so staged outputs are removed and nothing half-written is kept
  (``signals_interrupt``).

Exit status (the shell's convention): 128 + the signal's number
(130 SIGINT, 143 SIGTERM, 129 SIGHUP), except Ctrl-C ending a take, the documented way
to stop a take, which exits 0.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

# The signals that end a take; SIGHUP where there is one (not on Windows).
_HANGUP: tuple[signal.Signals, ...] = (signal.SIGHUP,) if hasattr(signal, "SIGHUP") else ()
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, *_HANGUP)


class Interrupted(KeyboardInterrupt):
    """A verb was interrupted by a signal; ``signum`` says which."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def exit_status(signum: int) -> int:
    """The shell's status for a process ended by ``signum``: 128 + its number."""
    return 128 + int(signum)


@dataclass
class SignalLog:
    """The signals received inside one of the context managers, in order."""

    received: list[int] = field(default_factory=list)

    @property
    def first(self) -> int | None:
        """The first signal received, or None."""
        return self.received[0] if self.received else None


def _on_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


@contextlib.contextmanager
def _handlers(handler: Callable[[int, object], None], signums: tuple[int, ...] = STOP_SIGNALS) -> Iterator[None]:
    if not _on_main_thread():  # signal handlers live on the main thread only (tests may run verbs elsewhere)
        yield
        return
    old = {s: signal.signal(s, handler) for s in signums}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


@contextlib.contextmanager
def take_stop_signals(stop: Callable[[int], None]) -> Iterator[SignalLog]:
    """The first stop signal calls ``stop(signum)`` (on a thread of its own); a second raises ``Interrupted``.

    ``stop`` runs off the signal handler because it may wait for the engine's loop
    or join the source's thread, which a handler interrupting that code must not do.
    """
    log = SignalLog()

    def handler(signum: int, frame: object) -> None:
        log.received.append(signum)
        if len(log.received) == 1:
            threading.Thread(target=stop, args=(signum,), name="penwalk-stop", daemon=True).start()
        else:
            raise Interrupted(signum)

    with _handlers(handler):
        yield log


@contextlib.contextmanager
def signals_deferred(log: SignalLog | None = None) -> Iterator[SignalLog]:
    """Note stop signals instead of acting on them (while a take's files are written)."""
    log = log or SignalLog()

    def handler(signum: int, frame: object) -> None:
        log.received.append(signum)

    with _handlers(handler):
        yield log


@contextlib.contextmanager
def signals_raise(log: SignalLog) -> Iterator[SignalLog]:
    """Every stop signal is noted in ``log`` and raises ``Interrupted`` (a take's exports: dropped at once)."""

    def handler(signum: int, frame: object) -> None:
        log.received.append(signum)
        raise Interrupted(signum)

    with _handlers(handler):
        yield log


@contextlib.contextmanager
def signals_interrupt() -> Iterator[None]:
    """SIGTERM and SIGHUP raise ``Interrupted`` like Ctrl-C raises ``KeyboardInterrupt``."""

    def handler(signum: int, frame: object) -> None:
        raise Interrupted(signum)

    with _handlers(handler, (signal.SIGTERM, *_HANGUP)):
        yield
