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
# What ``on_footprint_changed(fp, change, before=None)`` says happened: the one event every consumer
# of a take hears for any change to its footprints after they were committed (the window, the page,
# its live link, the take's files), whoever made it (the segmenter, the take's editor).
FootprintChange = Literal["edited", "removed", "inserted"]
FOOTPRINT_CHANGES: Final = ("edited", "removed", "inserted")


def index_change(fp: Any, change: str, before: int | None = None) -> tuple[int | None, int | None]:
    """How a change moved the take's footprints: ``(out, into)``, the rule every index-keyed copy follows.

    The footprint left the take's list at index ``out`` (None: it is new) and entered it at
    ``into`` (None: it left); the footprints after ``out`` moved down by one, then those from
    ``into`` on up by one.  ``before`` is the index an edited footprint had before the edit
    (None: where it is; a retime may move it in the take's time order).

    >>> from types import SimpleNamespace as Fp
    >>> index_change(Fp(index=3), "edited"), index_change(Fp(index=1), "edited", 4)
    ((3, 3), (4, 1))
    >>> index_change(Fp(index=2), "removed"), index_change(Fp(index=0), "inserted")
    ((2, None), (None, 0))
    """
    out = None if change == "inserted" else (fp.index if before is None else before)
    return out, None if change == "removed" else fp.index


class EventDispatcher:
    """A minimal event dispatcher: handlers are registered per event name."""

    event_types: ClassVar[tuple[str, ...]] = ()

    def __init__(self) -> None:
        # Tuples, replaced whole on each change: a dispatch iterates the handlers it found
        # without copying them (a handler may push or remove handlers meanwhile), and an
        # event nobody handles costs one dict lookup (a replay dispatches several per footprint).
        self._handlers: dict[str, tuple[Callable[..., Any], ...]] = {}
        # The first handler exception since the last ``raise_deferred`` (None: nothing to raise).
        self.deferred_error: BaseException | None = None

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
                if self.deferred_error is None:
                    self.deferred_error = exc

    def raise_deferred(self) -> None:
        """Raise the first handler exception since the last call, as HandlerError.

        Raises:
            HandlerError: chained to the handler's exception.
        """
        exc, self.deferred_error = self.deferred_error, None
        if exc is not None:
            raise HandlerError(f"an event handler raised {type(exc).__name__}: {exc}") from exc
