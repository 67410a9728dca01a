"""Simulated evdev walks: two fingers on a touch screen, or one pen on a modern tablet, as evemu captures.

>>> from penwalk.simulate.evdev import simulate_evdev_walk
>>> walk = simulate_evdev_walk("touch", steps=4, seed=1)
>>> walk.description.name, len(walk.truth["footprints"]), walk.truth["footprints"][0]["foot"]
('penwalk simulated touch screen', 4, 'left')
>>> walk.events[0][1:]           # the first finger's tracking id: EV_ABS ABS_MT_TRACKING_ID 1
(3, 57, 1)
>>> pen = simulate_evdev_walk("pen-evdev", steps=3, seed=1)
>>> [fp["foot"] for fp in pen.truth["footprints"]]
['left', 'right', 'left']

What each device sends (touch: multi-touch slots, no pressure; pen-evdev: Wacom-like axes,
the kernel's tilt sign) and the truth: docs/simulation.md, "Simulated evdev devices".
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np

from ..devices import evcodes as ec
from ..errors import ParameterError
from ..formats.evemu import AbsAxis, DeviceDescription, EvemuWriter
from ..run.fileio import atomic_open, atomic_write_text
from .intuos import truth_path_for

DEVICES: Final = ("touch", "pen-evdev")
PEN_SERIAL: Final = 0x0BADCAFE

TOUCH_DEVICE: Final = DeviceDescription(
    name="penwalk simulated touch screen", bus=0x18, vendor=0, product=0, version=1,
    properties=frozenset({ec.INPUT_PROP_DIRECT}),
    codes={ec.EV_SYN: frozenset({0, 3}), ec.EV_KEY: frozenset({ec.BTN_TOUCH})},
    absinfo={ec.ABS_X: AbsAxis(0, 3839, 0, 0, 12), ec.ABS_Y: AbsAxis(0, 2159, 0, 0, 12),
             ec.ABS_MT_SLOT: AbsAxis(0, 9), ec.ABS_MT_POSITION_X: AbsAxis(0, 3839, 0, 0, 12),
             ec.ABS_MT_POSITION_Y: AbsAxis(0, 2159, 0, 0, 12), ec.ABS_MT_TRACKING_ID: AbsAxis(0, 65535)},
)  # fmt: skip
"""A 320 x 180 mm touch screen (12 units/mm), ten slots, no pressure."""

PEN_DEVICE: Final = DeviceDescription(
    name="penwalk simulated pen tablet", bus=3, vendor=0x056A, product=0x0374, version=0x110,
    properties=frozenset({ec.INPUT_PROP_POINTER}),
    codes={ec.EV_SYN: frozenset({0, 3}), ec.EV_KEY: frozenset({ec.BTN_TOOL_PEN, ec.BTN_TOUCH, ec.BTN_STYLUS,
                                                              ec.BTN_STYLUS2}),
           ec.EV_MSC: frozenset({ec.MSC_SERIAL})},
    absinfo={ec.ABS_X: AbsAxis(0, 15200, 4, 0, 100), ec.ABS_Y: AbsAxis(0, 9500, 4, 0, 100),
             ec.ABS_PRESSURE: AbsAxis(0, 4095), ec.ABS_DISTANCE: AbsAxis(0, 63),
             ec.ABS_TILT_X: AbsAxis(-64, 63, 0, 0, 57), ec.ABS_TILT_Y: AbsAxis(-64, 63, 0, 0, 57),
             ec.ABS_MISC: AbsAxis(0, 0)},
)  # fmt: skip
"""A 152 x 95 mm pen tablet (100 units/mm), like a small Wacom Intuos."""


@dataclass
class EvdevWalk:
    """A simulated walk: the device, its events and the truth."""

    device: str
    description: DeviceDescription
    events: list[tuple[int, int, int, int]]
    truth: dict[str, Any]

    def write(self, capture_path: str | os.PathLike[str]) -> tuple[Path, Path]:
        """Write the evemu capture and ``<stem>.truth.json`` beside it, each atomically (staged in an active plan).

        Returns:
            ``(capture_path, truth_path)``.
        """
        path = Path(capture_path)
        truth = truth_path_for(path)
        with atomic_open(path, "wb") as f, EvemuWriter(f, self.description) as writer:
            writer.comment(f"penwalk simulate --device {self.device}: {len(self.truth['footprints'])} footprints")
            for event in self.events:
                writer.write(*event)
        atomic_write_text(truth, json.dumps(self.truth, indent=2) + "\n")
        return path, truth


class _Kernel:
    """Emits events the way the input core does: a value equal to the last one sent is not sent."""

    def __init__(self) -> None:
        self.events: list[tuple[int, int, int, int]] = []
        self._last: dict[tuple[int, int], int] = {}
        self.slot = 0
        self._slot_values: dict[tuple[int, int], int] = {}

    def send(self, t_ns: int, ev_type: int, code: int, value: int) -> None:
        if ev_type in (ec.EV_KEY, ec.EV_ABS) and self._last.get((ev_type, code)) == value:
            return
        if ev_type in (ec.EV_KEY, ec.EV_ABS):
            self._last[(ev_type, code)] = value
        self.events.append((t_ns, ev_type, code, value))

    def mt(self, t_ns: int, slot: int, code: int, value: int) -> None:
        """A per-slot axis: filtered per slot; ABS_MT_SLOT sent when the slot changes."""
        if self._slot_values.get((slot, code)) == value:
            return
        if slot != self.slot:
            self.events.append((t_ns, ec.EV_ABS, ec.ABS_MT_SLOT, slot))
            self.slot = slot
        self._slot_values[(slot, code)] = value
        self.events.append((t_ns, ec.EV_ABS, code, value))

    def sync(self, t_ns: int) -> None:
        self.events.append((t_ns, ec.EV_SYN, ec.SYN_REPORT, 0))


def _spots(steps: int, width_mm: float, height_mm: float, step_mm: float, half_gauge_mm: float,
           rng: np.random.Generator) -> list[tuple[str, float, float]]:
    """Footprint anchors of a straight walk toward the top edge (left foot first, left = -x)."""
    x0, y0 = width_mm / 2, height_mm - 0.12 * height_mm
    spots = []
    for i in range(steps):
        foot = "left" if i % 2 == 0 else "right"
        side = -1.0 if foot == "left" else 1.0
        spots.append((foot, x0 + side * half_gauge_mm + rng.normal(0, 0.5), y0 - i * step_mm + rng.normal(0, 0.5)))
    return spots


def simulate_evdev_walk(device: str = "touch", steps: int = 8, seed: int = 0) -> EvdevWalk:
    """Simulate a walk on an evdev device (module docstring).

    Raises:
        ParameterError: an unknown device or a walk that does not fit the device.
    """
    if device not in DEVICES:
        raise ParameterError(f"--device must be one of {', '.join(DEVICES)}, not {device!r}")
    if not 1 <= steps <= 200:
        raise ParameterError(f"--steps must be 1..200, not {steps}")
    rng = np.random.default_rng(seed)
    return _touch_walk(steps, rng) if device == "touch" else _pen_walk(steps, rng)


def _touch_walk(steps: int, rng: np.random.Generator) -> EvdevWalk:
    desc = TOUCH_DEVICE
    res = 12
    step_mm = min(22.0, 150.0 / max(steps, 1))
    spots = _spots(steps, 320.0, 180.0, step_mm, 9.0, rng)
    period, contact = 0.40, 0.50  # each touch lands 0.1 s before the previous one lifts
    frame = 0.010
    touches = [(i * period, i * period + contact, spot) for i, spot in enumerate(spots)]
    k = _Kernel()
    end = touches[-1][1]
    slots: dict[int, int] = {}  # touch index -> slot
    truth = []
    n_frames = round(end / frame) + 1
    first_t: dict[int, float] = {}
    last_t: dict[int, float] = {}
    for f in range(n_frames):
        t = f * frame
        t_ns = round(t * 1e9)
        for i, (t0, t1, (_foot, x, y)) in enumerate(touches):
            if t0 <= t + 1e-9 and i not in slots and t < t1 - 1e-9:
                slot = min(set(range(10)) - set(slots.values()))
                slots[i] = slot
                k.mt(t_ns, slot, ec.ABS_MT_TRACKING_ID, i + 1)
            if i in slots and t >= t1 - 1e-9:
                k.mt(t_ns, slots.pop(i), ec.ABS_MT_TRACKING_ID, -1)
                last_t[i] = t  # a contact ends at the frame that ends it (docs/segmentation.md section 3)
            elif i in slots:
                jx, jy = rng.normal(0, 0.2, 2)
                k.mt(t_ns, slots[i], ec.ABS_MT_POSITION_X, round((x + jx) * res))
                k.mt(t_ns, slots[i], ec.ABS_MT_POSITION_Y, round((y + jy) * res))
                first_t.setdefault(i, t)
        k.send(t_ns, ec.EV_KEY, ec.BTN_TOUCH, 1 if slots else 0)
        k.sync(t_ns)
    for i, (_t0, _t1, (foot, x, y)) in enumerate(touches):
        truth.append({"foot": foot, "start": round(first_t[i], 6), "end": round(last_t[i], 6),
                      "x_mm": round(x, 4), "y_mm": round(y, 4), "heading_deg": 0.0})  # fmt: skip
    return EvdevWalk("touch", desc, k.events, {"format": "penwalk.truth", "device": "touch", "footprints": truth})


def _pen_walk(steps: int, rng: np.random.Generator) -> EvdevWalk:
    desc = PEN_DEVICE
    res = 100
    step_mm = min(15.0, 70.0 / max(steps, 1))
    spots = _spots(steps, 152.0, 95.0, step_mm, 8.0, rng)
    frame, hover_s, contact_s = 0.005, 0.15, 0.30
    lean = 35.0  # tilt magnitude (device units) toward the toes: heading 0 -> ABS_TILT_Y = -35
    k = _Kernel()
    truth = []
    t = 0.0

    def emit(t_s: float, x_mm: float, y_mm: float, pressure: int, distance: int, touching: bool) -> None:
        t_ns = round(t_s * 1e9)
        k.send(t_ns, ec.EV_KEY, ec.BTN_TOOL_PEN, 1)
        k.send(t_ns, ec.EV_ABS, ec.ABS_X, round(x_mm * res))
        k.send(t_ns, ec.EV_ABS, ec.ABS_Y, round(y_mm * res))
        k.send(t_ns, ec.EV_ABS, ec.ABS_DISTANCE, distance)
        k.send(t_ns, ec.EV_ABS, ec.ABS_PRESSURE, pressure)
        k.send(t_ns, ec.EV_ABS, ec.ABS_TILT_X, int(round(rng.normal(0, 1.0))))
        k.send(t_ns, ec.EV_ABS, ec.ABS_TILT_Y, int(round(-lean + rng.normal(0, 1.0))))
        k.send(t_ns, ec.EV_KEY, ec.BTN_TOUCH, 1 if touching else 0)
        k.send(t_ns, ec.EV_MSC, ec.MSC_SERIAL, PEN_SERIAL)
        k.sync(t_ns)

    prev = (spots[0][1], spots[0][2] + 10.0)
    for foot, x, y in spots:
        n = round(hover_s / frame)
        for j in range(n):  # hover arc from the previous footprint
            u = j / n
            emit(t, prev[0] + (x - prev[0]) * u, prev[1] + (y - prev[1]) * u, 0, round(20 * math.sin(math.pi * u)) + 1,
                 False)
            t += frame
        n = round(contact_s / frame)
        start = t
        for j in range(n):
            u = j / (n - 1)
            pressure = round(4095 * 0.5 * math.sin(math.pi * min(1.0, 0.1 + 0.8 * u)) + rng.normal(0, 8))
            jx, jy = rng.normal(0, 0.05, 2)
            emit(t, x + jx, y + jy, max(pressure, 0), 0, True)
            t += frame
        # The contact ends at the next frame's (hover, or the pen leaving): docs/segmentation.md section 3.
        truth.append({"foot": foot, "start": round(start, 6), "end": round(t, 6),
                      "x_mm": round(x, 4), "y_mm": round(y, 4), "heading_deg": 0.0})  # fmt: skip
        prev = (x, y)
    t_ns = round(t * 1e9)
    k.send(t_ns, ec.EV_KEY, ec.BTN_TOOL_PEN, 0)
    k.send(t_ns, ec.EV_MSC, ec.MSC_SERIAL, PEN_SERIAL)
    k.sync(t_ns)
    return EvdevWalk("pen-evdev", desc, k.events, {"format": "penwalk.truth", "device": "pen-evdev",
                                                  "footprints": truth})  # fmt: skip
