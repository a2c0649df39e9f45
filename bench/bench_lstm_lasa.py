"""OptiNet on real human data: the 30 LASA handwriting shapes from their growing prefix.

5 demonstrations per shape for training (one of them held as validation for the early stop),
2 for testing; the same network, loss (Eqs. 4-6), optimiser and data processing as for the slots
(seed 002 Sec. III-C, IV-B), on 2-D positions decimated to 100 samples. Prints accuracy vs share
of the shape observed for 3 training seeds (no bar: honest numbers for the README).

Usage: python bench/bench_lstm_lasa.py [LASA_DIR]
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import torch

from hrc_cli.intent.lstm.evaluate import evaluate
from hrc_cli.intent.lstm.lasa import load_lasa
from hrc_cli.intent.lstm.train import TrainParams, train

LASA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "lasa"
SHARES = (10, 25, 50, 75, 90, 100)


def main(argv: list[str]) -> int:
    folder = Path(argv[0]) if argv else LASA
    torch.set_num_threads(1)
    train_ds, test_ds, names = load_lasa(folder)
    print(f"LASA: {len(names)} shapes, {len(train_ds.episodes)} training / {len(test_ds.episodes)} test demos")
    print(f"  {'seed':>4} {'epochs':>7} {'time (s)':>9} " + " ".join(f"{s:>5}%" for s in SHARES))
    rows = []
    for seed in (0, 1, 2):
        t0 = time.perf_counter()
        res = train(train_ds, TrainParams(val_fraction=0.2, threads=1, seed=seed))
        ev = evaluate(res.model, test_ds)
        accs = [100 * ev.at(s) for s in SHARES]
        rows.append(accs)
        print(f"  {seed:>4} {len(res.history):>7} {time.perf_counter() - t0:>9.1f} "
              + " ".join(f"{a:>5.0f}%" for a in accs))
    mean = np.mean(rows, axis=0)
    print(f"  {'mean':>4} {'':>7} {'':>9} " + " ".join(f"{a:>5.0f}%" for a in mean))
    print(f"  chance: {100 / len(names):.1f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
