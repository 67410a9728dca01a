"""The engine on a thread of its own beside the window: rendering never slows the engine.

>>> from penwalk.simulate.intuos import simulate_walk
>>> from penwalk.run.pipeline import TakeConfig, TakeSession
>>> from penwalk.sources import MemoryReplaySource
>>> from penwalk.view.beside import run_take_beside_window
>>> from penwalk.view.window import PenwalkWindow
>>> walk = simulate_walk(path="straight", steps=2, seed=1)
>>> session = TakeSession(walk.spec, TakeConfig())
>>> done = run_take_beside_window(MemoryReplaySource(walk.events, speed="max"), walk.spec, TakeConfig(),
...                               session=session, make_window=lambda s: PenwalkWindow(s, headless=True))
>>> len(done.take.footprints)
2

The window's stage, not the engine's: ``penwalk.run.pipeline`` never imports this module (nor
pyglet), so a headless take runs where no display library is installed.
"""

from __future__ import annotations

import asyncio
import contextlib
import threading
from collections.abc import Callable, Coroutine
from typing import Any, TypeVar

from ..run.engine_loop import run_engine as run_on_engine_loop
from ..run.pipeline import TakeConfig, TakeSession, run_take
from ..tablets import TabletSpec

T = TypeVar("T")


def run_beside_window(engine: Callable[[Callable[[TakeSession], None]], Coroutine[Any, Any, T]],
                      make_window: Callable[[TakeSession], Any], *, fps: float = 60.0,
                      before_close: Callable[[Any], None] | None = None, hold: bool = False) -> T:
    """Run the engine on a thread of its own (its own asyncio loop) and the window on this one.

    Rendering never slows the engine (README "How it works").  On one loop every frame (a few
    milliseconds of drawing, more under software GL) holds up the reports that arrive
    meanwhile; here the consumer and segmenter run on the engine thread while this
    (main) thread draws: GL calls release the GIL (``penwalk record`` also lowers the
    switch interval for the take, ``penwalk.cli._tuning``: process-wide, so not here).
    The window reads the latest state (pens, footprint events queued by its handlers,
    the status snapshot); its keys' controls run on the engine's loop.

    Args:
        engine: ``engine(announce)`` is the engine's coroutine; it calls
            ``announce(session)`` once its session exists (the window is then created).
        make_window: builds the window for the session (on this thread).
        fps: the window's frame rate.
        before_close: passed to ``run_window`` (e.g. a final screenshot).
        hold: when the take ends, the window stays open (``PenwalkWindow.take_ended``: its
            footsteps can still be fixed, docs/edits.md) until the user closes it (Esc).

    Returns:
        What the engine's coroutine returned.  Its exception, if any, is raised here;
        Ctrl-C here ends the take (its files are saved) and is raised after it.
    """
    from .window import run_window

    announced = threading.Event()
    ended = threading.Event()
    holder: dict[str, Any] = {}
    ui: dict[str, Any] = {}

    def announce(session: TakeSession) -> None:
        session.bind_engine_loop(asyncio.get_running_loop())
        holder["session"] = session
        announced.set()

    def stop_window() -> None:
        ended.set()
        loop = ui.get("loop")
        if loop is not None:
            with contextlib.suppress(RuntimeError):  # the window's loop already closed
                loop.call_soon_threadsafe(end_of_take)

    def end_of_take() -> None:  # on the window's loop
        window = ui.get("window")
        if hold and window is not None and not window.has_exit:
            window.take_ended()
        else:
            ui["stop"].set()

    def run_engine() -> None:
        try:
            holder["result"] = run_on_engine_loop(engine(announce))
        except BaseException as exc:  # noqa: BLE001 - re-raised on the calling thread
            holder["error"] = exc
        finally:
            announced.set()
            stop_window()

    thread = threading.Thread(target=run_engine, name="penwalk-engine", daemon=True)
    thread.start()
    announced.wait()
    session: TakeSession | None = holder.get("session")

    async def run_ui(session: TakeSession) -> None:
        ui["stop"] = asyncio.Event()
        ui["loop"] = asyncio.get_running_loop()
        window = ui["window"] = make_window(session)
        if ended.is_set():  # the engine was done before this loop existed
            end_of_take()
        await run_window(window, ui["stop"], fps=fps, before_close=before_close)
        if not ended.is_set():  # the user closed the window: end the take as well
            session.request_quit()

    try:
        if session is not None:
            asyncio.run(run_ui(session))
    except KeyboardInterrupt:
        if session is not None:
            session.request_quit()
        thread.join()
        raise
    finally:
        thread.join()
    if "error" in holder:
        raise holder["error"]
    return holder["result"]


def run_take_beside_window(source: Any, spec: TabletSpec, config: TakeConfig, *, session: TakeSession,
                           make_window: Callable[[TakeSession], Any], save: bool = True,
                           **kwargs: Any) -> TakeSession:
    """``run_take`` on an engine thread with the window on this thread (``run_beside_window``).

    ``save`` as for ``run_take`` (the CLI writes the take's files itself, with its exports).
    """

    async def engine(announce: Callable[[TakeSession], None]) -> TakeSession:
        announce(session)
        return await run_take(source, spec, config, session=session, save=save)

    return run_beside_window(engine, make_window, **kwargs)


