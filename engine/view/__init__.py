"""The penwalk window (README "The window"): floor plan, live pens, footprints, gait timeline, status.

>>> from penwalk.view import Layout, StaticSession
>>> session = StaticSession()                       # a session fed by hand
>>> lay = Layout(800, 600, session.tablet.width_mm, session.tablet.height_mm)
>>> lay.area.width > lay.area.height                # the 9x12 area is landscape
True

Modules, one concern each:

* ``layout`` -- tablet mm <-> window pixels (pure);
* ``session`` -- the ``Session`` protocol the engine implements, and ``StaticSession``;
* ``window`` -- ``PenwalkWindow``, ``run_window`` (the asyncio stepping task) and
  ``render_screenshot``; importing it configures pyglet (``penwalk.view.glsetup``);
* ``scene`` and its layers ``marks`` (the board: ``floor`` and footprints, cached in
  a texture; shapes from ``stamps``), ``timeline``, ``pens``, ``hud`` -- what is drawn,
  in one ``pyglet.graphics.Batch``;
* ``preview`` -- the 3D preview (key V), drawing what ``preview_model`` (pure) computes
  with the synthesis and the rig of the exports;
* ``footshape``, ``gait``, ``status``, ``palette``, ``plan`` -- pure helpers;
* ``tone`` -- the stride warning's beep;
* ``glsetup`` -- pyglet's headless and audio options, set before pyglet's GL loads.

Importing ``penwalk.view`` itself does not import pyglet.
"""

from __future__ import annotations

from .layout import Layout, Rect
from .session import PenState, PenView, Session, StaticSession

__all__ = ["Layout", "PenState", "PenView", "Rect", "Session", "StaticSession"]
