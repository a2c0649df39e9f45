"""MCAP recordings of pose, twist, wrench and named scalars: a crash-safe writer and a recovering reader.

Messages are ROS 2 CDR (``geometry_msgs/msg/PoseStamped``, ``TwistStamped``, ``WrenchStamped`` and
``hrc_msgs/msg/Scalars``, see ``cdr.py``) with ``ros2msg`` schemas, so Foxglove and
``mcap-ros2-support`` open the files. One message per sample per topic; frame id ``base``.

Time: ``t`` float seconds in memory; in the file ``log_time = publish_time = header.stamp =
round(t * 1e9)`` ns (so ``t`` must be >= 0). The reader returns ``t = stamp_ns / 1e9``: exact to the
nanosecond, and exact to the bit for any ``t`` that is a whole number of nanoseconds' nearest double.
Float64 values round-trip exactly.

Crash safety: the writer closes a zstd chunk, writes it with its message indexes and flushes it to the
OS whenever the recorded time has advanced ``flush_period_s`` (default 0.05 s) past the chunk's first
message, so a writer killed at any instant (SIGKILL, power to the process, not to the machine) loses
at most ``flush_period_s`` of recorded time plus one sample; 1.5 ``flush_period_s`` with
``background=True``, where a worker thread writes the chunks (compressed on the caller's thread; same
bytes) and the writer waits for it when the recorded time outruns it (the commands write in the
background when the loop is paced at wall-clock time: :func:`hrc_cli.drivers.paced`). The reader
keeps every complete chunk of an unfinished file and says in ``Recording.warnings`` how much it
recovered.

Live view: with ``live=`` (a :class:`hrc_cli.io.live.LiveSink`, e.g. the Foxglove WebSocket server of
``--foxglove``) the messages written also go to the sink, on their topic's channel (the same schema
text, the same CDR bytes, ``log_time`` the stamp): every one, or, when the sink has a ``period_ns``,
per topic the first one at least that much recorded time after the last one sent; ``path=None``
then writes no file.

Determinism: the writer adds nothing time- or host-dependent (no wall clock; the MCAP header names
``hrc-cli/<version>``); the same calls give the same bytes. Recording-level facts (profile, driver,
seed, start wall time) go in through ``metadata`` as one MCAP Metadata record named ``hrc``.
"""

from __future__ import annotations

import os
import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hrc_cli import __version__
from hrc_cli.drivers import simulated
from hrc_cli.errors import HrcError, InputError
from hrc_cli.io import cdr
from hrc_cli.io.mcapfile import MESSAGE_OVERHEAD, ChunkedWriter, NotMcap, gather, scan
from hrc_cli.motion.trajectory import Trajectory

LIBRARY = f"hrc-cli/{__version__}"
METADATA_NAME = "hrc"
DEFAULT_FRAME = "base"
_MAX_CHUNK_BYTES = 4 << 20  # also close a chunk this big, whatever the recorded time
_NS = 1_000_000_000
_ENCAP = cdr.ENCAP_LE
_ND = np.ndarray


def _flat(a: Any) -> list[float]:
    return a.tolist() if type(a) is _ND else list(a)


_MSG_HEAD = struct.Struct("<BQHIQQ")  # Message record: opcode, length, channel, sequence, log, publish time
_TIMES_STAMP = struct.Struct("<QQ4siI")  # log time, publish time (ns); CDR encapsulation, header stamp sec, nanosec
#: topics a late subscriber must still get (``transient_local``, as tf2's static broadcaster and
#: robot_state_publisher offer them); every other topic is ``volatile``
LATCHED = frozenset({"/tf_static", "/robot_description"})
#: ``time_base`` metadata values: what ``t`` counts (see the module docstring)
TIME_BASES = {
    "sim": "simulated time, s from 0 at the start of the simulation (not wall-clock)",
    "wall": "wall-clock: stamps are UNIX epoch ns (as ROS 2 stamps), t = stamp - time_offset_ns",
    "relative": "s from the data's own origin (not wall-clock)",
}


def qos_profile(latched: bool = False) -> str:
    """A channel's ``offered_qos_profiles`` as rosbag2 (Humble) writes it: one publisher, reliable,
    volatile or (``latched``) transient local; rmw's enum values, default durations."""
    zero = "\n    sec: 0\n    nsec: 0"
    return (
        f"- history: 3\n  depth: 0\n  reliability: 1\n  durability: {1 if latched else 2}\n"
        f"  deadline:{zero}\n  lifespan:{zero}\n  liveliness: 1\n  liveliness_lease_duration:{zero}\n"
        "  avoid_ros_namespace_conventions: false"
    )


def portable_path(path: str | Path) -> str:
    """A path for the metadata that names no host: relative to the working directory when below it,
    else the file name alone."""
    p = Path(path)
    try:
        return Path(p).resolve().relative_to(Path.cwd().resolve()).as_posix()
    except ValueError:
        return p.name


def time_base_for(driver: str) -> str:
    """``sim`` for the simulation, ``wall`` for a real device."""
    return "sim" if simulated(driver) else "wall"


class _Topic:
    """Per-topic writer state: the packed record struct, its constant parts and the index list."""

    __slots__ = ("blob", "cid", "head", "index", "kind", "lay", "live", "live_next", "names", "seq", "struct",
                 "templates")

    def __init__(self, state: Any, kind: str, lay: cdr.Layout) -> None:
        self.kind = kind
        self.lay = lay
        self.names = lay.names
        self.blob = lay.blob
        self.index = state.index
        self.seq = 0
        self.cid = state.id
        self.live: Any = None  # the live sink's publishing function for this topic, if any
        self.live_next = 0  # ... and the stamp (ns) from which it takes the next message
        self.templates: dict[tuple, cdr.Template] = {}  # variable-size topics: message template per key
        size = lay.size
        # opcode 5, record length, channel id are constant: one bytes prefix
        self.head = struct.pack("<BQH", 5, size + MESSAGE_OVERHEAD - 9, state.id)
        self.struct = struct.Struct(f"<11sIQQ{lay.struct_format}")


class RecordingWriter:
    """Write an MCAP recording; a context manager (closes on exit, also on an exception).

    Example::

        with RecordingWriter("teach.mcap", metadata={"profile": "default", "seed": "1"}) as rec:
            rec.pose("/tcp/pose", t, pos, quat)          # quat (x, y, z, w)
            rec.wrench("/tcp/wrench", t, force, torque)  # N, N·m

    Not thread-safe: call it from one thread (the control loop).

    ``path=None`` writes no file: the messages go to ``live`` alone (a live view of a run not recorded).
    """

    def __init__(
        self,
        path: str | Path | None,
        *,
        metadata: Mapping[str, str] | None = None,
        flush_period_s: float = 0.05,
        frame_id: str = DEFAULT_FRAME,
        topic_frames: Mapping[str, str] | None = None,
        background: bool = False,
        time_base: str = "relative",
        time_offset_ns: int | None = None,
        fsync: bool | None = None,
        live: Any = None,
    ) -> None:
        if not flush_period_s > 0:
            raise ValueError("flush_period_s must be > 0")
        if time_base not in TIME_BASES:
            raise ValueError(f"time_base must be one of {list(TIME_BASES)}, got {time_base!r}")
        if path is None and live is None:
            raise ValueError("a RecordingWriter without a file needs a live sink")
        self.path = Path(path) if path is not None else None
        self._live = live
        # a topic goes to the sink at most once per period_ns of recorded time (0: every message)
        self._live_period = int(getattr(live, "period_ns", 0))
        self._file = None
        if self.path is not None:
            try:
                self._file = open(self.path, "wb")  # noqa: SIM115 - closed in close()
            except OSError as exc:
                raise InputError(f"cannot write recording {self.path}: {exc.strerror or exc}") from None
        self._mcap = ChunkedWriter(
            self._file, library=LIBRARY, background=background and self._file is not None,
            fsync=(background if fsync is None else fsync) and self._file is not None,
        )
        meta = {str(k): str(v) for k, v in (metadata or {}).items()}
        meta["time_base"] = time_base
        if time_base != "wall" or time_offset_ns is not None:
            meta["time_offset_ns"] = str(time_offset_ns or 0)
        self._mcap.add_metadata(METADATA_NAME, meta)
        # added to round(t * 1e9) for the stamps (wall: set at the first message unless given)
        self._off_ns = int(time_offset_ns or 0)
        self._need_clock = time_base == "wall" and time_offset_ns is None
        self._flush_ns = round(flush_period_s * _NS)
        self._half_ns = self._flush_ns // 2
        self._frame = frame_id
        self._topic_frames = dict(topic_frames or {})  # frame id per topic, overriding frame_id
        self._topics: dict[str, _Topic] = {}
        self._schema_ids: dict[str, int] = {}
        self._chunk_t0: int | None = None  # log time of the chunk's first message (None: no chunk open)
        self._chunk_lo = self._chunk_hi = 0  # its messages' time range
        self._half_checked = False
        self._closed = False
        self.messages = 0
        self._traced = False
        trace = os.environ.get("HRC_RECORDING_TRACE")
        if trace:
            self._install_trace(trace)

    # -- context manager --------------------------------------------------------------------------------
    def __enter__(self) -> RecordingWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- public API ---------------------------------------------------------------------------------------
    def pose(self, topic: str, t: float, pos: Sequence[float], quat: Sequence[float]) -> None:
        """``geometry_msgs/msg/PoseStamped``: position (m) and unit quaternion ``(x, y, z, w)``."""
        if type(pos) is _ND:  # ndarray.tolist() then unpack: ~3x faster than unpacking numpy scalars
            pos = pos.tolist()
        if type(quat) is _ND:
            quat = quat.tolist()
        x, y, z = pos
        qx, qy, qz, qw = quat
        self._put(topic, "pose", t, (x, y, z, qx, qy, qz, qw))

    def twist(self, topic: str, t: float, lin: Sequence[float], ang: Sequence[float]) -> None:
        """``geometry_msgs/msg/TwistStamped``: linear (m/s) and angular (rad/s) velocity."""
        if type(lin) is _ND:  # ndarray.tolist() then unpack: ~3x faster than unpacking numpy scalars
            lin = lin.tolist()
        if type(ang) is _ND:
            ang = ang.tolist()
        a, b, c = lin
        d, e, f = ang
        self._put(topic, "twist", t, (a, b, c, d, e, f))

    def wrench(self, topic: str, t: float, force: Sequence[float], torque: Sequence[float]) -> None:
        """``geometry_msgs/msg/WrenchStamped``: force (N) and torque (N·m)."""
        if type(force) is _ND:  # ndarray.tolist() then unpack: ~3x faster than unpacking numpy scalars
            force = force.tolist()
        if type(torque) is _ND:
            torque = torque.tolist()
        a, b, c = force
        d, e, f = torque
        self._put(topic, "wrench", t, (a, b, c, d, e, f))

    def scalars(self, topic: str, t: float, values: Mapping[str, float]) -> None:
        """``hrc_msgs/msg/Scalars``: named float64 values; the names are fixed at the topic's first call."""
        tp = self._topics.get(topic)
        if tp is None:
            tp = self._register(topic, "scalars", tuple(str(k) for k in values))
        if len(values) != len(tp.names):
            raise ValueError(f"{topic}: expected the names {list(tp.names)}, got {list(values)}")
        try:
            vals = tuple(values[n] for n in tp.names)
        except KeyError:
            raise ValueError(f"{topic}: expected the names {list(tp.names)}, got {list(values)}") from None
        self._put(topic, "scalars", t, vals)

    def image(self, topic: str, t: float, array: np.ndarray, encoding: str = "rgb8") -> None:
        """``sensor_msgs/msg/Image``: an (H, W[, C]) array in ``encoding`` (``rgb8``, ``16UC1``, ``32FC1`` …).

        Readers of pose/twist/wrench/scalars skip image topics; read them with :func:`read_images`.
        """
        tp = self._var_topic(topic, cdr.IMAGE)
        ns = self._stamp_ns(topic, t)
        sec, nsec = divmod(ns, _NS)
        payload = cdr.encode_image(sec, nsec, self._topic_frames.get(topic, self._frame), array, encoding)
        self._put_payload(tp, ns, payload)

    def tf(self, t: float, transforms: Sequence[tuple[str, str, Sequence[float], Sequence[float]]], *,
           static: bool = False) -> None:
        """``tf2_msgs/msg/TFMessage`` on ``/tf`` (``/tf_static`` if ``static``): ``(parent, child, pos (m),
        quat (x, y, z, w))`` per transform, all stamped ``t``."""
        topic = "/tf_static" if static else "/tf"
        key = tuple((p, c) for p, c, _, _ in transforms)
        vals: list[float] = []
        for _, _, pos, quat in transforms:
            vals += pos.tolist() if type(pos) is _ND else pos
            vals += quat.tolist() if type(quat) is _ND else quat
        self._put_template(topic, cdr.TF, key, lambda: cdr.tf_template(key), t, vals)

    def joint_states(self, t: float, names: Sequence[str], position: Sequence[float],
                     velocity: Sequence[float], topic: str = "/joint_states") -> None:
        """``sensor_msgs/msg/JointState``: positions (rad) and velocities (rad/s) of the named joints."""
        key = tuple(names)
        frame = self._topic_frames.get(topic, "")
        self._put_template(topic, cdr.JOINT_STATE, key, lambda: cdr.joint_state_template(frame, key), t,
                           _flat(position) + _flat(velocity))

    def text(self, topic: str, t: float, text: str) -> None:
        """``std_msgs/msg/String`` (e.g. the URDF on ``/robot_description``, once, latched)."""
        tp = self._var_topic(topic, cdr.STRING)
        self._put_payload(tp, self._stamp_ns(topic, t), cdr.encode_string(text))

    def frame(self, topics: Sequence[tuple[str, str] | tuple[str, str, Sequence[str]]]) -> FrameWriter:
        """A :class:`FrameWriter` for one message on each of ``topics`` per call, all at one time stamp.

        ``topics``: ``(topic, kind)`` with kind ``pose``/``twist``/``wrench``, or ``(topic, "scalars",
        names)``; registered now (or reused: same kind and names) in this order.
        """
        return FrameWriter(self, topics)

    def flush(self) -> None:
        """Write the chunk in progress now and wait until it is with the OS (the writer also closes a
        chunk every ``flush_period_s`` of recorded time, without waiting)."""
        if not self._closed:
            self._flush_chunk()
            self._mcap.wait()

    def close(self) -> None:
        """Finish the file (summary, indexes, footer) so indexed readers open it; idempotent."""
        if self._closed:
            return
        self._closed = True
        self._topics = {}  # any later call re-registers and raises "closed"
        err: OSError | None = None
        try:
            self._flush_chunk()
            self._mcap.finish()
        finally:
            try:
                if self._file is not None:
                    self._file.close()
            except OSError as exc:  # the last buffered bytes could not be written
                err = exc
        if err is not None:
            raise HrcError(f"writing the recording failed: {err}")

    @property
    def closed(self) -> bool:
        return self._closed

    # -- internals --------------------------------------------------------------------------------------
    def _put(self, topic: str, kind: str, t: float, vals: tuple) -> None:
        tp = self._topics.get(topic)
        if tp is None or tp.kind != kind:
            tp = self._register(topic, kind, ())
        try:
            if t < 0:
                raise ValueError("negative time")
            if self._need_clock:
                self._start_clock(t)
            ns = round(t * 1e9) + self._off_ns
            sec, nsec = divmod(ns, _NS)
            rec = tp.struct.pack(tp.head, tp.seq, ns, ns, _ENCAP, sec, nsec, tp.blob, *vals)
        except (struct.error, ValueError, OverflowError, TypeError) as exc:
            raise ValueError(
                f"{topic}: cannot record t={t!r}, values {vals!r}: {exc} (t must be >= 0 s)"
            ) from None
        self._chunk_for(ns)
        buf = self._mcap.buf
        tp.index.append(ns)
        tp.index.append(len(buf))
        buf += rec
        tp.seq = (tp.seq + 1) & 0xFFFFFFFF
        self.messages += 1
        if tp.live is not None and ns >= tp.live_next:
            tp.live_next = ns + self._live_period
            tp.live(rec[MESSAGE_OVERHEAD:], ns)

    def _start_clock(self, t: float) -> None:
        """Wall-clock time base: map the first sample's ``t`` to now (epoch ns) and say so in the metadata."""
        import time

        now = time.time_ns()
        self._off_ns = now - round(t * 1e9)
        self._need_clock = False
        self._mcap.add_metadata(f"{METADATA_NAME}.time", {
            "time_base": "wall", "time_offset_ns": str(self._off_ns), "start_time_ns": str(now),
            "start_time_utc": time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(now // _NS)) + f".{now % _NS:09d}Z",
        })

    def _stamp_ns(self, topic: str, t: float) -> int:
        if not t >= 0:
            raise ValueError(f"{topic}: cannot record t={t!r} (t must be >= 0 s)")
        if self._need_clock:
            self._start_clock(t)
        return round(t * 1e9) + self._off_ns

    def _channel(self, topic: str, schema: str, text: str) -> Any:
        if self._closed:
            raise ValueError(f"recording {self.path} is closed")
        sid = self._schema_ids.get(schema)
        if sid is None:
            sid = self._mcap.add_schema(schema, "ros2msg", text.encode())
            self._schema_ids[schema] = sid
        return self._mcap.add_channel(topic, "cdr", sid, self._channel_metadata(topic))

    @staticmethod
    def _channel_metadata(topic: str) -> dict[str, str]:
        return {"offered_qos_profiles": qos_profile(topic in LATCHED)}

    def _with_live(self, tp: _Topic, topic: str, schema: str, text: str) -> _Topic:
        """The live sink's channel of a topic just registered: the same schema text and metadata."""
        if self._live is not None:
            tp.live = self._live.channel(topic, schema, text, self._channel_metadata(topic))
        return tp

    def _var_topic(self, topic: str, schema: str) -> _Topic:
        """A topic of variable-size messages (image, tf, joint states, string), registered on first use."""
        tp = self._topics.get(topic)
        kind = cdr.VAR_KIND[schema]
        if tp is None:
            text = cdr.IMAGE_SCHEMA_TEXT if schema == cdr.IMAGE else cdr.ROS_SCHEMA_TEXT[schema]
            tp = _Topic(self._channel(topic, schema, text), kind, cdr.layout(cdr.POSE))  # layout unused
            self._topics[topic] = self._with_live(tp, topic, schema, text)
        elif tp.kind != kind:
            raise ValueError(f"{topic} already records {tp.kind} messages, not {kind}")
        return tp

    def _put_template(self, topic: str, schema: str, key: tuple, make: Any, t: float, vals: list[float]) -> None:
        tp = self._var_topic(topic, schema)
        tpl = tp.templates.get(key)
        if tpl is None:
            tpl = tp.templates[key] = make()
        ns = self._stamp_ns(topic, t)
        sec, nsec = divmod(ns, _NS)
        try:
            payload = tpl.pack(sec, nsec, vals)
        except (struct.error, ValueError, TypeError) as exc:
            raise ValueError(f"{topic}: cannot record values {vals!r}: {exc}") from None
        self._put_payload(tp, ns, payload)

    def _put_payload(self, tp: _Topic, ns: int, payload: bytes) -> None:
        """One Message record of a variable-size message."""
        head = _MSG_HEAD.pack(5, len(payload) + MESSAGE_OVERHEAD - 9, tp.cid, tp.seq, ns, ns)
        self._chunk_for(ns)
        buf = self._mcap.buf
        tp.index.append(ns)
        tp.index.append(len(buf))
        buf += head
        buf += payload
        tp.seq = (tp.seq + 1) & 0xFFFFFFFF
        self.messages += 1
        if tp.live is not None and ns >= tp.live_next:
            tp.live_next = ns + self._live_period
            tp.live(payload, ns)

    def _chunk_for(self, ns: int) -> None:
        """Chunk bookkeeping before a message at ``ns``: start a chunk, or close the one in progress once
        the recorded time has advanced ``flush_period_s`` past its first message (or it outgrew the cap);
        track the chunk's time range (for its record, without scanning the indexes)."""
        t0 = self._chunk_t0
        if t0 is None:
            self._chunk_t0 = self._chunk_lo = self._chunk_hi = ns
            self._half_checked = False
            return
        if ns - t0 >= self._half_ns or len(self._mcap.buf) > _MAX_CHUNK_BYTES:
            if ns - t0 >= self._flush_ns or len(self._mcap.buf) > _MAX_CHUNK_BYTES:
                self._mcap.flush_chunk((self._chunk_lo, self._chunk_hi))
                self._chunk_t0 = self._chunk_lo = self._chunk_hi = ns
                self._half_checked = False
                return
            if not self._half_checked:
                # the worker still writes the previous chunk half a period later (a simulation running
                # much faster than real time): wait for it, so at most 1.5 periods are ever unwritten.
                # Once it is done nothing else is handed over until this chunk closes: check once.
                self._half_checked = True
                if self._mcap.busy():
                    self._mcap.wait()
        if ns < self._chunk_lo:
            self._chunk_lo = ns
        elif ns > self._chunk_hi:
            self._chunk_hi = ns

    def _flush_chunk(self) -> None:
        """Close the chunk in progress now (if any)."""
        if self._chunk_t0 is not None:
            self._mcap.flush_chunk((self._chunk_lo, self._chunk_hi))
            self._chunk_t0 = None

    def _register(self, topic: str, kind: str, names: tuple[str, ...]) -> _Topic:
        if self._closed:
            raise ValueError(f"recording {self.path} is closed")
        old = self._topics.get(topic)
        if old is not None:
            raise ValueError(f"{topic} already records {old.kind} messages, not {kind}")
        schema = {"pose": cdr.POSE, "twist": cdr.TWIST, "wrench": cdr.WRENCH, "scalars": cdr.SCALARS}[kind]
        state = self._channel(topic, schema, cdr.SCHEMA_TEXT[schema])
        tp = _Topic(state, kind, cdr.layout(schema, self._topic_frames.get(topic, self._frame), names))
        self._topics[topic] = self._with_live(tp, topic, schema, cdr.SCHEMA_TEXT[schema])
        return tp

    def _install_trace(self, trace: str) -> None:
        """Test hook (env ``HRC_RECORDING_TRACE=FILE``): append ``topic t_ns`` to FILE after every
        message, flushed, so a test that kills the process knows what it had written. Costs nothing
        when unset (the methods are only wrapped when it is set)."""
        log = open(trace, "a", buffering=1)  # noqa: SIM115 - lives as long as the process
        put = self._put

        def traced(topic: str, kind: str, t: float, vals: tuple) -> None:
            put(topic, kind, t, vals)
            log.write(f"{topic} {round(t * 1e9)}\n")
            log.flush()

        self._put = traced  # type: ignore[method-assign]
        self._traced = True


class FrameWriter:
    """Writes one message on each of a fixed list of topics at one time stamp: what a control loop does
    every period (see :meth:`RecordingWriter.frame`).

    The same bytes as the same messages written one by one with ``pose``/``twist``/``wrench``/``scalars``
    in this order (one struct call for the whole frame, one chunk check: a frame is never split across
    chunks, which per-message writing would do only when a frame crosses the 4 MiB chunk cap).
    ``write(t, values)``: ``values`` one sequence of floats per topic (pose: x, y, z, qx, qy, qz, qw;
    twist: linear then angular; wrench: force then torque; scalars: in the topic's name order).
    """

    def __init__(self, rec: RecordingWriter, topics: Sequence[tuple[str, str] | tuple[str, str, Sequence[str]]]) -> None:
        self._rec = rec
        self._spec: list[tuple[str, str]] = []
        tps: list[_Topic] = []
        for item in topics:
            topic, kind = item[0], item[1]
            names = tuple(str(n) for n in item[2]) if len(item) > 2 else ()  # type: ignore[misc]
            tp = rec._topics.get(topic)
            if tp is None:
                tp = rec._register(topic, kind, names)
            elif tp.kind != kind:
                raise ValueError(f"{topic} already records {tp.kind} messages, not {kind}")
            elif kind == "scalars" and tp.names != names:
                raise ValueError(f"{topic}: expected the names {list(tp.names)}, got {list(names)}")
            tps.append(tp)
            self._spec.append((topic, kind))
        self._tps = tps
        # per topic: record head, sequence, then the frame's common bytes (log/publish time, encapsulation
        # and stamp: adjacent, one field) packed once per frame, then the topic's constant bytes and its
        # float64 values
        self._struct = struct.Struct("<" + "".join(f"11sI28s{len(tp.blob)}s{tp.lay.k}d" for tp in tps))
        assert self._struct.size == sum(tp.struct.size for tp in tps)
        # the struct's arguments, constants in place; per topic its slots: (topic, index of its sequence
        # number, first and end index of its floats, record offset in the frame)
        self._args: list[Any] = []
        self._slots: list[tuple[_Topic, int, int, int, int]] = []
        off = 0
        for tp in tps:
            i = len(self._args)
            self._args += [tp.head, 0, b"", tp.blob] + [0.0] * tp.lay.k
            self._slots.append((tp, i + 1, i + 4, i + 4 + tp.lay.k, off))
            off += tp.struct.size
        self.topics = [topic for topic, _ in self._spec]
        # the live sink's (publish, first, end byte of the CDR payload in the frame) per topic it streams
        self._live: list[tuple[Any, int, int]] = []
        self._live_next = 0
        off = 0
        for tp in tps:
            if tp.live is not None:
                self._live.append((tp.live, off + MESSAGE_OVERHEAD, off + tp.struct.size))
            off += tp.struct.size

    def write(self, t: float, values: Sequence[Sequence[float]]) -> None:
        """One message per topic at time ``t`` (s, >= 0)."""
        rec = self._rec
        tps = self._tps
        if rec._closed:
            raise ValueError(f"recording {rec.path} is closed")
        if len(values) != len(tps):
            raise ValueError(f"frame of {self.topics}: expected {len(tps)} value groups, got {len(values)}")
        if rec._traced:  # the test hook traces message by message
            self._one_by_one(t, values)
            return
        slots, args = self._slots, self._args
        try:
            if rec._need_clock:
                rec._start_clock(t)
            ns = round(t * 1e9) + rec._off_ns
            if ns < rec._off_ns:
                raise ValueError("negative time")
            sec, nsec = divmod(ns, _NS)
            times_stamp = _TIMES_STAMP.pack(ns, ns, _ENCAP, sec, nsec)
            # (zip without strict=: the lengths are checked above, and the keyword costs a parse per call)
            for (tp, i, j, e, _), v in zip(slots, values):  # noqa: B905
                if len(v) != e - j:
                    raise ValueError(f"{tp.lay.schema}: expected {e - j} values, got {len(v)}")
                args[i] = tp.seq
                args[i + 1] = times_stamp
                args[j:e] = v
            packed = self._struct.pack(*args)
        except (struct.error, ValueError, OverflowError, TypeError):
            self._one_by_one(t, values)  # raises the per-message error (after the messages before it, as they would)
            return
        rec._chunk_for(ns)
        buf = rec._mcap.buf
        base = len(buf)
        for tp, _, _, _, off in slots:
            idx = tp.index
            idx.append(ns)
            idx.append(base + off)
            tp.seq = (tp.seq + 1) & 0xFFFFFFFF
        buf += packed
        rec.messages += len(tps)
        if self._live and ns >= self._live_next:  # (empty without a live sink)
            self._live_next = ns + rec._live_period
            for log, a, b in self._live:
                log(packed[a:b], ns)

    def _one_by_one(self, t: float, values: Sequence[Sequence[float]]) -> None:
        for (topic, kind), v in zip(self._spec, values, strict=True):
            self._rec._put(topic, kind, t, tuple(v))


# ---------------------------------------------------------------------------------------------------------
# reading


@dataclass
class Stream:
    """One topic's samples as arrays, sorted by time ``t`` (N,) s.

    Pose: ``pos`` (N, 3) m, ``quat`` (N, 4) ``(x, y, z, w)``; twist: ``lin`` (N, 3) m/s, ``ang`` (N, 3)
    rad/s; wrench: ``force`` (N, 3) N, ``torque`` (N, 3) N·m; scalars: ``values`` (N, k) and ``names``.
    """

    topic: str
    schema: str
    t: np.ndarray
    frame_id: str = ""
    pos: np.ndarray | None = None
    quat: np.ndarray | None = None
    lin: np.ndarray | None = None
    ang: np.ndarray | None = None
    force: np.ndarray | None = None
    torque: np.ndarray | None = None
    values: np.ndarray | None = None
    names: list[str] = field(default_factory=list)

    @property
    def kind(self) -> str:
        """``pose``, ``twist``, ``wrench`` or ``scalars``."""
        return cdr.KIND[self.schema]

    def __len__(self) -> int:
        return int(self.t.size)

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0]) if len(self) else 0.0

    def column(self, name: str) -> np.ndarray:
        """One named scalar (N,) of a Scalars stream."""
        if self.values is None or name not in self.names:
            raise KeyError(f"{self.topic} has no scalar {name!r} (has {self.names})")
        return self.values[:, self.names.index(name)]

    def arrays(self) -> dict[str, np.ndarray]:
        """The stream's data arrays by field name (``pos``/``quat``, ``lin``/``ang``, ... or ``values``)."""
        if self.kind == "scalars":
            return {"values": self.values} if self.values is not None else {}
        return {name: getattr(self, name) for name, _ in cdr.FIELDS[self.kind]}


@dataclass
class Recording:
    """A recording read back: metadata, one ``Stream`` per supported topic, and how it was read.

    ``recovered`` is True when the file was not closed cleanly (killed writer, truncated copy) and only
    its complete chunks were read; ``warnings`` then says how much was recovered.
    """

    path: Path
    metadata: dict[str, str]
    streams: dict[str, Stream]
    recovered: bool = False
    warnings: list[str] = field(default_factory=list)
    skipped: dict[str, str] = field(default_factory=dict)  # topic -> schema of unsupported topics
    #: topic -> schema of the ROS-only topics hrc writes and does not read back as streams (/tf,
    #: /tf_static, /joint_states, /robot_description)
    ros_topics: dict[str, str] = field(default_factory=dict)

    @property
    def time_offset_ns(self) -> int:
        """What was added to ``t`` (ns) to give the stamps in the file: the epoch ns at ``t = 0`` for a
        wall-clock recording, 0 otherwise."""
        return _offset(self.metadata)

    def topics(self) -> list[str]:
        """Topic names in the order the writer registered them."""
        return list(self.streams)

    @property
    def message_count(self) -> int:
        return sum(len(s) for s in self.streams.values())

    @property
    def time_range(self) -> tuple[float, float]:
        """(first, last) sample time over all streams, s; (0, 0) when empty."""
        ts = [(float(s.t[0]), float(s.t[-1])) for s in self.streams.values() if len(s)]
        if not ts:
            return (0.0, 0.0)
        return (min(a for a, _ in ts), max(b for _, b in ts))

    @property
    def duration(self) -> float:
        lo, hi = self.time_range
        return hi - lo

    def stream(self, topic: str, kind: str | None = None) -> Stream:
        """The stream of ``topic`` (of ``kind`` if given), or an InputError naming what the file has."""
        s = self.streams.get(topic)
        if s is None:
            have = ", ".join(self.topics()) or "none"
            raise InputError(f"{self.path}: no topic {topic} (topics: {have})")
        if kind is not None and s.kind != kind:
            raise InputError(f"{self.path}: topic {topic} holds {s.schema}, not a {kind}")
        return s

    def trajectory(self, topic: str = "/tcp/pose") -> Trajectory:
        """The poses of ``topic`` as a time-sorted ``Trajectory`` (meta: source, topic, recovered)."""
        s = self.stream(topic, "pose")
        if len(s) == 0:
            raise InputError(f"{self.path}: topic {topic} has no samples")
        meta = {"source": str(self.path), "topic": topic, "frame_id": s.frame_id, "recovered": self.recovered}
        return Trajectory(t=s.t.copy(), pos=s.pos.copy(), quat=s.quat.copy(), meta=meta)

    def save(self, path: str | Path, *, metadata: Mapping[str, str] | None = None) -> Path:
        """Write these streams, in time order, to a new complete recording (e.g. to give a recovered file
        its index back so Foxglove can seek in it). Topics without samples are left out."""
        streams = [s for s in self.streams.values() if len(s)]
        which = (
            np.concatenate([np.full(len(s), k) for k, s in enumerate(streams)])
            if streams
            else np.zeros(0, int)
        )
        rows = np.concatenate([np.arange(len(s)) for s in streams]) if streams else np.zeros(0, int)
        ts = np.concatenate([s.t for s in streams]) if streams else np.zeros(0)
        order = np.lexsort((which, ts))
        frames = {s.topic: s.frame_id for s in streams}
        lists = [{k: v.tolist() for k, v in s.arrays().items()} for s in streams]
        meta = self.metadata if metadata is None else metadata
        base = meta.get("time_base", "relative")
        with RecordingWriter(path, metadata=meta, topic_frames=frames,
                             time_base=base if base in TIME_BASES else "relative",
                             time_offset_ns=_offset(meta) if base == "wall" else None) as w:
            for j in order.tolist():
                s, r, a = streams[which[j]], rows[j], lists[which[j]]
                t = float(ts[j])
                if s.kind == "pose":
                    w.pose(s.topic, t, a["pos"][r], a["quat"][r])
                elif s.kind == "twist":
                    w.twist(s.topic, t, a["lin"][r], a["ang"][r])
                elif s.kind == "wrench":
                    w.wrench(s.topic, t, a["force"][r], a["torque"][r])
                else:
                    w.scalars(s.topic, t, dict(zip(s.names, a["values"][r], strict=True)))
        return Path(path)


def read_recording(path: str | Path) -> Recording:
    """Read a recording; a truncated or unfinished one up to its last complete chunk (with a warning).

    A missing, empty or non-MCAP file raises ``InputError`` (one line). Topics of other schemas are
    skipped and listed in ``Recording.skipped``.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise InputError(f"recording not found: {path}") from None
    except IsADirectoryError:
        raise InputError(f"{path} is a directory, not a recording") from None
    except OSError as exc:
        raise InputError(f"cannot read {path}: {exc.strerror or exc}") from None
    if not data:
        raise InputError(f"{path} is empty, not an MCAP recording")
    try:
        sc = scan(data)
    except NotMcap:
        raise InputError(f"{path} is not an MCAP file (bad magic bytes)") from None
    except (struct.error, ValueError, IndexError) as exc:
        raise InputError(f"{path}: malformed MCAP file ({exc})") from None

    rec = Recording(path=path, metadata=dict(sc.metadata), streams={}, recovered=not sc.intact)
    u8 = np.frombuffer(sc.data, np.uint8)
    off = rec.time_offset_ns
    for cid in sorted(sc.channels):
        ch = sc.channels[cid]
        schema = sc.schemas.get(ch.schema_id)
        name = cdr.canonical(schema.name) if schema else None
        if schema is not None and _ros_only(ch.topic, schema.name):
            rec.ros_topics[ch.topic] = schema.name
            continue
        if name is None or ch.message_encoding != "cdr":
            rec.skipped[ch.topic] = schema.name if schema else "(no schema)"
            continue
        offs = sc.offsets.get(cid, np.zeros(0, np.int64))
        try:
            rec.streams[ch.topic] = _decode_stream(ch.topic, name, sc.data, u8, offs, off)
        except (ValueError, IndexError, struct.error) as exc:  # CdrError is a ValueError
            rec.warnings.append(f"topic {ch.topic}: messages do not decode as {name} ({exc}); skipped")
    rec.warnings.extend(sc.notes)
    if rec.skipped:
        listed = ", ".join(f"{t} ({s})" for t, s in rec.skipped.items())
        rec.warnings.append(f"topics of unsupported types skipped: {listed}")
    if not sc.complete:
        lo, hi = rec.time_range
        dropped = sc.size - sc.end_of_data
        rec.warnings.insert(
            0,
            f"{path.name} was not closed cleanly (writer killed or file truncated): recovered "
            f"{rec.message_count} messages covering {hi - lo:.3f} s (t = {lo:.3f} … {hi:.3f} s) from "
            f"{sc.chunks} complete chunks; the last {dropped} bytes (an unfinished chunk) were dropped",
        )
    elif not sc.intact:
        rec.warnings.insert(0, f"{path.name}: all data read, but the summary/footer at the end is damaged")
    return rec


def read_images(path: str | Path, topics: Sequence[str] | None = None) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The ``sensor_msgs/msg/Image`` topics of a recording: topic -> (t (N,) s, frames (N, H, W[, C])).

    All frames of one topic must have the same size and encoding; a truncated file gives the frames
    of its complete chunks. ``topics`` limits which are decoded.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
        sc = scan(data)
    except FileNotFoundError:
        raise InputError(f"recording not found: {path}") from None
    except (OSError, NotMcap, struct.error, ValueError, IndexError) as exc:
        raise InputError(f"{path}: not a readable MCAP recording ({exc})") from None
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    raw = sc.data
    for cid in sorted(sc.channels):
        ch = sc.channels[cid]
        schema = sc.schemas.get(ch.schema_id)
        if schema is None or schema.name not in (cdr.IMAGE, "sensor_msgs/Image") or ch.message_encoding != "cdr":
            continue
        if topics is not None and ch.topic not in topics:
            continue
        offs = np.sort(sc.offsets.get(cid, np.zeros(0, np.int64)))
        times, frames = [], []
        for o in offs.tolist():
            (length,) = struct.unpack_from("<Q", raw, o + 1)
            a, b = o + MESSAGE_OVERHEAD, o + 9 + length
            try:
                sec, nsec, _enc, arr = cdr.decode_image(bytes(raw[a:b]))
            except cdr.CdrError as exc:
                raise InputError(f"{path}: topic {ch.topic}: {exc}") from None
            times.append(sec + nsec * 1e-9)
            frames.append(arr)
        if frames and len({f.shape for f in frames}) != 1:
            raise InputError(f"{path}: topic {ch.topic}: frames of different sizes")
        out[ch.topic] = (np.array(times), np.stack(frames) if frames else np.zeros((0, 0, 0)))
    return out


def _ros_only(topic: str, schema: str) -> bool:
    return schema in (cdr.TF, cdr.JOINT_STATE) or (schema == cdr.STRING and topic == "/robot_description")


def _offset(metadata: Mapping[str, str]) -> int:
    try:
        return int(metadata.get("time_offset_ns", "0"))
    except ValueError:
        return 0


def _decode_stream(topic: str, schema: str, data: bytes, u8: np.ndarray, offs: np.ndarray, off: int = 0) -> Stream:
    """All messages of one channel: bulk numpy decode when every message has the first one's layout,
    else message by message."""
    kind = cdr.KIND[schema]
    n = offs.size
    if n == 0:
        k = sum(w for _, w in cdr.FIELDS.get(kind, ()))
        return _make_stream(topic, schema, np.zeros(0), np.zeros((0, k)), "", [])
    rec_len = gather(u8, offs, 1, 8).view("<u8").reshape(-1)
    log_ns = gather(u8, offs, 15, 8).view("<u8").reshape(-1).astype(np.int64)
    data_len = rec_len.astype(np.int64) - (MESSAGE_OVERHEAD - 9)
    first = int(offs[0]) + MESSAGE_OVERHEAD
    d0 = cdr.decode(schema, data[first : first + int(data_len[0])])
    size = int(data_len[0])
    if d0.little_endian and np.all(data_len == size):
        block = gather(u8, offs, MESSAGE_OVERHEAD, size)
        lo, hi = 4 + 8, 4 + d0.doubles_at
        if np.all(block[:, :4] == block[0, :4]) and np.all(block[:, lo:hi] == block[0, lo:hi]):
            k = len(d0.values)
            stamp = block[:, 4:12].copy()
            sec = stamp[:, :4].copy().view("<i4").reshape(-1).astype(np.int64)
            nsec = stamp[:, 4:].copy().view("<u4").reshape(-1).astype(np.int64)
            vals = block[:, hi : hi + 8 * k].copy().view("<f8").reshape(n, k)
            return _make_stream(
                topic, schema, _times(sec * _NS + nsec, log_ns, off), vals, d0.frame_id, list(d0.names)
            )
    # message by message (varying frame ids or names, big-endian CDR, ...)
    stamps = np.empty(n, np.int64)
    rows: list[dict[str, float] | tuple[float, ...]] = []
    names: list[str] = []
    for i in range(n):
        a = int(offs[i]) + MESSAGE_OVERHEAD
        d = cdr.decode(schema, data[a : a + int(data_len[i])])
        stamps[i] = d.sec * _NS + d.nanosec
        if kind == "scalars":
            for nm in d.names:
                if nm not in names:
                    names.append(nm)
            rows.append(dict(zip(d.names, d.values, strict=False)))
        else:
            rows.append(d.values)
    if kind == "scalars":
        vals = np.array([[r.get(nm, np.nan) for nm in names] for r in rows], float).reshape(n, len(names))  # type: ignore[union-attr]
    else:
        vals = np.array(rows, float)
    return _make_stream(topic, schema, _times(stamps, log_ns, off), vals, d0.frame_id, names)


def _times(stamp_ns: np.ndarray, log_ns: np.ndarray, off: int = 0) -> np.ndarray:
    """Sample times in s from the header stamps (less the recording's ``time_offset_ns``); from log_time
    when a publisher left the stamps at 0."""
    ns = log_ns if not np.any(stamp_ns) else stamp_ns
    return (ns - off) / 1e9 if off else ns / 1e9


def _make_stream(
    topic: str, schema: str, t: np.ndarray, vals: np.ndarray, frame: str, names: list[str]
) -> Stream:
    if t.size > 1 and np.any(np.diff(t) < 0):
        order = np.argsort(t, kind="stable")
        t, vals = t[order], vals[order]
    s = Stream(topic=topic, schema=schema, t=t, frame_id=frame)
    kind = cdr.KIND[schema]
    if kind == "scalars":
        s.values = np.ascontiguousarray(vals)
        s.names = names
        return s
    col = 0
    for name, width in cdr.FIELDS[kind]:
        setattr(s, name, np.ascontiguousarray(vals[:, col : col + width]))
        col += width
    return s
