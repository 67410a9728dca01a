"""The penwalk window: ``PenwalkWindow``, its asyncio stepping task, and headless screenshots.

>>> import os, tempfile
>>> from PIL import Image
>>> from penwalk.take.footprints import Footprint
>>> from penwalk.view.session import StaticSession
>>> from penwalk.view.window import render_screenshot
>>> session = StaticSession()
>>> _ = session.add_footprint(Footprint(0, "left", 0.0, 0.6, 140.0, 150.0, 0.0, serial=1))
>>> path = os.path.join(tempfile.mkdtemp(), "shot.png")
>>> render_screenshot(session, path, size=(640, 480))
>>> Image.open(path).size
(640, 480)

How the window steps on asyncio, its keys, and headless screenshots: docs/window.md,
"The window and its keys".
"""

from __future__ import annotations

import asyncio
import os
from collections.abc import Callable
from typing import Any, Final

from . import glsetup

glsetup.configure()

import pyglet  # noqa: E402 - pyglet's options must be set first (glsetup)
from pyglet import gl  # noqa: E402
from pyglet.window import key  # noqa: E402

from ..take.stride import StrideChecker  # noqa: E402
from . import palette  # noqa: E402
from .editing import EditControls  # noqa: E402
from .floor import load_floorplan  # noqa: E402
from .layout import MIN_VIEW_MM, Layout, View, fit_view  # noqa: E402
from .preview import PreviewLayer  # noqa: E402
from .scene import Scene  # noqa: E402
from .tone import SineTone, TonePlayer  # noqa: E402

DEFAULT_SIZE: Final = (1024, 768)
FPS: Final = 60.0
ZOOM_STEP: Final = 1.25
"""How much one wheel click zooms the board (in for up, out for down)."""


def session_stride(session: Any, stride: StrideChecker | None = None) -> StrideChecker | None:
    """``stride`` if given, else the session's ``stride`` attribute if it is a StrideChecker."""
    if stride is not None:
        return stride
    own = getattr(session, "stride", None)
    return own if isinstance(own, StrideChecker) else None


class PenwalkWindow:
    """A pyglet window showing a session.

    Args:
        session: what to show and whom to tell about keys (``penwalk.view.session.Session``).
        floorplan: path of a PNG/JPEG floor plan, a pyglet image, or None for the grid.
        width: window width in pixels.
        height: window height in pixels.
        headless: render offscreen through EGL (True), on a display (False), or decide
            from the environment (None, ``penwalk.view.glsetup.want_headless``).
        tone: plays on stride warnings; default a ``SineTone``.
        stride: restores red marks of a take that already has footprints; by default the
            session's own ``stride`` attribute when it has one (the engine's checker).
        visible: show the window on a display (ignored headless).

    Raises:
        ParameterError: the floor plan cannot be read.
        RuntimeError: ``headless`` contradicts how pyglet was already set up.
    """

    def __init__(self, session: Any, *, floorplan: Any = None, width: int = DEFAULT_SIZE[0],
                 height: int = DEFAULT_SIZE[1], headless: bool | None = None, tone: TonePlayer | None = None,
                 stride: StrideChecker | None = None, visible: bool = True) -> None:
        self.headless = glsetup.configure(headless)
        image = load_floorplan(floorplan) if isinstance(floorplan, (str, os.PathLike)) else floorplan
        self.session = session
        self.window = pyglet.window.Window(width, height, caption="penwalk", resizable=not self.headless,
                                           visible=visible and not self.headless, config=glsetup.gl_config())
        self.frames = 0
        self.closed = False
        self.view: View | None = None  # the part of the tablet the board shows (None: all of it)
        self.window.switch_to()
        self.scene = Scene(self.window, session, self.layout(), floorplan=image,
                           tone=SineTone() if tone is None else tone, stride=session_stride(session, stride))
        groups = self.scene.groups  # the preview covers the board, trail and pens; the banner stays over it
        between: Any = (groups["pens"].order + groups["banner"].order) / 2  # pyglet sorts by any number (stub: int)
        self.preview = PreviewLayer(self.window, self.scene.batch, pyglet.graphics.Group(order=between),
                                    groups["text"], self.layout(), session, floorplan=image,
                                    covers=(groups["board"], groups["trail"], groups["pens"]))  # fmt: skip
        # Footstep editing (docs/edits.md): over the board and the timeline, under the pens.
        self.edits = EditControls(self, self.scene.batch, pyglet.graphics.Group(order=groups["trail"].order))
        self.window.push_handlers(self)
        session.push_handlers(self.scene)

    def dispatch_event(self, event_type: str, *args: Any) -> Any:
        """Queue a window event (e.g. ``"on_key_press", key.SPACE, 0``); handled at the next ``step()``."""
        return self.window.dispatch_event(event_type, *args)

    # -- geometry ---------------------------------------------------------------------------

    def layout(self) -> Layout:
        """The layout for the window's current size and view."""
        t = self.session.tablet
        return Layout(self.window.width, self.window.height, t.width_mm, t.height_mm, view=self.view)

    def set_view(self, view: View | None) -> None:
        """Show this part of the tablet (None: all of it) and lay everything out again."""
        self.view = view
        self.scene.relayout(self.layout())
        self.preview.relayout(self.layout())

    def frame_take(self) -> None:
        """Frame the take: the view fits its footprints (the whole tablet when they fill it)."""
        t = self.session.tablet
        points = [(fp.x_mm, fp.y_mm) for fp in self.session.take.footprints]
        self.set_view(fit_view(points, t.width_mm, t.height_mm))

    def _current_view(self) -> View:
        if self.view is not None:
            return self.view
        t = self.session.tablet
        return (0.0, 0.0, t.width_mm, t.height_mm)

    def on_mouse_scroll(self, x: int, y: int, scroll_x: float, scroll_y: float) -> bool:
        """The wheel zooms about the pointer: the tablet point under it stays under it."""
        lay = self.layout()
        if not lay.area.contains(x, y) or not scroll_y:
            return False
        t = self.session.tablet
        px, py = lay.to_tablet(x, y)
        vx, vy, vw, vh = self._current_view()
        f = ZOOM_STEP ** -scroll_y  # up zooms in
        f = max(MIN_VIEW_MM / min(vw, vh), min(f, max(t.width_mm / vw, t.height_mm / vh)))
        if vw * f >= t.width_mm and vh * f >= t.height_mm:
            self.set_view(None)  # zoomed all the way out: the whole tablet
            return True
        # The pointer's tablet point keeps its window pixel: the view's edges scale about it.
        self.set_view((px - (px - vx) * f, py - (py - vy) * f, vw * f, vh * f))
        return True

    def on_mouse_press(self, x: int, y: int, button: int, modifiers: int) -> bool:
        """A left press selects a footprint (its sole, its turning handle, its timeline bar) or inserts one."""
        return button == pyglet.window.mouse.LEFT and not self.preview.active and self.edits.press(x, y)

    def on_mouse_release(self, x: int, y: int, button: int, modifiers: int) -> bool:
        """The end of a drag: a footprint moved, turned or retimed becomes one footstep edit."""
        return button == pyglet.window.mouse.LEFT and self.edits.release()

    def on_mouse_drag(self, x: int, y: int, dx: int, dy: int, buttons: int, modifiers: int) -> bool:
        """Dragging a selected footprint (or its handle, its bar) edits it; elsewhere it pans the view."""
        if self.edits.drag(x, y):
            return True
        if self.view is None:
            return False  # the whole tablet is in view: nothing to pan
        k = self.layout().px_per_mm
        vx, vy, vw, vh = self.view
        self.set_view((vx - dx / k, vy + dy / k, vw, vh))
        return True

    # -- pyglet window events (pushed onto self.window) -------------------------------------

    def on_resize(self, width: int, height: int) -> None:
        """Lay everything out again (pyglet's own handler still sets the viewport)."""
        if width > 0 and height > 0 and not self.closed:
            self.scene.relayout(self.layout())
            self.preview.relayout(self.layout())

    def on_key_press(self, symbol: int, modifiers: int) -> bool:
        """The keys of README "The window"; returns True (handled) so pyglet's Esc-closes default stays out."""
        s = self.session
        accel = modifiers & (key.MOD_ACCEL | key.MOD_CTRL)
        if not self.preview.active and self.edits.key(symbol, modifiers):
            return True  # footstep editing (docs/edits.md), on the board the preview would hide
        if symbol == key.SPACE:
            s.toggle_recording()
        elif symbol == key.F and not accel:
            s.toggle_full_frame()
        elif symbol == key.S and accel:
            s.save()
        elif symbol == key.S:
            s.swap_feet()
            # Redraw everything (and the timeline) in the new feet's colours at once: the
            # footprints' own on_footprint_changed events take EVENTS_PER_FRAME a frame.
            self.scene.relayout(self.layout())
        elif symbol == key.BACKSPACE:
            s.undo()
        elif symbol == key.V and not accel:
            self.preview.toggle()
        elif symbol == key.Z and not accel:
            if self.view is None:
                self.frame_take()  # fit the footprints so far
            else:
                self.set_view(None)  # back to the whole tablet
        elif symbol == key.ESCAPE:
            self._quit()
        else:
            return False
        return True

    def take_ended(self) -> None:
        """The take is over and the window stays open (``--keep-window``): say so; Esc closes it."""
        self.scene.notify("The take is over: fix its footsteps (docs/edits.md); Esc saves and closes")

    def on_close(self) -> bool:
        """The window's close button: quit the session too."""
        self._quit()
        return True

    def _quit(self) -> None:
        if not self.window.has_exit:
            self.session.request_quit()
        self.window.has_exit = True

    # -- frames -----------------------------------------------------------------------------

    @property
    def has_exit(self) -> bool:
        """Esc or the close button was used (the stepping task then closes the window)."""
        return self.closed or bool(self.window.has_exit)

    def draw(self, complete: bool = False) -> None:
        """Draw one frame into the current framebuffer (the scene reads the session first).

        Args:
            complete: apply every pending footprint event first, not just a frame's share.
        """
        self.scene.hint = self.edits.hint
        self.scene.update(complete)
        self.edits.update()
        self.preview.render()  # into its own texture, before the frame shows it
        c = palette.BACKGROUND
        gl.glClearColor(c[0] / 255, c[1] / 255, c[2] / 255, 1.0)
        self.window.clear()
        self.scene.draw()

    def step(self) -> None:
        """One frame: handle window events, draw, flip, tick the clock."""
        if self.closed:
            return
        self.window.switch_to()
        self.window.dispatch_events()
        if self.has_exit:
            return
        self.draw()
        self.window.flip()
        pyglet.clock.tick()
        self.frames += 1

    def snapshot(self) -> Any:
        """The current frame rendered offscreen, as ``pyglet.image.ImageData`` (RGBA, bottom row first)."""
        self.window.switch_to()
        w, h = self.window.get_framebuffer_size()
        texture = pyglet.image.Texture.create(w, h)
        fbo = pyglet.image.Framebuffer()
        try:  # the framebuffer is freed even when drawing raises
            fbo.attach_texture(texture)
            self.scene.apply_events(None)  # the whole take, however fast it arrived
            self.scene.marks.flush()  # brings its own texture up to date outside our framebuffer
            fbo.bind()
            try:
                gl.glViewport(0, 0, w, h)
                self.draw(complete=True)
            finally:
                fbo.unbind()
            return texture.get_image_data()
        finally:
            fbo.delete()

    def save_screenshot(self, path: str | os.PathLike[str]) -> None:
        """Render the current frame offscreen and write it as a PNG."""
        from ..run.fileio import atomic_open

        image = self.snapshot()
        with atomic_open(path, "wb") as f:
            image.save(os.fspath(path), file=f)

    def close(self) -> None:
        """Unsubscribe from the session, free the scene and close the window (idempotent)."""
        if self.closed:
            return
        self.closed = True
        try:
            self.session.remove_handlers(self.scene)
        finally:
            self.window.switch_to()
            self.preview.delete()
            self.edits.delete()
            self.scene.delete()
            self.window.close()


async def run_window(window: PenwalkWindow, stop_event: asyncio.Event, *, fps: float = FPS,
                     before_close: Callable[[PenwalkWindow], None] | None = None) -> int:
    """Step ``window`` at ``fps`` until ``stop_event`` is set or the user quits; then close it.

    Frames are paced by deadline (a late frame does not push the next ones later),
    and the task always yields to the loop between frames, so the engine's tasks run.

    Args:
        window: the window to step.
        stop_event: set by the engine when the take is over.
        fps: frames per second (display rate).
        before_close: called with the window once the loop ends, before it closes --
            e.g. ``lambda w: w.save_screenshot(path)`` for the final frame of a live run.
            When the engine stopped the loop, one more frame is drawn first, so the
            final state is on screen.

    Returns:
        The number of frames drawn.
    """
    loop = asyncio.get_running_loop()
    period = 1.0 / fps
    deadline = loop.time()
    try:
        while not stop_event.is_set() and not window.has_exit:
            window.step()
            deadline += period
            delay = deadline - loop.time()
            if delay < 0:  # fell behind (a slow frame): start a fresh schedule
                deadline, delay = loop.time(), 0.0
            await asyncio.sleep(delay)
        if before_close is not None:
            if not window.has_exit:
                window.step()
            before_close(window)
    finally:
        window.close()
    return window.frames


SCREENSHOT_VIEWS: Final = ("board", "3d")
"""What ``--screenshot`` shows: the board (the take framed), or the 3D preview (V) of its last moment."""


def render_screenshot(session: Any, path: str | os.PathLike[str], floorplan: Any = None,
                      size: tuple[int, int] = DEFAULT_SIZE, *, stride: StrideChecker | None = None,
                      view: str = "board") -> None:
    """Render a session's final frame to a PNG, offscreen (``--screenshot``), headless or not.

    Args:
        session: the session (after its replay), e.g. a ``StaticSession`` of a saved take.
        path: the PNG to write (atomically).
        floorplan: as for ``PenwalkWindow``.
        size: image size in pixels (width, height).
        stride: a ``StrideChecker`` to restore red marks and the banner of the take; by
            default the session's own ``stride`` (see ``session_stride``).
        view: ``"board"`` (the take framed) or ``"3d"`` (the 3D preview, as V shows it).

    Raises:
        ValueError: an unknown ``view``.
    """
    if view not in SCREENSHOT_VIEWS:
        raise ValueError(f"screenshot view must be one of {', '.join(SCREENSHOT_VIEWS)}, not {view!r}")
    from .tone import CountingTone

    window = PenwalkWindow(session, floorplan=floorplan, width=size[0], height=size[1], tone=CountingTone(),
                           stride=stride, visible=False)
    try:
        window.scene.apply_events(None)
        window.frame_take()  # the take at a glance: its footprints fill the board
        if view == "3d":
            window.preview.toggle()
        window.step()
        window.save_screenshot(path)
    finally:
        window.close()
