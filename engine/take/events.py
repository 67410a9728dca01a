"""Events in pyglet's shape (``on_*`` handlers), without importing pyglet.

>>> from penwalk.take.events import EventDispatcher
>>> class Engine(EventDispatcher):
...     event_types = ("on_footprint",)
>>> engine = Engine()
>>> seen = []
>>> engine.push_handlers(on_footprint=seen.append)
>>> engine.dispatch_event("on_footprint", "fp0")
>>> seen
['fp0']

The events, their arguments and what a raising handler does: docs/architecture.md,
"The engine's events".
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, ClassVar, Final, Literal

from ..errors import HandlerError

ENGINE_EVENTS = (
    "on_pen_enter",
    "on_pen_leave",
    "on_foot_down",
    "on_foot_up",
    "on_footprint",
    "on_footprint_changed",
    "on_stride_warning",
    "on_disconnect",
)


FOOTPRINT_CHANGED: Final = "on_footprint_changed"
# What ``on_footprint_changed`` says happened: the one event every consumer of a take hears for
# any change to a footprint it was already told of (the window, the page and its live link, the
# take's files), whoever made it (the segmenter, the take's session).
FootprintChange = Literal["edited", "removed"]
FOOTPRINT_CHANGES: Final = ("edited", "removed")


class EventDispatcher:
    """A minimal event dispatcher: handlers are registered per event name."""

    event_types: ClassVar[tuple[str, ...]] = ()

    def __init__(self) -> None:
        # Tuples, replaced whole on each change: a dispatch iterates the handlers it found
        # without copying them (a handler may push or remove handlers meanwhile), and an
        # event nobody handles costs one dict lookup (a replay dispatches several per footprint).
        self._handlers: dict[str, tuple[Callable[..., Any], ...]] = {}
        self._deferred_error: BaseException | None = None

    def push_handlers(self, *objects: object, **handlers: Callable[..., Any]) -> None:
        """Register handlers: objects' ``on_*`` methods and/or keyword callables."""
        for obj in objects:
            for name in self.event_types:
                method = getattr(obj, name, None)
                if method is not None:
                    self._add(name, method)
        for name, fn in handlers.items():
            self._add(name, fn)

    def remove_handlers(self, *objects: object, **handlers: Callable[..., Any]) -> None:
        """Unregister what ``push_handlers`` registered."""
        for obj in objects:
            for name in self.event_types:
                method = getattr(obj, name, None)
                if method is not None:
                    self._remove(name, method)
        for name, fn in handlers.items():
            self._remove(name, fn)

    def _remove(self, name: str, fn: Callable[..., Any]) -> None:
        """Unregister the first registration of ``fn`` for ``name`` (none: nothing)."""
        registered = self._handlers.get(name, ())
        if fn in registered:
            at = registered.index(fn)
            self._handlers[name] = registered[:at] + registered[at + 1 :]

    def _add(self, name: str, fn: Callable[..., Any]) -> None:
        if name not in self.event_types:
            raise ValueError(f"{type(self).__name__} has no event {name!r} (known: {', '.join(self.event_types)})")
        self._handlers[name] = (*self._handlers.get(name, ()), fn)

    def dispatch_event(self, name: str, *args: Any) -> None:
        """Call every handler of ``name``; the first exception is kept for later."""
        for fn in self._handlers.get(name, ()):
            try:
                fn(*args)
            except Exception as exc:  # noqa: BLE001 - deferred, re-raised by raise_deferred
                if self._deferred_error is None:
                    self._deferred_error = exc

    def raise_deferred(self) -> None:
        """Raise the first handler exception since the last call, as HandlerError.

        Raises:
            HandlerError: chained to the handler's exception.
        """
        exc, self._deferred_error = self._deferred_error, None
        if exc is not None:
            raise HandlerError(f"an event handler raised {type(exc).__name__}: {exc}") from exc
