"""glTF 2.0 export of the synthesised keyframes: .gltf (embedded or side-car .bin) and .glb.

>>> import json, os, tempfile
>>> from penwalk.export.keyframes import synthesize
>>> from penwalk.export.gltf import write_gltf
>>> anim = synthesize([{"foot": "left", "start": 0.0, "end": 0.5, "x": 0.0, "y": 0.0, "heading_deg": 0.0},
...                    {"foot": "left", "start": 1.0, "end": 1.5, "x": 0.0, "y": 0.6, "heading_deg": 30.0}])
>>> folder = tempfile.mkdtemp()
>>> [os.path.basename(p) for p in write_gltf(anim, os.path.join(folder, "walk.gltf"), separate_buffer=True)]
['walk.bin', 'walk.gltf']
>>> doc = json.load(open(os.path.join(folder, "walk.gltf")))
>>> [n["name"] for n in doc["nodes"]], doc["animations"][0]["samplers"][0]["interpolation"]
(['left_foot', 'right_foot', 'pelvis'], 'CUBICSPLINE')

What is written (glTF 2.0 specification, Khronos, sections 3.11 "Animations" and
appendix C "Interpolation"):

* one scene with three named nodes, ``left_foot``, ``right_foot`` and ``pelvis``
  (the track names of ``penwalk.export.keyframes``), without meshes: they are
  targets for the user's own rig; each node's rest transform is its first key;
* one animation ``penwalk`` with, per node, a ``translation`` and a ``rotation``
  channel, each with its own CUBICSPLINE sampler.  A sampler's output holds, per
  key, the triplet (in-tangent, value, out-tangent); tangents are per second and
  the player multiplies them by the key interval (appendix C), which is exactly
  the convention of ``keyframes.evaluate``, so the translation curves are the
  synthesised curves, arcs included.  A track with a single key gets a STEP
  sampler (CUBICSPLINE needs two keys).
* Axes: penwalk's world is Z-up (X right, Y forward); glTF is Y-up with +Z toward
  the viewer (spec section 3.4), so world (X, Y, Z) becomes glTF (X, Z, -Y) - a
  proper rotation, the one Blender's glTF importer undoes.  Tangent vectors map
  the same way.
* Rotation: a heading ``h`` about world +Z is the rotation by ``h`` about glTF +Y,
  the unit quaternion (x, y, z, w) = (0, sin(h/2), 0, cos(h/2)).  Headings are
  unwrapped along each track, so consecutive quaternions stay in one hemisphere
  and players never spin the long way.  Players blend quaternion components with
  the cubic and then normalise (appendix C), which only approximates a curve in
  the angle; so the rotation sampler has extra keys, at most
  ``MAX_ROTATION_STEP_DEG`` apart, each with the exact quaternion and its exact
  time derivative ``dq/dt = (0, cos(h/2), 0, -sin(h/2)) / 2 * dh/dt`` as tangents.
  The player's quaternion then matches ``evaluate``'s heading to float32
  precision (components within 1e-6; about 3e-5 degrees).
* **Sampled animations** (full-frame mode, ``penwalk.fullframe``: one key per
  frame) are written with ``sampled=True``: LINEAR samplers holding each key's
  position and heading quaternion, no tangents and no rotation sub-keys.  Between
  two frames players interpolate linearly (spherical for the quaternions, spec
  appendix C), which is the recorded motion at the frame rate.
* Binary data are little-endian float32 (spec 3.6); animation inputs carry the
  min/max the spec requires; key times must stay strictly increasing in float32.
* **The figure** (``rig=LegModel(...)``, ``add_rig``): a skinned two-leg mesh whose
  joints (``penwalk.export.rig``) are posed per frame by two-bone IK on the three
  targets and baked as LINEAR samplers, so any glTF viewer plays the walk.  Mesh
  data add unsigned byte joints and unsigned short indices to the float32 buffer.
"""

from __future__ import annotations

import base64
import math
import os
import struct
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Final
from urllib.parse import quote

import numpy as np

from ..fileio import atomic_write_bytes, atomic_write_text
from ..jsonfile import dumps_json
from . import rig as rig_model
from .keyframes import TRACK_NAMES, Animation, Key, Track, hermite, hermite_slope
from .rig import LegModel

GENERATOR: Final = "penwalk glTF exporter"
MAX_ROTATION_STEP_DEG: Final = 2.0
# Shortest rotation sub-key interval; keeps float32 times distinct on long takes.
MIN_ROTATION_STEP_S: Final = 1e-3

_FLOAT: Final = 5126  # GL_FLOAT, the only component type glTF allows for animation input (spec 3.11)
FLOAT32_MAX: Final = 3.4028234663852886e38  # largest finite IEEE 754 binary32 (glTF stores float32, spec 3.6)
_GLB_MAGIC: Final = 0x46546C67  # "glTF", GLB header (spec section 4.4)
_GLB_JSON: Final = 0x4E4F534A  # "JSON" chunk
_GLB_BIN: Final = 0x004E4942  # "BIN\0" chunk


def world_to_gltf(v: Sequence[float]) -> tuple[float, float, float]:
    """A Z-up world vector (X, Y, Z) as a Y-up glTF vector (X, Z, -Y).

    >>> world_to_gltf((1.0, 2.0, 3.0))
    (1.0, 3.0, -2.0)
    """
    return (v[0], v[2], -v[1])


def heading_quaternion(heading_deg: float) -> tuple[float, float, float, float]:
    """The glTF rotation (x, y, z, w) of a heading about world Z (= glTF +Y).

    >>> [round(c, 6) for c in heading_quaternion(90.0)]
    [0.0, 0.707107, 0.0, 0.707107]
    """
    half = math.radians(heading_deg) / 2
    return (0.0, math.sin(half), 0.0, math.cos(half))


def heading_quaternion_rate(heading_deg: float, rate_deg_s: float) -> tuple[float, float, float, float]:
    """d/dt of ``heading_quaternion`` when the heading turns at ``rate_deg_s``."""
    half = math.radians(heading_deg) / 2
    k = 0.5 * math.radians(rate_deg_s)
    return (0.0, k * math.cos(half), 0.0, -k * math.sin(half))


def quaternion_heading(q: Sequence[float]) -> float:
    """The heading in degrees of a (normalised or not) quaternion about glTF +Y."""
    return math.degrees(2 * math.atan2(q[1], q[3]))


def _f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


def _translation_rows(track: Track) -> tuple[list[float], list[tuple[float, ...]]]:
    times = [k.time_s for k in track.keys]
    rows: list[tuple[float, ...]] = []
    for k in track.keys:
        rows += [world_to_gltf(k.in_tangent), world_to_gltf(k.position), world_to_gltf(k.out_tangent)]
    return times, rows


def _rotation_subkeys(k0: Key, k1: Key) -> list[tuple[float, float, float, float]]:
    """(t, heading, rate in, rate out) at the start of each rotation sub-segment of k0..k1."""
    dt = k1.time_s - k0.time_s
    args = (k0.heading_deg, k0.heading_out_tangent, k1.heading_deg, k1.heading_in_tangent, dt)
    # Enough equal-time sub-segments that the fastest turning part (the largest
    # heading rate, sampled finely along the cubic) moves at most the step.
    fastest = max(abs(hermite_slope(*args, i / 64)) for i in range(65)) * dt
    n = max(1, math.ceil(fastest / MAX_ROTATION_STEP_DEG))
    n = max(1, min(n, int(dt / MIN_ROTATION_STEP_S)))
    out = [(k0.time_s, k0.heading_deg, k0.heading_in_tangent, k0.heading_out_tangent)]
    for j in range(1, n):
        s = j / n
        rate = hermite_slope(*args, s)
        out.append((k0.time_s + s * dt, hermite(*args, s), rate, rate))
    return out


def _rotation_rows(track: Track) -> tuple[list[float], list[tuple[float, ...]]]:
    keys = track.keys
    samples: list[tuple[float, float, float, float]] = []
    for k0, k1 in zip(keys, keys[1:], strict=False):
        samples += _rotation_subkeys(k0, k1)
    last = keys[-1]
    samples.append((last.time_s, last.heading_deg, last.heading_in_tangent, last.heading_out_tangent))
    times = [s[0] for s in samples]
    rows: list[tuple[float, ...]] = []
    for _t, h, rate_in, rate_out in samples:
        rows += [heading_quaternion_rate(h, rate_in), heading_quaternion(h), heading_quaternion_rate(h, rate_out)]
    return times, rows


class _Buffer:
    """Accumulates float32 accessors in one buffer, one bufferView each."""

    def __init__(self) -> None:
        self.data = bytearray()
        self.views: list[dict[str, Any]] = []
        self.accessors: list[dict[str, Any]] = []

    def add(self, rows: Sequence[Sequence[float]] | Sequence[float], kind: str, what: str, bounds: bool = False) -> int:
        width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[kind]
        # ``kind`` says which of the two shapes ``rows`` has; the annotation cannot tie them.
        flat = [float(v) for row in rows for v in row] if kind != "SCALAR" else [float(v) for v in rows]  # type: ignore[union-attr, arg-type]
        if not all(abs(v) <= FLOAT32_MAX for v in flat):  # also false for NaN
            bad = next(i for i, v in enumerate(flat) if not abs(v) <= FLOAT32_MAX) // width
            raise ValueError(f"glTF export: {what}: element {bad} is not a finite float32 ({rows[bad]!r})")
        self.views.append({"buffer": 0, "byteOffset": len(self.data), "byteLength": 4 * len(flat)})
        self.data += struct.pack(f"<{len(flat)}f", *flat)
        accessor: dict[str, Any] = {
            "bufferView": len(self.views) - 1,
            "componentType": _FLOAT,
            "count": len(flat) // width,
            "type": kind,
        }
        if bounds:  # required on animation inputs; must equal the stored float32 values
            stored = [_f32(v) for v in flat]
            accessor["min"] = [min(stored[i::width]) for i in range(width)]
            accessor["max"] = [max(stored[i::width]) for i in range(width)]
        self.accessors.append(accessor)
        return len(self.accessors) - 1


def _check_times(name: str, path: str, times: list[float]) -> None:
    bad = [t for t in times if not abs(t) <= FLOAT32_MAX]
    if bad:
        raise ValueError(f"glTF export: track {name!r} has a key time that is not a finite float32 ({bad[0]!r})")
    stored = [_f32(t) for t in times]
    if stored and stored[0] < 0:
        raise ValueError(f"glTF export: track {name!r} has a key at {times[0]} s; glTF times cannot be negative")
    for a, b, ta, tb in zip(stored, stored[1:], times, times[1:], strict=False):
        if not b > a:
            raise ValueError(
                f"glTF export: track {name!r} {path} keys at {ta!r} s and {tb!r} s are the same time in float32; "
                "glTF needs strictly increasing key times"
            )


def _sampled_rows(track: Track, path: str) -> tuple[list[float], list[tuple[float, ...]]]:
    """Key times and values only (LINEAR samplers of a sampled animation)."""
    times = [k.time_s for k in track.keys]
    if path == "translation":
        return times, [world_to_gltf(k.position) for k in track.keys]
    return times, [heading_quaternion(k.heading_deg) for k in track.keys]


def build_gltf(
    anim: Animation, *, buffer_uri: str | None = None, sampled: bool = False, rig: LegModel | None = None
) -> tuple[dict[str, Any], bytes]:
    """The glTF JSON document and its binary buffer for an animation.

    Args:
        anim: the synthesised keyframes.
        buffer_uri: the buffer's ``uri`` (a data URI or a side-car file name);
            None leaves it out, as a GLB's buffer requires (spec section 4.4).
        sampled: one key per frame (full-frame mode): LINEAR samplers of the key
            values instead of CUBICSPLINE with tangents.
        rig: also the skinned figure with these legs (``add_rig``); None: the
            three target nodes only.

    Returns:
        (document, buffer bytes).

    Raises:
        ValueError: the animation has no keys, a key time is negative, or two key
            times collapse to one float32 value.
    """
    if not any(anim.tracks[name].keys for name in TRACK_NAMES):
        raise ValueError("glTF export: the take has no footprints, so there is nothing to animate")
    buf = _Buffer()
    nodes: list[dict[str, Any]] = []
    samplers: list[dict[str, Any]] = []
    channels: list[dict[str, Any]] = []
    for name in TRACK_NAMES:
        track = anim.tracks[name]
        node: dict[str, Any] = {"name": name}
        if track.keys:
            first = track.keys[0]
            node["translation"] = list(world_to_gltf(first.position))
            node["rotation"] = list(heading_quaternion(first.heading_deg))
        nodes.append(node)
        if not track.keys:
            continue
        for path, rows_of in (("translation", _translation_rows), ("rotation", _rotation_rows)):
            if sampled:
                times, rows = _sampled_rows(track, path)
                interpolation = "LINEAR" if len(times) > 1 else "STEP"
            else:
                times, rows = rows_of(track)
                interpolation = "CUBICSPLINE"
                if len(times) == 1:  # CUBICSPLINE needs >= 2 keys: hold the one value
                    rows, interpolation = [rows[1]], "STEP"
            _check_times(name, path, times)
            sampler = {
                "input": buf.add(times, "SCALAR", f"track {name!r} key times", bounds=True),
                "output": buf.add(rows, "VEC3" if path == "translation" else "VEC4", f"track {name!r} {path}"),
                "interpolation": interpolation,
            }
            samplers.append(sampler)
            channels.append({"sampler": len(samplers) - 1, "target": {"node": len(nodes) - 1, "path": path}})
    buffer: dict[str, Any] = {"byteLength": len(buf.data)}
    if buffer_uri is not None:
        buffer["uri"] = buffer_uri
    doc: dict[str, Any] = {
        "asset": {
            "version": "2.0",
            "generator": GENERATOR,
            "extras": {
                "penwalk": {
                    "params": anim.params.to_json(),
                    "pelvis_mode": anim.params.pelvis_mode,  # which pelvis rule made the pelvis curve
                    "pauses": [p.to_json() for p in anim.pauses],
                    "footsteps": [dict(f) for f in anim.footsteps],  # pressure, pelvis dip, jump per footprint
                    "sampled": sampled,
                    "world": "penwalk world Z-up converted to glTF Y-up: (X, Y, Z) -> (X, Z, -Y), metres",
                }
            },
        },
        "scene": 0,
        "scenes": [{"name": "penwalk", "nodes": list(range(len(nodes)))}],
        "nodes": nodes,
        "animations": [{"name": "penwalk", "channels": channels, "samplers": samplers}],
        "buffers": [buffer],
        "bufferViews": buf.views,
        "accessors": buf.accessors,
    }
    if rig is not None:
        add_rig(doc, buf, anim, rig)
    return doc, bytes(buf.data)


def glb_bytes(doc: dict[str, Any], data: bytes, where: str = "the .glb") -> bytes:
    """A GLB container (spec section 4.4) of a document and its binary chunk.

    Raises:
        ParameterError: the document holds NaN or an infinity (``penwalk.jsonfile``).
    """
    text = dumps_json(doc, where, compact=True).encode("utf-8")
    text += b" " * (-len(text) % 4)  # JSON chunk padded with spaces
    data = data + b"\0" * (-len(data) % 4)  # BIN chunk padded with zeros
    total = 12 + 8 + len(text) + 8 + len(data)
    return (
        struct.pack("<III", _GLB_MAGIC, 2, total)
        + struct.pack("<II", len(text), _GLB_JSON)
        + text
        + struct.pack("<II", len(data), _GLB_BIN)
        + data
    )


def write_gltf(
    anim: Animation,
    path: str | os.PathLike[str],
    *,
    separate_buffer: bool = False,
    sampled: bool = False,
    rig: LegModel | None = None,
) -> list[Path]:
    """Write the animation as glTF 2.0, atomically; the format follows the suffix.

    Args:
        anim: the synthesised keyframes.
        path: ``*.glb`` for binary glTF, ``*.gltf`` for JSON.
        separate_buffer: for ``.gltf``, write the buffer to ``<stem>.bin`` beside it
            instead of embedding it as a base64 data URI.
        sampled: one key per frame: LINEAR samplers (see ``build_gltf``).
        rig: add the skinned figure with these legs (``add_rig``); None leaves it out.

    Returns:
        The files written (the .bin first, so the .gltf never points at a missing one).

    Raises:
        ValueError: the suffix is neither .gltf nor .glb, or ``build_gltf`` refuses.
    """
    target = Path(path)
    suffix = target.suffix.lower()
    if suffix == ".glb":
        doc, data = build_gltf(anim, sampled=sampled, rig=rig)
        atomic_write_bytes(target, glb_bytes(doc, data, os.fspath(target)))
        return [target]
    if suffix != ".gltf":
        raise ValueError(f"glTF export: {target.name}: the file name must end in .gltf or .glb")
    if separate_buffer:
        bin_path = target.with_suffix(".bin")
        doc, data = build_gltf(anim, buffer_uri=quote(bin_path.name), sampled=sampled, rig=rig)
        text = dumps_json(doc, os.fspath(target)) + "\n"  # checked before anything is written
        atomic_write_bytes(bin_path, data)
        atomic_write_text(target, text)
        return [bin_path, target]
    doc, data = build_gltf(anim, buffer_uri="", sampled=sampled, rig=rig)
    doc["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(data).decode("ascii")
    atomic_write_text(target, dumps_json(doc, os.fspath(target)) + "\n")
    return [target]


# ---------------------------------------------------------------------------
# the skinned figure (``rig``): penwalk.export.rig's skeleton, baked per frame

_UNSIGNED_BYTE: Final = 5121
_UNSIGNED_SHORT: Final = 5123
_ARRAY_BUFFER: Final = 34962  # bufferView targets of vertex attributes and indices (spec 3.6.1.2)
_ELEMENT_ARRAY_BUFFER: Final = 34963
# World (X, Y, Z) -> glTF (X, Z, -Y) as a matrix (``world_to_gltf``): vectors v -> C v, rotations R -> C R C^T.
_WORLD_TO_GLTF: Final = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
_PART_NAMES: Final = {"body": "figure body", "left": "figure left leg", "right": "figure right leg"}


def _add_array(buf: _Buffer, array: np.ndarray, kind: str, component: int, what: str, *,
               target: int | None = None, bounds: bool = False) -> int:  # fmt: skip
    """Append one accessor of any component type (``_Buffer.add`` writes float32 only).

    The bufferView starts on a 4-byte boundary, which every component type and
    vertex attributes need (spec 3.6.2.4, "Data Alignment").
    """
    dtype = {_FLOAT: "<f4", _UNSIGNED_BYTE: "u1", _UNSIGNED_SHORT: "<u2"}[component]
    if component == _FLOAT and not np.all(np.abs(array) <= np.finfo(np.float32).max):  # also false for NaN
        raise ValueError(f"glTF export: {what}: a value is not a finite float32")
    raw = np.ascontiguousarray(array, dtype=dtype)
    buf.data += b"\0" * (-len(buf.data) % 4)
    view: dict[str, Any] = {"buffer": 0, "byteOffset": len(buf.data), "byteLength": raw.nbytes}
    if target is not None:
        view["target"] = target
    buf.views.append(view)
    buf.data += raw.tobytes()
    width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}[kind]
    accessor: dict[str, Any] = {"bufferView": len(buf.views) - 1, "componentType": component,
                                "count": raw.size // width, "type": kind}  # fmt: skip
    if bounds:
        flat = raw.reshape(-1, width)
        accessor["min"] = [v.item() for v in flat.min(axis=0)]
        accessor["max"] = [v.item() for v in flat.max(axis=0)]
    buf.accessors.append(accessor)
    return len(buf.accessors) - 1


def _linear_rgba(rgba: Sequence[int]) -> list[float]:
    """Colour bytes (sRGB) as the linear factors of glTF's ``baseColorFactor`` (spec 3.9.2; IEC 61966-2-1)."""
    def linear(c: float) -> float:
        return c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4

    return [round(linear(c / 255), 6) for c in rgba[:3]] + [1.0]


def _figure_mesh(buf: _Buffer, legs: LegModel, doc: dict[str, Any]) -> int:
    """The figure's box mesh, one primitive per colour, bound rigidly (weight 1) to its joints; returns the mesh."""
    boxes = rig_model.figure_boxes(legs)
    materials = doc.setdefault("materials", [])
    primitives = []
    for part, name in _PART_NAMES.items():
        mesh = rig_model.box_mesh([b for b in boxes if b.part == part])
        colour = _linear_rgba(rig_model.PART_COLOURS[part])
        materials.append({"name": name, "pbrMetallicRoughness": {
            "baseColorFactor": colour, "metallicFactor": 0.0, "roughnessFactor": 0.8}})
        joints = np.zeros((len(mesh.joints), 4), dtype=np.uint8)
        joints[:, 0] = mesh.joints
        weights = np.zeros((len(mesh.joints), 4))
        weights[:, 0] = 1.0
        attributes = {
            "POSITION": _add_array(buf, mesh.positions @ _WORLD_TO_GLTF.T, "VEC3", _FLOAT, f"figure {part} positions",
                                   target=_ARRAY_BUFFER, bounds=True),
            "NORMAL": _add_array(buf, mesh.normals @ _WORLD_TO_GLTF.T, "VEC3", _FLOAT, f"figure {part} normals",
                                 target=_ARRAY_BUFFER),
            "JOINTS_0": _add_array(buf, joints, "VEC4", _UNSIGNED_BYTE, f"figure {part} joints",
                                   target=_ARRAY_BUFFER),
            "WEIGHTS_0": _add_array(buf, weights, "VEC4", _FLOAT, f"figure {part} weights", target=_ARRAY_BUFFER),
        }
        indices = _add_array(buf, mesh.indices, "SCALAR", _UNSIGNED_SHORT, f"figure {part} indices",
                             target=_ELEMENT_ARRAY_BUFFER)
        primitives.append({"attributes": attributes, "indices": indices, "material": len(materials) - 1})
    meshes = doc.setdefault("meshes", [])
    meshes.append({"name": "figure", "primitives": primitives})
    return len(meshes) - 1


def add_rig(doc: dict[str, Any], buf: _Buffer, anim: Animation, legs: LegModel) -> None:
    """Add the skinned two-leg figure of ``penwalk.export.rig`` to a document being built.

    The figure's joints are nodes (``rig.JOINTS``, root ``hips``); a mesh node
    ``figure`` (a scene root without a transform, as skinned meshes should be, spec
    3.7.3) holds the box mesh and the skin, whose inverse bind matrices undo each
    joint's rest-pose transform.  Each joint's rotation (and the root's translation)
    is the IK pose of ``rig.pose_animation`` at every frame of ``rig.bake_times``,
    written as LINEAR samplers in the ``penwalk`` animation; the quaternions are
    made continuous frame to frame.  The three target nodes are left as they are.
    ``asset.extras.penwalk.rig`` records the leg model, the frame rate and, per foot,
    how many frames the target was out of reach and by how much at most.

    Raises:
        ValueError: the poses or the frame times cannot be stored (non-finite, or
            two frames one float32 time).
    """
    times = rig_model.bake_times(anim)
    pose = rig_model.pose_animation(anim, times, legs)
    c = _WORLD_TO_GLTF
    local = c @ pose.local_rotation @ c.T  # the same rotations, seen in glTF's axes
    quats = rig_model.continuous(rig_model.quaternions(local))
    offsets = rig_model.rest_offsets(legs) @ c.T
    root_path = pose.position[:, 0] @ c.T
    nodes = doc["nodes"]
    mesh_node, first = len(nodes), len(nodes) + 1
    nodes.append({"name": "figure", "mesh": _figure_mesh(buf, legs, doc), "skin": len(doc.get("skins", []))})
    for j, name in enumerate(rig_model.JOINTS):
        node: dict[str, Any] = {"name": name, "translation": (root_path[0] if j == 0 else offsets[j]).tolist(),
                                "rotation": quats[0, j].tolist()}  # fmt: skip
        children = [first + k for k, parent in enumerate(rig_model.PARENTS) if parent == j]
        if children:
            node["children"] = children
        nodes.append(node)
    # Inverse bind matrices: the rest pose has no rotation, so each is a translation by -rest position.
    ibm = np.tile(np.eye(4), (len(rig_model.JOINTS), 1, 1))
    ibm[:, :3, 3] = -(rig_model.rest_positions(legs) @ c.T)
    column_major = np.swapaxes(ibm, 1, 2)  # glTF stores matrices column by column (spec 3.6.2.3)
    ibm_accessor = _add_array(buf, column_major, "MAT4", _FLOAT, "figure inverse bind matrices")
    doc.setdefault("skins", []).append({"name": "figure", "joints": list(range(first, first + len(rig_model.JOINTS))),
                                        "skeleton": first, "inverseBindMatrices": ibm_accessor})  # fmt: skip
    _check_times("figure", "joint", times.tolist())
    interpolation = "LINEAR" if len(times) > 1 else "STEP"
    time_accessor = _add_array(buf, times, "SCALAR", _FLOAT, "figure frame times", bounds=True)
    animation = doc["animations"][0]
    channels = [(0, "translation", root_path)]
    channels += [(j, "rotation", quats[:, j]) for j in range(len(rig_model.JOINTS)) if j != 1]  # the spine stays
    for j, path, values in channels:
        kind = "VEC3" if path == "translation" else "VEC4"
        output = _add_array(buf, values, kind, _FLOAT, f"figure {rig_model.JOINTS[j]} {path}")
        animation["samplers"].append({"input": time_accessor, "output": output, "interpolation": interpolation})
        animation["channels"].append({"sampler": len(animation["samplers"]) - 1,
                                      "target": {"node": first + j, "path": path}})  # fmt: skip
    doc["scenes"][0]["nodes"] += [mesh_node, first]
    doc["buffers"][0]["byteLength"] = len(buf.data)
    doc["asset"]["extras"]["penwalk"]["rig"] = {
        **legs.to_json(),
        "fps": anim.params.fps,
        "frames": len(times),
        "out_of_reach_frames": {f"{foot}_foot": int(np.sum(~ok)) for foot, ok in pose.reached.items()},
        "max_shortfall_m": {f"{foot}_foot": round(float(np.max(s)), 6) for foot, s in pose.shortfall.items()},
    }
