"""The window's 3D preview (key V): the figure walking the committed footprints, in perspective.

>>> from penwalk.view.preview import PREVIEW_HELP
>>> PREVIEW_HELP
'3D preview, one step behind  |  V: floor plan'

How the preview is drawn (one shader program, an offscreen texture shown as one sprite, the
matrices' conventions) and what it costs when off: docs/window.md, "Drawing the 3D preview".
"""

from __future__ import annotations

import ctypes
from typing import Any, Final

from . import glsetup

glsetup.configure()

import numpy as np  # noqa: E402
import pyglet  # noqa: E402 - pyglet's options must be set first (glsetup)
from pyglet import gl  # noqa: E402
from pyglet.graphics.shader import Shader, ShaderProgram  # noqa: E402
from pyglet.image.buffer import Renderbuffer  # noqa: E402
from pyglet.math import Mat4, Vec3  # noqa: E402

from . import palette  # noqa: E402
from .layout import Layout, Rect  # noqa: E402
from .preview_model import Camera, PreviewModel, floor_area, grid_lines  # noqa: E402
from .stamps import sole_triangles  # noqa: E402

PREVIEW_HELP: Final = "3D preview, one step behind  |  V: floor plan"
"""The line the preview shows in its corner."""
SKY: Final[palette.Color] = (196, 206, 220, 255)
"""Behind the floor."""
SOLE_TINT: Final = 0.5
"""Soles on the 3D floor: the foot's colour mixed half with the paper, so the legs stand out."""

_VERTEX_SOURCE: Final = """#version 150 core
in vec3 position;
in vec4 colors;
out vec4 vertex_colors;
uniform mat4 mvp;
void main() {
    gl_Position = mvp * vec4(position, 1.0);
    vertex_colors = colors;
}
"""
_FRAGMENT_SOURCE: Final = """#version 150 core
in vec4 vertex_colors;
out vec4 final_colors;
void main() {
    final_colors = vertex_colors;
}
"""
_PLAN_VERTEX_SOURCE: Final = """#version 150 core
in vec3 position;
in vec3 tex_coords;
out vec2 plan_coords;
uniform mat4 mvp;
void main() {
    gl_Position = mvp * vec4(position, 1.0);
    plan_coords = tex_coords.xy;
}
"""
_PLAN_FRAGMENT_SOURCE: Final = """#version 150 core
in vec2 plan_coords;
out vec4 final_colors;
uniform sampler2D floor_plan;
void main() {
    final_colors = texture(floor_plan, plan_coords);
}
"""


def view_projection(camera: Camera, aspect: float) -> Mat4:
    """The camera's projection times view matrix (pyglet ``Mat4``, column-major as GL wants)."""
    view = Mat4.look_at(Vec3(*camera.eye), Vec3(*camera.target), Vec3(*camera.up))
    projection = Mat4.perspective_projection(aspect, camera.near, camera.far, camera.fov_deg)
    return projection @ view


class _WorldGroup(pyglet.graphics.Group):
    """The preview's program with the frame's matrix; depth-tested or not."""

    def __init__(self, program: ShaderProgram, order: int, depth: bool, texture: Any = None) -> None:
        super().__init__(order=order)
        self.program, self.depth, self.texture = program, depth, texture
        self.mvp = Mat4()

    def set_state(self) -> None:
        if self.texture is not None:
            gl.glActiveTexture(gl.GL_TEXTURE0)
            gl.glBindTexture(self.texture.target, self.texture.id)
        self.program.use()
        self.program["mvp"] = self.mvp
        if self.depth:
            gl.glEnable(gl.GL_DEPTH_TEST)
            gl.glDepthFunc(gl.GL_LESS)

    def unset_state(self) -> None:
        if self.depth:
            gl.glDisable(gl.GL_DEPTH_TEST)
        self.program.stop()

    def __eq__(self, other: object) -> bool:
        return self is other

    def __hash__(self) -> int:
        return id(self)


def _rgba(colour: palette.Color, count: int) -> list[int]:
    return list(colour) * count


def _mix(a: palette.Color, b: palette.Color, k: float) -> palette.Color:
    return (*(round(p * (1 - k) + q * k) for p, q in zip(a[:3], b[:3], strict=True)), 255)  # type: ignore[return-value]


class PreviewLayer:
    """The 3D preview of a session's take, shown over the active area while ``active``.

    Args:
        window: the pyglet window (its framebuffer scale sizes the texture).
        batch: the window's batch (gets the sprite and the help line).
        group: where the sprite goes in that batch (above the pens, below the banner).
        text_group: the help line's group (above the sprite).
        layout: where the active area is.
        session: the session shown (its take and ``now`` are read at each ``render``).
        covers: groups of the window's batch that the preview hides while it is on (what
            lies under it in the active area: not drawing them spares the rasterizer).
        floorplan: the floor plan (a pyglet image) to lay on the floor, or None for the grid.

    Attributes:
        model: the geometry (``PreviewModel``).
        frame: the last frame rendered (None before, or without footprints).
    """

    def __init__(self, window: Any, batch: Any, group: Any, text_group: Any, layout: Layout, session: Any,
                 covers: tuple[Any, ...] = (), floorplan: Any = None) -> None:  # fmt: skip
        self.window, self.batch, self.group, self.text_group = window, batch, group, text_group
        self.session, self.covers, self.floorplan = session, covers, floorplan
        self.model = PreviewModel()
        self.active = False
        self.frame: Any = None
        self._program = ShaderProgram(Shader(_VERTEX_SOURCE, "vertex"), Shader(_FRAGMENT_SOURCE, "fragment"))
        self._world = pyglet.graphics.Batch()
        self._floor_group = _WorldGroup(self._program, 1, depth=False)
        self._figure_group = _WorldGroup(self._program, 2, depth=True)
        self._groups = [self._floor_group, self._figure_group]
        self._floor = self._build_floor()
        self._soles: list[Any] = []
        mesh = self.model.mesh
        n = len(mesh.positions)
        # Its attributes (position, colors) are named by the shader's inputs, unknown to a type checker.
        self._figure: Any = self._program.vertex_list_indexed(
            n, gl.GL_TRIANGLES, mesh.indices.tolist(), self._world, self._figure_group,
            position=("f", [0.0] * (3 * n)), colors=("Bn", [0] * (4 * n)))  # fmt: skip
        self._fbo: Any = None
        self._texture: Any = None
        self._depth: Any = None
        self._sprite: Any = None
        self._label: Any = None
        self._backdrop: Any = None
        self._backdrop_group = pyglet.graphics.Group(order=1, parent=group)  # after the sprite (its group: order 0)
        self.relayout(layout)

    # -- building ---------------------------------------------------------------------------

    def _build_floor(self) -> list[Any]:
        x0, y0, x1, y1 = floor_area(self.session.take)
        corners = [x0, y0, 0.0, x1, y0, 0.0, x1, y1, 0.0, x0, y1, 0.0]
        if self.floorplan is not None:  # stretched over the area as in the plan view (penwalk.view.floor)
            texture = self.floorplan.get_texture()
            program = ShaderProgram(Shader(_PLAN_VERTEX_SOURCE, "vertex"), Shader(_PLAN_FRAGMENT_SOURCE, "fragment"))
            group = _WorldGroup(program, 0, depth=False, texture=texture)
            self._groups.append(group)
            plan = program.vertex_list_indexed(4, gl.GL_TRIANGLES, [0, 1, 2, 0, 2, 3], self._world, group,
                                               position=("f", corners), tex_coords=("f", texture.tex_coords))
            return [plan]
        paper = self._program.vertex_list_indexed(
            4, gl.GL_TRIANGLES, [0, 1, 2, 0, 2, 3], self._world, self._floor_group,
            position=("f", corners), colors=("Bn", _rgba(palette.PAPER, 4)))  # fmt: skip
        lines = grid_lines((x0, y0, x1, y1))
        position, colours = [], []
        for ax, ay, bx, by in lines:
            position += [ax, ay, 0.0, bx, by, 0.0]
            axis = (ax == bx == 0.0) or (ay == by == 0.0)
            colours += _rgba(palette.GRID_MAJOR if axis else palette.GRID, 2)
        grid = self._program.vertex_list(2 * len(lines), gl.GL_LINES, self._world, self._floor_group,
                                         position=("f", position), colors=("Bn", colours))  # fmt: skip
        return [paper, grid]

    def _build_soles(self) -> None:
        for sole in self._soles:
            sole.delete()
        self._soles = []
        for sole in self.model.soles:
            outline = sole.outline
            colour = _mix(palette.foot_color(sole.foot), palette.PAPER, SOLE_TINT)
            self._soles.append(self._program.vertex_list_indexed(
                len(outline), gl.GL_TRIANGLES, list(sole_triangles(sole.foot)), self._world, self._floor_group,
                position=("f", [c for x, y in outline for c in (x, y, 0.0)]),
                colors=("Bn", _rgba(colour, len(outline)))))  # fmt: skip

    def relayout(self, layout: Layout) -> None:
        """Size the texture and the sprite to the active area."""
        for thing in (self._fbo, self._depth, self._sprite, self._label, self._backdrop):
            if thing is not None:
                thing.delete()
        a = layout.area
        self.rect = Rect(round(a.x), round(a.y), max(1, round(a.width)), max(1, round(a.height)))
        fb_w, _ = self.window.get_framebuffer_size()
        ratio = fb_w / self.window.width  # 2 on a HiDPI display, 1 headless
        w, h = max(1, round(self.rect.width * ratio)), max(1, round(self.rect.height * ratio))
        self._texture = pyglet.image.Texture.create(w, h, min_filter=gl.GL_LINEAR, mag_filter=gl.GL_LINEAR)
        self._depth = Renderbuffer(w, h, gl.GL_DEPTH_COMPONENT24)
        self._fbo = pyglet.image.Framebuffer()
        self._fbo.attach_texture(self._texture)
        self._fbo.attach_renderbuffer(self._depth, attachment=gl.GL_DEPTH_ATTACHMENT)
        self._sprite = pyglet.sprite.Sprite(self._texture, self.rect.x, self.rect.y, batch=self.batch,
                                            group=self.group, blend_src=gl.GL_ONE, blend_dest=gl.GL_ZERO)
        self._sprite.scale_x = self.rect.width / w
        self._sprite.scale_y = self.rect.height / h
        self._label = pyglet.text.Label(PREVIEW_HELP, x=self.rect.x + 8, y=self.rect.y + 8, font_size=10,
                                        color=palette.SCALE_BAR, batch=self.batch, group=self.text_group)
        # Paper behind the help line, so it reads over any floor plan.
        self._backdrop = pyglet.shapes.Rectangle(self.rect.x, self.rect.y, self._label.content_width + 16,
                                                 self._label.content_height + 12, color=palette.PAPER,
                                                 batch=self.batch, group=self._backdrop_group)  # fmt: skip
        self._show()

    def _show(self) -> None:
        self._sprite.visible = self.active
        self._label.visible = self.active
        self._backdrop.visible = self.active
        for group in self.covers:
            group.visible = not self.active

    # -- use --------------------------------------------------------------------------------

    def toggle(self) -> None:
        """V: the preview on or off."""
        self.active = not self.active
        self._show()

    def render(self) -> None:
        """Bring the texture up to date with the session's take at its ``now`` (nothing while the preview is off)."""
        if not self.active:
            return
        if self.model.refresh(self.session.take):
            self._build_soles()
        self.frame = self.model.frame(float(self.session.now))
        if self.frame is not None:
            self._figure.position[:] = self.frame.vertices.astype(np.float32).ravel().tolist()
            self._figure.colors[:] = self.frame.colours.ravel().tolist()
            camera = self.frame.camera
        else:  # no footprints yet: look at the middle of the floor
            camera = Camera((1.7, -2.6, 1.75), (0.0, 0.0, 0.55))
        mvp = view_projection(camera, self.rect.width / self.rect.height)
        for group in self._groups:
            group.mvp = mvp
        self._figure_group.visible = self.frame is not None
        framebuffer = gl.GLint()
        viewport = (gl.GLint * 4)()
        gl.glGetIntegerv(gl.GL_FRAMEBUFFER_BINDING, ctypes.byref(framebuffer))
        gl.glGetIntegerv(gl.GL_VIEWPORT, viewport)
        try:
            self._fbo.bind()
            gl.glViewport(0, 0, self._texture.width, self._texture.height)
            gl.glClearColor(*(c / 255 for c in SKY))
            gl.glClear(gl.GL_COLOR_BUFFER_BIT | gl.GL_DEPTH_BUFFER_BIT)
            self._world.draw()
        finally:
            gl.glBindFramebuffer(gl.GL_FRAMEBUFFER, framebuffer.value)
            gl.glViewport(*viewport)

    def delete(self) -> None:
        """Free the shapes, the texture and the framebuffer."""
        for thing in (*self._floor, *self._soles, self._figure, self._sprite, self._label, self._backdrop,
                      self._fbo, self._depth):  # fmt: skip
            if thing is not None:
                thing.delete()
        self._soles = []
        self._sprite = self._label = self._backdrop = self._fbo = self._depth = None
