"""The key reducer (penwalk.motion.keyfit) and where it is used: the fewest keys within 1 mm and 0.5 degrees.

Curves are checked against the dense curve they came from at many instants between the
samples too (not only at the samples the reducer saw).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from penwalk import _math
from penwalk.export import gltf
from penwalk.export.bake import bake
from penwalk.motion import keyfit
from penwalk.motion import keyframes as kf


def dense_curve(n=601, span=10.0):
    t = np.linspace(0.0, span, n)
    v = np.column_stack([0.03 * np.sin(5 * t), 1.3 * t + 0.05 * np.sin(2 * t), 0.02 * np.cos(9 * t), 40 * np.sin(t)])
    m = np.column_stack([0.15 * np.cos(5 * t), 1.3 + 0.1 * np.cos(2 * t), -0.18 * np.sin(9 * t), 40 * np.cos(t)])
    return t, v, m


def hermite_at(t, v, m, kept, at):
    """The Hermite through the kept samples with their slopes, at the instants ``at``."""
    tk, vk, mk = t[kept], v[kept], m[kept]
    i = np.clip(np.searchsorted(tk, at, side="right") - 1, 0, len(tk) - 2)
    dt = (tk[i + 1] - tk[i])[:, None]
    s = ((at - tk[i]) / dt[:, 0])[:, None]
    return _math.hermite(vk[i], mk[i], vk[i + 1], mk[i + 1], dt, s)


def test_hermite_keys_stay_within_tolerance_between_the_samples_too():
    t, v, m = dense_curve()
    tol = np.array(keyfit.POSE_TOLERANCE)
    kept = keyfit.fit_keys(t, v, tol, slopes=m)
    assert kept[0] == 0 and kept[-1] == len(t) - 1 and (np.diff(kept) > 0).all()
    at = np.linspace(0.0, 10.0, 20001)
    reference = hermite_at(t, v, m, np.arange(len(t)), at)
    error = np.abs(hermite_at(t, v, m, kept, at) - reference)
    assert (error <= tol * 1.05).all(), error.max(axis=0)  # checked at midpoints: a hair between them
    assert len(kept) < len(t) / 3  # far fewer keys than samples


def test_linear_keys_stay_within_tolerance_and_need_more():
    t, v, m = dense_curve()
    tol = np.array(keyfit.POSE_TOLERANCE)
    hermite_keys = keyfit.fit_keys(t, v, tol, slopes=m)
    kept = keyfit.fit_keys(t, v, tol, slopes=m, linear=True)
    at = np.linspace(0.0, 10.0, 20001)
    reference = hermite_at(t, v, m, np.arange(len(t)), at)
    linear = np.column_stack([np.interp(at, t[kept], v[kept, c]) for c in range(4)])
    assert (np.abs(linear - reference) <= tol * 1.1).all()
    assert len(kept) > len(hermite_keys)


def test_kept_samples_and_step_limits_are_honoured():
    t, v, m = dense_curve()
    must = np.arange(0, len(t), 37)
    kept = keyfit.fit_keys(t, v, keyfit.POSE_TOLERANCE, slopes=m, keep=must, max_step=[math.inf] * 3 + [5.0])
    assert set(must.tolist()) <= set(kept.tolist())
    assert np.abs(np.diff(v[kept, 3])).max() <= 5.0


def test_a_straight_line_is_two_keys_and_a_constant_one_too():
    t = np.linspace(0.0, 100.0, 3001)
    line = np.column_stack([2.0 * t, np.full_like(t, 7.0)])
    assert keyfit.fit_keys(t, line, [1e-3, 1e-3]).tolist() == [0, 3000]
    assert keyfit.fit_keys(t, line, [1e-3, 1e-3], slopes=np.column_stack([np.full_like(t, 2.0), 0 * t])).tolist() \
        == [0, 3000]


def test_a_kink_costs_keys_near_it_only():
    t = np.linspace(0.0, 2.0, 2001)
    v = np.abs(t - 1.2345)[:, None]
    kept = keyfit.fit_keys(t, v, [1e-3])
    assert 3 <= len(kept) <= 6  # the ends and the kink's neighbourhood


def test_bad_tolerances_are_refused():
    with pytest.raises(ValueError, match="tolerances must be > 0"):
        keyfit.fit_keys([0.0, 1.0, 2.0], [[0.0], [1.0], [0.0]], [0.0])


def long_walk(n=80, step=0.7, period=0.55, stance=0.66):
    return [{"foot": "left" if i % 2 == 0 else "right", "start": i * period, "end": i * period + stance,
             "x": -0.1 if i % 2 == 0 else 0.1, "y": i * step, "heading_deg": 3.0 * math.sin(i / 5)}
            for i in range(n)]  # fmt: skip


def test_the_reach_pelvis_is_a_few_keys_per_step_and_the_same_curve(monkeypatch):
    steps = long_walk()
    # The earlier model (flat feet, the constant pelvis lowered where needed), high enough for the reach rule
    # to lower it: its knots every 1/30 s (the riding pelvis needs a few keys per step by itself).
    params = kf.KeyframeParams(fps=30.0, pelvis_height_m=0.9, foot_mode="flat", pelvis_mode="reach")
    reduced = kf.synthesize(steps, params)
    with monkeypatch.context() as m:
        m.setattr(kf, "fit_keys", lambda times, *a, **k: np.arange(len(times)))
        dense = kf.synthesize(steps, params)
    n_dense, n_reduced = len(dense.tracks["pelvis"].keys), len(reduced.tracks["pelvis"].keys)
    assert n_dense > 8 * len(steps)  # the reach lowering's knots, every 1/30 s
    # Fewer: the lowering's own curve is jerky (2 g at each double support, issue 22), so its
    # height needs many keys to stay within half a millimetre; its x, y and heading need one per footprint.
    assert n_reduced < 0.9 * n_dense
    flat = kf.synthesize(steps, kf.KeyframeParams(fps=30.0, pelvis_mode="fixed"))
    assert len(flat.tracks["pelvis"].keys) == len(steps)
    at = np.linspace(0.0, reduced.end_s, 40001)
    error = np.abs(kf.evaluate_many(reduced.tracks["pelvis"], at) - kf.evaluate_many(dense.tracks["pelvis"], at))
    assert (error[:, :3] <= 1e-3).all() and (error[:, 3] <= 0.5).all(), error.max(axis=0)
    assert kf.reach_check(reduced) == []  # the reach still holds
    # Each footprint keeps its own pelvis key.
    own = {k.footprint for k in reduced.tracks["pelvis"].keys if k.footprint is not None}
    assert own == set(range(len(steps)))


def _random_cubics(rng, pieces=400, columns=2):
    """Cubic pieces in s (c0, c1, c2, c3) that join: each piece begins where the one before ends."""
    c = rng.normal(0.0, 1.0, (pieces, 4, columns)) * np.array([1.0, 0.2, 0.05, 0.03])[:, None]
    for i in range(1, pieces):
        c[i, 0] = c[i - 1].sum(axis=0)
    return c


def _chords_at(cubics, counts, piece, j, s_at):
    """The straight lines through the kept samples (and the chain's last), at ``s_at`` of each piece."""
    x_kept = np.append(piece + j / counts[piece], len(counts))  # piece + s: a position along the chain
    y_kept = np.vstack([keyfit._cubic_at(cubics[piece], (j / counts[piece])[:, None])[:, 0],
                        cubics[-1].sum(axis=0)])  # fmt: skip
    x = (np.arange(len(counts))[:, None] + s_at[None, :]).reshape(-1)
    return x, np.column_stack([np.interp(x, x_kept, y_kept[:, k]) for k in range(cubics.shape[2])])


def test_cubic_chords_stay_within_tolerance_everywhere_not_only_at_the_samples():
    rng = np.random.default_rng(22)
    cubics = _random_cubics(rng)
    counts = rng.integers(60, 400, len(cubics))  # samples close enough that the chord between two is within tolerance
    tol = np.array([1e-3, 2e-3])
    piece, j = keyfit.fit_cubic_chords(cubics, counts, tol)
    assert (np.diff(piece + j / counts[piece]) > 0).all()  # in order, each sample once
    assert (j[np.searchsorted(piece, np.arange(len(cubics)))] == 0).all()  # every piece's start is kept
    s_at = np.linspace(0.0, 1.0, 2001)
    x, chords = _chords_at(cubics, counts, piece, j, s_at)
    model = keyfit._cubic_at(cubics, np.broadcast_to(s_at, (len(cubics), len(s_at)))).reshape(-1, 2)
    assert (np.abs(chords - model) <= tol * (1 + 1e-9)).all()
    # Fewer keys than samples, and fewer with a looser tolerance.
    assert len(piece) < 0.5 * counts.sum()
    assert len(keyfit.fit_cubic_chords(cubics, counts, 4 * tol)[0]) < len(piece)


def test_cubic_chords_keep_a_straight_piece_whole_and_bound_the_steps():
    line = np.zeros((1, 4, 2))
    line[0, 1] = (1.0, 40.0)  # straight lines in s: no error anywhere
    piece, j = keyfit.fit_cubic_chords(line, [512], [1e-3, 0.25])
    assert piece.tolist() == [0] and j.tolist() == [0]
    piece, j = keyfit.fit_cubic_chords(line, [512], [1e-3, 0.25], max_step=[math.inf, 10.0])
    values = np.append(j / 512 * 40.0, 40.0)
    assert np.abs(np.diff(values)).max() <= 10.0 and len(j) == 4
    nan = line.copy()
    nan[0, 2, 0] = math.nan  # a non-finite piece ends (the exporter refuses its key, naming it)
    assert keyfit.fit_cubic_chords(nan, [64], [1e-3, 0.25])[1].tolist() == [0]
    with pytest.raises(ValueError, match="tolerances"):
        keyfit.fit_cubic_chords(line, [8], [0.0, 1.0])


def test_gltf_linear_keys_follow_the_model_within_tolerance():
    anim = kf.synthesize(long_walk(30), kf.KeyframeParams(fps=30.0))
    at = np.linspace(0.0, anim.end_s, 30001)
    for name, track in anim.tracks.items():
        keys = kf.track_columns(gltf.linear_keys(track, 30.0))
        linear = np.column_stack([np.interp(at, keys.times, keys.values[:, c]) for c in range(4)])
        error = np.abs(linear - kf.evaluate_many(track, at))
        assert np.linalg.norm(error[:, :3], axis=1).max() < 1e-3 and error[:, 3].max() < 0.5, name
        assert np.abs(np.diff(keys.values[:, 3])).max() <= gltf.MAX_LINEAR_TURN_DEG


def test_bake_gives_a_key_per_frame_on_the_model():
    anim = kf.synthesize(long_walk(10), kf.KeyframeParams(fps=24.0))
    baked = bake(anim)
    for name, track in baked.tracks.items():
        times = kf.track_columns(track).times
        assert times.tolist() == (np.arange(len(times)) / 24.0).tolist()
        assert times[-1] == pytest.approx(anim.end_s, abs=1 / 24)
        assert np.abs(kf.evaluate_many(track, times) - kf.evaluate_many(anim.tracks[name], times)).max() < 1e-12
        # Between frames too, but for the frames a kink of the model falls between (a touch-down, a lift-off).
        own = kf.track_columns(anim.tracks[name]).times
        smooth = np.searchsorted(own, times[:-1], side="right") == np.searchsorted(own, times[1:], side="left")
        between = (times[:-1] + 0.5 / 24)[smooth]
        error = np.abs(kf.evaluate_many(track, between) - kf.evaluate_many(anim.tracks[name], between))
        assert error[:, :3].max() < 1e-3, name


def test_bake_from_the_command_line_writes_a_key_per_frame(tmp_path):
    import json

    from penwalk.cli.main import main
    from penwalk.take.footprints import Footprint, Take, save_take

    take = Take.new(model="XD-0912-U", scale=25, fps=30)
    cx, cy = take.mapping.width_mm / 2, take.mapping.height_mm / 2
    for i in range(8):
        foot = "left" if i % 2 == 0 else "right"
        take.add(Footprint(0, foot, 0.2 + 0.55 * i, 0.86 + 0.55 * i, cx + (-4 if foot == "left" else 4),
                           cy + 40 - 11 * i, 0.0, serial=1 if foot == "left" else 2))  # fmt: skip
    save_take(take, tmp_path / "walk.footprints.json")
    for flag, stem in (([], "keys"), (["--bake"], "baked")):
        argv = ["export", str(tmp_path / "walk.footprints.json"), "--gltf", str(tmp_path / f"{stem}.glb"),
                "--keyframes", str(tmp_path / f"{stem}.keyframes.json"), *flag]  # fmt: skip
        assert main(argv) == 0
    keys = json.loads((tmp_path / "keys.keyframes.json").read_text())
    baked = json.loads((tmp_path / "baked.keyframes.json").read_text())
    frames = int(round(max(k["t"] for tr in keys["tracks"].values() for k in tr["keys"]) * 30))
    for name in kf.TRACK_NAMES:
        assert len(baked["tracks"][name]["keys"]) in (frames + 1, frames + 2)  # t = 0 .. the last key
        assert len(keys["tracks"][name]["keys"]) < frames / 2
    assert baked["source"]["interpolation"] == "one key per frame (--bake)"
    doc, _ = _glb_json(tmp_path / "baked.glb")
    assert doc["asset"]["extras"]["penwalk"]["sampled"] is True


def _glb_json(path):
    import json
    import struct

    data = path.read_bytes()
    (length,) = struct.unpack_from("<I", data, 12)
    return json.loads(data[20:20 + length]), data
