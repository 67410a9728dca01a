"""The penwalk window (README "The window"): floor plan, live pens, footprints, gait timeline, status.

>>> from penwalk.view import Layout, StaticSession
>>> session = StaticSession()                       # a session fed by hand
>>> lay = Layout(800, 600, session.tablet.width_mm, session.tablet.height_mm)
>>> lay.area.width > lay.area.height                # the 9x12 area is landscape
True

One concern each: ``layout`` (mm <-> pixels), ``session`` (what the window reads),
``window`` (the stepping task, screenshots; configures pyglet via ``glsetup``), ``scene`` and
its layers (``marks``, ``timeline``, ``pens``, ``hud``, ``trail``), ``preview`` / ``preview_model``
(the 3D preview), pure helpers (``footshape``, ``gait``, ``status``, ``palette``, ``plan``) and
``tone``.  Importing ``penwalk.view`` does not import pyglet; docs/window.md.
"""

from __future__ import annotations

from .layout import Layout, Rect
from .session import PenState, PenView, Session, StaticSession

__all__ = ["Layout", "PenState", "PenView", "Rect", "Session", "StaticSession"]
