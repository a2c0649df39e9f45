"""The LASA handwriting set as real human data for OptiNet (30 shapes, 7 demonstrations each).

Each ``*.mat`` file (``scipy.io.loadmat``) holds ``demos[i].pos`` (2 × 1000, mm on a tablet) and
``demos[i].t``; a shape is a class. The issue's split: demos 1-5 of every shape for training
(of which we keep demo 5 apart as the validation set the early stop of Sec. III-C needs) and
demos 6-7 for testing. The 1000 samples are decimated by ``decimate`` (10 → 100 samples, as long
as a 30 Hz hand motion of ~3 s) before the Sec. IV-B random-stride / every-7th-sample processing,
so the network sees sequences of the same length as for the slots. All shapes end at the origin,
so the end point carries no information: the network must remember the path.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hrc_cli.errors import InputError
from hrc_cli.intent.lstm.data import Dataset, Episode, validate_dataset

N_TRAIN = 5
N_TEST = 2


def load_lasa(folder: Path, decimate: int = 10) -> tuple[Dataset, Dataset, list[str]]:
    """(train, test, shape names): demos 1-5 → train, 6-7 → test, labels 1..30 in name order."""
    from scipy.io import loadmat

    files = sorted(Path(folder).glob("*.mat"))
    if not files:
        raise InputError(f"no LASA .mat files in {folder}")
    train: list[Episode] = []
    test: list[Episode] = []
    names = []
    for k, f in enumerate(files, start=1):
        try:
            demos = loadmat(f, simplify_cells=True)["demos"]
        except Exception as exc:
            raise InputError(f"{f}: not a LASA shape file ({type(exc).__name__})") from None
        if len(demos) < N_TRAIN + N_TEST:
            raise InputError(f"{f}: needs {N_TRAIN + N_TEST} demonstrations, has {len(demos)}")
        names.append(f.stem)
        for i, d in enumerate(demos[: N_TRAIN + N_TEST]):
            pos = np.asarray(d["pos"], dtype=float).T[::decimate]
            t = np.asarray(d["t"], dtype=float).reshape(-1)[::decimate]
            ep = Episode(t, pos, k, f"{f.name}#demo{i + 1}")
            (train if i < N_TRAIN else test).append(ep)
    m = len(names)
    return validate_dataset(train, m), validate_dataset(test, m), names
