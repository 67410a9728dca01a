"""Which thread the engine runs on, and running a control there when another thread asks.

>>> import asyncio, threading
>>> from penwalk.run.engine_loop import EngineLoop
>>> engine = EngineLoop()
>>> async def main():
...     engine.bind(asyncio.get_running_loop())
...     answer = []
...     other = threading.Thread(target=lambda: answer.append(engine.call(threading.get_ident)))
...     other.start()
...     await asyncio.to_thread(other.join)   # the engine loop keeps running while the other waits
...     return answer[0] == threading.get_ident()
>>> asyncio.run(main())              # the call ran on the engine's thread
True

With a window the engine has a thread and loop of its own (``penwalk.view.beside``); ``call``
runs a key's control there and waits, so only the engine's thread touches the take.
"""

from __future__ import annotations

import asyncio
import sys
import threading
from collections.abc import Callable, Coroutine
from typing import Any, Final, TypeVar

_T = TypeVar("_T")

CONTROL_TIMEOUT_S: Final = 5.0  # a key's control waits at most this long for the engine's loop


class EngineLoop:
    """The engine's loop and thread, once bound; ``call`` marshals onto it."""

    def __init__(self) -> None:
        self.loop: asyncio.AbstractEventLoop | None = None
        self.thread: int | None = None
        # Whether the engine runs on a thread of its own (beside a window).  A plain attribute,
        # not a property: the live consumer asks it on every batch (one call less per report).
        self.bound = False

    def bind(self, loop: asyncio.AbstractEventLoop) -> None:
        """The engine runs on ``loop`` in the calling thread; other threads are the window's."""
        self.loop = loop
        self.thread = threading.get_ident()
        self.bound = True

    def foreign_thread(self) -> bool:
        """Whether the caller is another thread than the engine's (bound only)."""
        return self.thread is not None and threading.get_ident() != self.thread

    def call(self, fn: Callable[..., Any], *args: Any) -> Any:
        """``fn(*args)`` on the engine's loop (waiting for it) when called from another thread."""
        loop = self.loop
        if not self.foreign_thread() or loop is None or loop.is_closed() or not loop.is_running():
            return fn(*args)

        async def run() -> Any:
            return fn(*args)

        try:
            return asyncio.run_coroutine_threadsafe(run(), loop).result(timeout=CONTROL_TIMEOUT_S)
        except RuntimeError:  # the loop closed meanwhile: the take is over, run it here
            return fn(*args)


def available_loops() -> tuple[str, ...]:
    """The event loops a take may run on here: ``"asyncio"`` always, ``"uvloop"`` when it is installed."""
    try:
        import uvloop  # noqa: F401 - optional (an asyncio loop on libuv)
    except ImportError:
        return ("asyncio",)
    return ("asyncio", "uvloop")


def new_engine_loop(kind: str = "asyncio") -> asyncio.AbstractEventLoop:
    """A new event loop for the engine's thread: one that watches the consumer's wake (``add_reader``).

    ``kind`` is one of ``available_loops()``.  Windows' default asyncio loop (Proactor) has
    no ``add_reader``; its selector loop has, for sockets (``sources.base.make_wake`` gives a
    socket pair there).  Elsewhere asyncio's default loop.
    """
    if kind == "uvloop":
        import uvloop

        return uvloop.new_event_loop()
    if kind != "asyncio":
        raise ValueError(f"unknown event loop {kind!r}; choose one of {', '.join(available_loops())}")
    if sys.platform == "win32":
        return asyncio.SelectorEventLoop()
    return asyncio.new_event_loop()


def run_engine(main: Coroutine[Any, Any, _T], kind: str = "asyncio") -> _T:
    """``asyncio.run(main)`` on ``new_engine_loop(kind)``: how the CLI, replays and the window's engine thread run."""
    with asyncio.Runner(loop_factory=lambda: new_engine_loop(kind)) as runner:
        return runner.run(main)
