"""Datasets of labelled hand motions, Eq. (1): D_o = {({y_ij}_{i=1..L_j}, k_j)}_{j=1..M} (seed 002).

On disk a dataset is a folder of MCAP files, one per motion (episode), written through
:mod:`hrc_cli.io.recording`: the hand positions on ``/worker/hand`` (``geometry_msgs/PoseStamped``,
30 Hz, robot base frame, m) and the target slot ``k`` (1-based) in the recording metadata
(``slot``, with ``n_slots`` and ``task``). A scalars topic ``/worker/label`` with field ``slot``
is accepted as well, so recorded real data (OptiTrack exported to MCAP) reads the same way.

Every problem is one :class:`InputError` line naming the file: no label, a label outside
``1..n_slots``, a non-finite sample, too few samples, an empty folder.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hrc_cli.errors import InputError

HAND_TOPIC = "/worker/hand"
LABEL_TOPIC = "/worker/label"
MIN_SAMPLES = 2


@dataclass
class Episode:
    """One labelled motion: times (N,) s, positions (N, D) m, target class ``label`` in 1..m."""

    t: np.ndarray
    pos: np.ndarray
    label: int
    source: str = ""

    def __len__(self) -> int:
        return int(self.pos.shape[0])


@dataclass
class Dataset:
    """Episodes with the number of classes (slots) they were labelled for."""

    episodes: list[Episode]
    n_classes: int
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def labels(self) -> np.ndarray:
        return np.array([e.label for e in self.episodes], dtype=int)

    @property
    def n_inputs(self) -> int:
        return int(self.episodes[0].pos.shape[1])

    def split(self, n_test: int, seed: int = 0) -> tuple[Dataset, Dataset]:
        """A stratified random split into (rest, test) with ``n_test`` test episodes."""
        if not 0 < n_test < len(self.episodes):
            raise InputError(f"cannot hold out {n_test} of {len(self.episodes)} episodes for testing")
        rng = np.random.default_rng(seed)
        order = rng.permutation(len(self.episodes))
        # stratify: round-robin over classes in the permuted order
        by_class: dict[int, list[int]] = {}
        for i in order:
            by_class.setdefault(self.episodes[i].label, []).append(int(i))
        test: list[int] = []
        while len(test) < n_test:
            for idx in by_class.values():
                if idx and len(test) < n_test:
                    test.append(idx.pop())
        test_set = set(test)
        rest = [e for i, e in enumerate(self.episodes) if i not in test_set]
        return (
            Dataset(rest, self.n_classes, dict(self.meta)),
            Dataset([self.episodes[i] for i in sorted(test)], self.n_classes, dict(self.meta)),
        )


def validate_episode(ep: Episode, n_classes: int, where: str) -> Episode:
    """Check shape, finiteness and label; one InputError line naming ``where`` on failure (Eq. 1)."""
    pos = np.asarray(ep.pos, dtype=float)
    if pos.ndim != 2 or pos.shape[0] < MIN_SAMPLES:
        raise InputError(f"{where}: needs at least {MIN_SAMPLES} hand samples, got {pos.shape[0] if pos.ndim else 0}")
    bad = ~np.all(np.isfinite(pos), axis=1)
    if bad.any():
        raise InputError(f"{where}: hand sample {int(np.argmax(bad))} of {pos.shape[0]} is not finite (NaN/inf)")
    if isinstance(ep.label, bool) or not isinstance(ep.label, int | np.integer):
        raise InputError(f"{where}: label must be an integer slot number, got {ep.label!r}")
    if not 1 <= int(ep.label) <= n_classes:
        raise InputError(f"{where}: label {ep.label} outside 1..{n_classes}")
    return Episode(np.asarray(ep.t, dtype=float), pos, int(ep.label), ep.source or where)


def validate_dataset(episodes: Sequence[Episode], n_classes: int) -> Dataset:
    """Validate every episode and check they all have the same input size."""
    if not episodes:
        raise InputError("dataset is empty")
    out = [validate_episode(e, n_classes, e.source or f"episode {i}") for i, e in enumerate(episodes)]
    dims = {e.pos.shape[1] for e in out}
    if len(dims) != 1:
        raise InputError(f"episodes have different input sizes: {sorted(dims)}")
    return Dataset(out, n_classes)


def strided(pos: np.ndarray, stride: int, offset: int = 0) -> np.ndarray:
    """Every ``stride``-th sample from ``offset`` (Sec. IV-B temporal subsampling)."""
    return pos[offset::stride]


# --- MCAP files ---------------------------------------------------------------------------------


def write_episode(path: Path, ep: Episode, metadata: dict[str, Any] | None = None) -> Path:
    """One episode → one MCAP file: ``/worker/hand`` poses and the label in the metadata."""
    from hrc_cli.io.recording import RecordingWriter

    meta = {"task": "slots", "slot": str(int(ep.label)), "source": ep.source or "sim-worker"}
    meta.update({k: str(v) for k, v in (metadata or {}).items()})
    quat = np.tile([0.0, 0.0, 0.0, 1.0], (len(ep), 1))
    with RecordingWriter(path, metadata=meta) as rec:
        for i in range(len(ep)):
            rec.pose(HAND_TOPIC, float(ep.t[i]), ep.pos[i], quat[i])
    return path


def write_episodes(out_dir: Path, episodes: Iterable[Episode], metadata: dict[str, Any] | None = None,
                   progress: Any = None) -> list[Path]:
    """Write ``ep-00001.mcap`` … into ``out_dir`` (created); ``progress()`` is called per file."""
    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create {out_dir}: {exc.strerror}") from None
    paths = []
    for i, ep in enumerate(episodes, start=1):
        paths.append(write_episode(out_dir / f"ep-{i:05d}.mcap", ep, metadata))
        if progress is not None:
            progress()
    return paths


def _flat_metadata(meta: Any) -> dict[str, str]:
    """Recording metadata as one flat str → str dict (records may nest it by metadata name)."""
    flat: dict[str, str] = {}
    if isinstance(meta, dict):
        for k, v in meta.items():
            if isinstance(v, dict):
                flat.update(_flat_metadata(v))
            else:
                flat[str(k)] = str(v)
    return flat


def read_episode(path: Path, n_classes: int | None = None) -> tuple[Episode, int | None]:
    """Read one MCAP episode; returns it with the ``n_slots`` its metadata declares (or None)."""
    from hrc_cli.io.recording import read_recording

    where = str(path)
    try:
        rec = read_recording(path)
    except InputError:
        raise
    except Exception as exc:
        raise InputError(f"{where}: not a readable MCAP recording ({exc})") from None
    if HAND_TOPIC not in rec.streams:
        raise InputError(f"{where}: no {HAND_TOPIC} topic (found: {', '.join(sorted(rec.streams)) or 'none'})")
    traj = rec.trajectory(HAND_TOPIC)
    meta = _flat_metadata(rec.metadata)
    label: Any = meta.get("slot")
    if label is None and LABEL_TOPIC in rec.streams:
        try:
            values = rec.streams[LABEL_TOPIC].column("slot")
        except KeyError:
            values = np.zeros(0)
        label = values[-1] if values.size else None
    if label is None or (isinstance(label, str) and not label.strip()):
        raise InputError(f"{where}: missing slot label (metadata 'slot' or topic {LABEL_TOPIC})")
    try:
        label_f = float(label)
    except ValueError:
        raise InputError(f"{where}: slot label {label!r} is not a number") from None
    if not np.isfinite(label_f) or label_f != int(label_f):
        raise InputError(f"{where}: slot label {label!r} is not an integer")
    declared = int(meta["n_slots"]) if meta.get("n_slots", "").isdigit() else None
    ep = Episode(traj.t - traj.t[0] if len(traj) else traj.t, traj.pos, int(label_f), where)
    return validate_episode(ep, n_classes or declared or 10**6, where), declared


def dataset_files(path: Path) -> list[Path]:
    """The MCAP files of a dataset folder (sorted), or the single file given."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"dataset not found: {path}")
    files = sorted(path.glob("*.mcap")) if path.is_dir() else [path]
    if not files:
        raise InputError(f"{path}: no .mcap episodes in this folder")
    return files


def load_dataset(path: Path, n_classes: int | None = None, progress: Any = None) -> Dataset:
    """Read and validate a dataset folder; the class count comes from the metadata (or the labels)."""
    episodes: list[Episode] = []
    declared: set[int] = set()
    for f in dataset_files(path):
        ep, n = read_episode(f, n_classes)
        episodes.append(ep)
        if n is not None:
            declared.add(n)
        if progress is not None:
            progress()
    if len(declared) > 1:
        raise InputError(f"{path}: episodes declare different slot counts {sorted(declared)}")
    m = n_classes or (declared.pop() if declared else max(e.label for e in episodes))
    ds = validate_dataset(episodes, m)
    ds.meta["path"] = str(path)
    return ds


def from_motions(motions: Iterable[Any], source: str = "sim-worker") -> list[Episode]:
    """Episodes from :class:`hrc_cli.drivers.sim.worker.HandMotion` objects."""
    return [Episode(m.t, m.pos, int(m.slot), f"{source}#{i}") for i, m in enumerate(motions)]
