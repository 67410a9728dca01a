"""The exporters as data: every output format ``penwalk export`` and a take's default outputs know.

>>> from penwalk.export.registry import EXPORTERS, default_exports
>>> [e.kind for e in EXPORTERS]
['gltf', 'keyframes', 'bvh', 'maxscript', 'stp', 'plot']
>>> default_exports()
(('.glb', 'gltf'), ('.keyframes.json', 'keyframes'), ('.ms', 'maxscript'))
>>> default_exports(stp=True)[-1], default_exports(bvh=True)[2], default_exports(full_frame=True)[0]
(('.stp', 'stp'), ('.bvh', 'bvh'), ('.fullframe.glb', 'gltf'))

Each ``Exporter`` names its option, help, suffix (``default`` or ``ON_REQUEST``), full-frame name,
fps needs, up-front check and writer; a new format is one module and one entry here
(docs/architecture.md, "Where to change what").
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

from ..errors import ParameterError
from ..motion.keyframes import Animation, KeyframeParams

FULLFRAME_GLB: Final = ".fullframe.glb"
FULLFRAME_KEYFRAMES: Final = ".fullframe.keyframes.json"


@dataclass
class ExportContext:
    """What an exporter may use: the take, its keys (made once, on first use) and the options.

    Attributes:
        take: the take (``penwalk.take.footprints.Take``).
        anim: returns the synthesised keys (``Animation``), made on the first call.
        params: the synthesis parameters (``params.fps`` is the take's frame rate).
        units: 3ds Max system unit of the Character Studio exports.
        gltf_bin: a ``.gltf`` gets a side-car ``.bin``.
        sampled: the keys are one per frame (full-frame mode: LINEAR samplers).
        rig: the glTF also holds the skinned figure.
        source: provenance written into the keyframes JSON.
        max_fps: Character Studio's whole frame rate (set for exporters that need it).
        indent: the keyframes JSON's indent (None: compact).
    """

    take: Any
    anim: Callable[[], Animation]
    params: KeyframeParams
    units: str
    gltf_bin: bool = False
    sampled: bool = False
    rig: bool = True
    source: dict[str, Any] = field(default_factory=dict)
    max_fps: int | None = None
    indent: int | None = None


@dataclass(frozen=True)
class Exporter:
    """One output format (module docstring)."""

    kind: str
    label: str
    metavar: str
    help: str
    suffix: str
    default: bool
    write: Callable[[ExportContext, str], list[Path]]
    fullframe_suffix: str | None = None
    uses_keys: bool = True
    needs_max_fps: bool = False
    check: Callable[[ExportContext, str], None] | None = None


def _check_gltf(ctx: ExportContext, path: str) -> None:
    suffix = Path(path).suffix.lower()
    if suffix not in (".gltf", ".glb"):
        raise ParameterError(f"--gltf {path!r}: the file name must end in .gltf or .glb")
    if ctx.gltf_bin and suffix != ".gltf":
        raise ParameterError("--gltf-bin needs --gltf F.gltf (a .glb holds its buffer itself)")


def _write_gltf(ctx: ExportContext, path: str) -> list[Path]:
    from .gltf import write_gltf

    # The figure has the legs the pelvis was synthesised for (--leg-length, --hip-width).
    legs = ctx.params.legs if ctx.rig else None
    try:
        return write_gltf(ctx.anim(), path, separate_buffer=ctx.gltf_bin, sampled=ctx.sampled, rig=legs)
    except ValueError as exc:
        raise ParameterError(f"--gltf {path}: {exc}") from exc


def _write_keyframes(ctx: ExportContext, path: str) -> list[Path]:
    from .keyframes_json import write_keyframes

    write_keyframes(ctx.anim(), path, source=ctx.source, indent=ctx.indent)
    return [Path(path)]


def _write_bvh(ctx: ExportContext, path: str) -> list[Path]:
    from .bvh import frame_timeline, shortened_text, write_bvh

    try:
        line = frame_timeline(ctx.anim())  # one frame per --fps, idle spans shortened
        write_bvh(ctx.anim(), path, line=line)  # the humanoid of the take's legs
    except ValueError as exc:
        raise ParameterError(f"--bvh {path}: {exc}") from exc
    if line.shortened:  # BVH has no comments: the file cannot say it (docs/character.md)
        print(shortened_text(path, line), file=sys.stderr)
    return [Path(path)]


def _write_maxscript(ctx: ExportContext, path: str) -> list[Path]:
    from .maxscript import write_maxscript

    assert ctx.max_fps is not None
    write_maxscript(ctx.take, path, fps=ctx.max_fps, units=ctx.units, params=ctx.params)
    return [Path(path)]


def _write_stp(ctx: ExportContext, path: str) -> list[Path]:
    from .stp import write_stp

    assert ctx.max_fps is not None
    write_stp(ctx.take, path, fps=ctx.max_fps, units=ctx.units)
    return [Path(path)]


def _check_plot(ctx: ExportContext, path: str) -> None:
    from .plot import plot_format

    plot_format(path)


def _write_plot(ctx: ExportContext, path: str) -> list[Path]:
    from .plot import render_plot

    render_plot(ctx.anim(), path)
    return [Path(path)]


EXPORTERS: Final[tuple[Exporter, ...]] = (
    Exporter("gltf", "glTF", "F", "glTF 2.0: F.glb (binary) or F.gltf (JSON, buffer embedded)", ".glb", True,
             _write_gltf, fullframe_suffix=FULLFRAME_GLB, check=_check_gltf),
    Exporter("keyframes", "keyframes", "F", "keyframes JSON (docs/keyframes.md)", ".keyframes.json", True,
             _write_keyframes, fullframe_suffix=FULLFRAME_KEYFRAMES),
    # On request only: one line per frame, so a long take's BVH is large and slow (issue 26; docs/character.md).
    Exporter("bvh", "BVH", "F", "BVH of the humanoid skeleton walking (Y up, metres; docs/character.md)", ".bvh",
             False, _write_bvh),
    Exporter("maxscript", "MAXScript", "F", "3ds Max script that builds the footsteps on a selected Biped", ".ms",
             True, _write_maxscript, fullframe_suffix=".ms", uses_keys=False, needs_max_fps=True),
    Exporter("stp", "STP", "F", "Character Studio STP file (grammar UNVERIFIED against 3ds Max; docs/STP.md)",
             ".stp", False, _write_stp, uses_keys=False, needs_max_fps=True),
    Exporter("plot", "plot", "F.png",
             "picture of the feet's height over time and the paths from above (.png, .svg or .pdf)", ".png", False,
             _write_plot, check=_check_plot),
)  # fmt: skip
"""Every exporter, in the order they run."""

BY_KIND: Final[dict[str, Exporter]] = {e.kind: e for e in EXPORTERS}


ON_REQUEST: Final = ("stp", "bvh")
"""The exports a take verb writes beside the take only when asked (``--stp``, ``--bvh``)."""


def default_exports(*, stp: bool = False, bvh: bool = False, full_frame: bool = False) -> tuple[tuple[str, str], ...]:
    """``(suffix, kind)`` of the exports written beside a take: the defaults, and ``.stp``/``.bvh`` when asked."""
    if full_frame:
        return tuple((e.fullframe_suffix, e.kind) for e in EXPORTERS if e.fullframe_suffix is not None)
    asked = {"stp": stp, "bvh": bvh}
    return tuple((e.suffix, e.kind) for e in EXPORTERS if e.default or asked.get(e.kind, False))
