"""Recording frames (one message per topic per control period) and the loop's speed-related paths.

The frame writer must give exactly the bytes of the same messages written one call per topic (the
shipped recordings depend on it); the loop must still record through a recorder without frames;
the heap is frozen for the garbage collector only while a run lasts.
"""

from __future__ import annotations

import gc
import math

import numpy as np
import pytest
from test_control_loop import LIMITS, FakeArm, Line

from hrc_cli.control.loop import CONTROL_STATE_FIELDS, ControlLoop, frozen_heap
from hrc_cli.io.recording import RecordingWriter, read_recording

TOPICS = [("/tcp/pose", "pose"), ("/tcp/twist", "twist"), ("/tcp/wrench", "wrench"),
          ("/control/state", "scalars", CONTROL_STATE_FIELDS), ("/operator/intention", "scalars", ("intention", "progress"))]


def _values(k: int) -> list[list[float]]:
    a = 0.001 * k
    return [[0.4 + a, -0.1, 0.3 - a, 0.0, 0.0, math.sin(a), math.cos(a)], [a, 2 * a, 0.0, 0.0, 0.0, -a],
            [0.5 * k, -1.0, 0.25, 0.01, 0.0, float(k % 7)], [a, 1.0, float("nan"), 1e-4 * k], [float(k % 3 - 1), a]]


def _one_by_one(rec: RecordingWriter, t: float, v: list[list[float]]) -> None:
    rec.pose("/tcp/pose", t, v[0][:3], v[0][3:])
    rec.twist("/tcp/twist", t, v[1][:3], v[1][3:])
    rec.wrench("/tcp/wrench", t, v[2][:3], v[2][3:])
    rec.scalars("/control/state", t, dict(zip(CONTROL_STATE_FIELDS, v[3], strict=True)))
    rec.scalars("/operator/intention", t, {"intention": v[4][0], "progress": v[4][1]})


@pytest.mark.parametrize("background", [True, False])
def test_frames_give_the_bytes_of_one_call_per_topic(tmp_path, background):
    a, b = tmp_path / "frames.mcap", tmp_path / "calls.mcap"
    meta = {"profile": "x", "seed": "3"}
    with RecordingWriter(a, metadata=meta, background=background) as rec:
        frame = rec.frame(TOPICS)
        for k in range(400):  # 0.8 s at 500 Hz: 16 chunks of 0.05 s
            frame.write(k * 0.002, _values(k))
            if k % 50 == 7:  # another topic written between frames, as an after_step hook does
                rec.scalars("/hook", k * 0.002, {"x": float(k)})
    with RecordingWriter(b, metadata=meta, background=background) as rec:
        for k in range(400):
            _one_by_one(rec, k * 0.002, _values(k))
            if k % 50 == 7:
                rec.scalars("/hook", k * 0.002, {"x": float(k)})
    assert a.read_bytes() == b.read_bytes()
    r = read_recording(a)
    assert len(r.streams["/tcp/pose"]) == 400 and len(r.streams["/hook"]) == 8
    np.testing.assert_array_equal(r.streams["/tcp/wrench"].torque[:, 2], [float(k % 7) for k in range(400)])


def test_frames_reject_bad_values_like_single_messages(tmp_path):
    with RecordingWriter(tmp_path / "bad.mcap") as rec:
        frame = rec.frame(TOPICS)
        v = _values(0)
        v[1] = v[1] + [0.0]  # a twist of 7 values
        with pytest.raises(ValueError):
            frame.write(0.0, v)
        with pytest.raises(ValueError, match="value groups"):
            frame.write(0.0, _values(0)[:4])
        with pytest.raises(ValueError, match="t must be >= 0"):
            frame.write(-1.0, _values(0))
        with pytest.raises(ValueError, match="already records"):
            rec.frame([("/tcp/pose", "twist")])
        frame.write(0.002, _values(1))
    with pytest.raises(ValueError, match="closed"):
        frame.write(0.004, _values(2))
    assert len(read_recording(tmp_path / "bad.mcap").streams["/tcp/twist"]) == 1


class _PlainRecorder:
    """A recorder with only the per-topic methods (no ``frame``): the loop falls back to them."""

    def __init__(self, rec: RecordingWriter) -> None:
        self.rec = rec

    def pose(self, *a) -> None:
        self.rec.pose(*a)

    def twist(self, *a) -> None:
        self.rec.twist(*a)

    def wrench(self, *a) -> None:
        self.rec.wrench(*a)

    def scalars(self, *a) -> None:
        self.rec.scalars(*a)


def test_the_loop_records_the_same_through_a_recorder_without_frames(tmp_path):
    paths = []
    for plain in (False, True):
        arm = FakeArm()
        path = tmp_path / f"loop-{plain}.mcap"
        with RecordingWriter(path) as rec:
            loop = ControlLoop(arm, LIMITS, mode="servo", recorder=_PlainRecorder(rec) if plain else rec)
            res = loop.run(Line(arm.pos.copy(), duration=0.2), settle=0.02)
        assert res.stop_reason is None and res.finished
        paths.append(path)
    assert paths[0].read_bytes() == paths[1].read_bytes()
    r = read_recording(paths[0])
    assert {"/tcp/pose", "/tcp/twist", "/tcp/wrench", "/reference/pose", "/control/state"} <= set(r.streams)


class _FreezingArm(FakeArm):
    freeze_heap = True  # as SimArm


def test_the_heap_is_frozen_only_while_a_run_lasts_and_only_when_the_arm_asks():
    base = gc.get_freeze_count()
    for arm_type, frozen in ((_FreezingArm, True), (FakeArm, False)):
        seen: list[int] = []
        arm = arm_type()
        loop = ControlLoop(arm, LIMITS, mode="servo", after_step=[lambda ctx, seen=seen: seen.append(gc.get_freeze_count())])
        loop.run(Line(arm.pos.copy(), duration=0.02))
        assert seen and (min(seen) > base) == frozen  # frozen during the run (SimArm) or never (real drivers) ...
        assert gc.get_freeze_count() == base  # ... and given back after it
    with frozen_heap():
        inner = gc.get_freeze_count()
        fresh = [[] for _ in range(1000)]  # a second gc.freeze() would add these to the count
        with frozen_heap():  # nested (a loop run from a hook): still frozen until the outer block ends
            pass
        # not unfrozen (the count would be back to base) and not frozen again (it would grow by the
        # 1000 lists); frozen objects that another thread frees meanwhile lower it a little (seen in CI)
        assert base < gc.get_freeze_count() < inner + len(fresh) // 2
    assert gc.get_freeze_count() == base
