"""sensor_msgs/msg/Image in the episode MCAP: CDR round trip, standard readers, RecordingWriter.image."""

from __future__ import annotations

import numpy as np
import pytest

from hrc_cli.errors import InputError
from hrc_cli.io import cdr
from hrc_cli.io.recording import RecordingWriter, read_images, read_recording


def test_image_cdr_round_trip():
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (5, 7, 3), dtype=np.uint8)
    msg = cdr.encode_image(3, 500, "camera", rgb, "rgb8")
    sec, nsec, enc, back = cdr.decode_image(msg)
    assert (sec, nsec, enc) == (3, 500, "rgb8") and np.array_equal(back, rgb)
    d = rng.integers(0, 65535, (4, 6), dtype=np.uint16)
    assert np.array_equal(cdr.decode_image(cdr.encode_image(0, 0, "b", d, "16UC1"))[3], d)
    with pytest.raises(ValueError, match="shape"):
        cdr.encode_image(0, 0, "b", rgb, "16UC1")
    with pytest.raises(ValueError, match="not supported"):
        cdr.encode_image(0, 0, "b", rgb, "yuv422")
    with pytest.raises(cdr.CdrError):
        cdr.decode_image(msg[:40])


def test_writer_images_read_back_and_by_mcap_ros2(tmp_path):
    path = tmp_path / "ep.mcap"
    rng = np.random.default_rng(1)
    rgb = rng.integers(0, 256, (4, 12, 16, 3), dtype=np.uint8)
    depth = rng.integers(0, 4000, (4, 12, 16), dtype=np.uint16)
    with RecordingWriter(path, metadata={"slot": "2"}) as rec:
        for i in range(4):
            t = i / 30
            rec.pose("/worker/hand", t, [0.0, 0.0, i], [0.0, 0.0, 0.0, 1.0])
            rec.image("/camera/color", t, rgb[i], "rgb8")
            rec.image("/camera/depth", t, depth[i], "16UC1")
    imgs = read_images(path)
    assert np.array_equal(imgs["/camera/color"][1], rgb) and np.array_equal(imgs["/camera/depth"][1], depth)
    assert np.allclose(imgs["/camera/color"][0], np.arange(4) / 30)
    rec = read_recording(path)  # the pose reader skips image topics, with a note
    assert list(rec.streams) == ["/worker/hand"] and "sensor_msgs/msg/Image" in rec.warnings[-1]
    from mcap_ros2.reader import read_ros2_messages

    msgs = list(read_ros2_messages(str(path), topics=["/camera/color"]))
    assert len(msgs) == 4
    m = msgs[2].ros_msg
    assert (m.height, m.width, m.encoding, m.step) == (12, 16, "rgb8", 48)
    assert bytes(m.data) == rgb[2].tobytes()


def test_writer_rejects_mixed_kinds_and_negative_time(tmp_path):
    with RecordingWriter(tmp_path / "x.mcap") as rec:
        rec.pose("/a", 0.0, [0, 0, 0], [0, 0, 0, 1])
        with pytest.raises(ValueError, match="not image"):
            rec.image("/a", 0.0, np.zeros((2, 2, 3), np.uint8))
        with pytest.raises(ValueError, match=">= 0"):
            rec.image("/b", -1.0, np.zeros((2, 2, 3), np.uint8))


def test_read_images_bad_file(tmp_path):
    with pytest.raises(InputError, match="not found"):
        read_images(tmp_path / "none.mcap")
    (tmp_path / "bad.mcap").write_bytes(b"not mcap")
    with pytest.raises(InputError):
        read_images(tmp_path / "bad.mcap")
