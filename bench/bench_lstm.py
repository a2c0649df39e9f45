"""OptiNet (seed 002): training time of the default model, held-out accuracy, streaming cost.

Prints, side by side:
- training the default model (1200 simulated reaches, 100 held out; profile defaults: RMSprop 1e-4,
  batch 20, early stop 40) on a 2-core host with 1 torch thread (the default; ``--threads 2`` for
  two) — the issue's budget is 10 minutes;
- accuracy after 25 / 50 / 75 / 100 % of the motion next to the paper's OptiNet (Sec. IV-C);
- streaming inference per 30 Hz sample: hrc's numpy stream (one LSTM cell step, stride bank) vs the
  naive PyTorch way (re-run nn.LSTM on the whole strided prefix at every sample) vs one
  torch.nn.LSTMCell step.

Usage: python bench/bench_lstm.py [--quick] [--threads N]   (--quick: 400 motions, a smoke run)

The machine's load average is printed with the numbers: on a shared 2-core host torch's threads
compete with other processes and times grow several-fold (not a property of the code).
"""

from __future__ import annotations

import os
import sys
import time

import torch

from hrc_cli.drivers.sim.worker import DEFAULT_SLOTS, SimulatedWorker
from hrc_cli.intent.lstm.data import from_motions, validate_dataset
from hrc_cli.intent.lstm.evaluate import evaluate
from hrc_cli.intent.lstm.stream import LstmIntentStream
from hrc_cli.intent.lstm.train import TrainParams, train

PAPER = {25: "(low, mostly slot 2)", 50: "> 60 %", 75: "> 94 %", 100: "~100 %"}


def main(argv: list[str]) -> int:
    quick = "--quick" in argv
    threads = int(argv[argv.index("--threads") + 1]) if "--threads" in argv else 1
    n = 400 if quick else 1200
    torch.set_num_threads(threads)
    print(f"load average before: {', '.join(f'{v:.1f}' for v in os.getloadavg())} on {os.cpu_count()} CPUs")
    worker = SimulatedWorker(DEFAULT_SLOTS, seed=0)
    ds = validate_dataset(from_motions(worker.dataset(n)), 4)
    rest, test = ds.split(100, seed=0)
    params = TrainParams(threads=threads, max_epochs=60 if quick else TrainParams().max_epochs)
    t0 = time.perf_counter()
    result = train(rest, params)
    seconds = time.perf_counter() - t0
    print(f"\nTraining the default OptiNet on {len(rest.episodes)} motions, {threads} CPU thread(s)")
    print(f"  {'epochs':>8} {'best epoch':>11} {'time (s)':>10} {'s/epoch':>8} {'budget (s)':>11}  stopped by")
    print(f"  {len(result.history):>8} {result.best_epoch:>11} {seconds:>10.1f} {seconds / max(len(result.history), 1):>8.2f}"
          f" {600:>11}  {result.stopped}")
    print(f"  load average after training: {', '.join(f'{v:.1f}' for v in os.getloadavg())}")

    ev = evaluate(result.model, test, test_stride=params.test_stride)
    print(f"\nAccuracy on {ev.n} held-out simulated motions (every {params.test_stride}th sample)")
    print(f"  {'observed':>9} {'hrc OptiNet':>12} {'issue bar':>10} {'paper OptiNet':>22}")
    bars = {25: "-", 50: ">= 65 %", 75: ">= 95 %", 100: ">= 99 %"}
    for s in (25, 50, 75, 100):
        print(f"  {s:>8}% {100 * ev.at(s):>11.0f}% {bars[s]:>10} {PAPER[s]:>22}")

    model = result.model
    stream = LstmIntentStream.from_model(model, stride=7)
    x = test.episodes[0].pos
    reps = 3000
    t0 = time.perf_counter()
    for i in range(reps):
        if i % len(x) == 0:
            stream.reset()
        stream.update(x[i % len(x)])
    ours = (time.perf_counter() - t0) / reps

    naive_reps = 300
    t0 = time.perf_counter()
    with torch.no_grad():
        for i in range(naive_reps):
            j = i % len(x)
            seq = torch.tensor(x[j % 7 :: 7][: j // 7 + 1][None], dtype=torch.float32)
            model.probabilities(seq)
    naive = (time.perf_counter() - t0) / naive_reps

    cell = torch.nn.LSTMCell(model.cfg.fc, model.cfg.hidden)
    cell.load_state_dict({k.replace("_l0", ""): v for k, v in model.lstm.state_dict().items()})
    h = (torch.zeros(1, model.cfg.hidden), torch.zeros(1, model.cfg.hidden))
    xt = torch.tensor(x[:1], dtype=torch.float32)
    t0 = time.perf_counter()
    with torch.no_grad():
        for _ in range(reps):
            f = model.features(xt)
            h = cell(f, h)
            torch.softmax(model.fc_out(h[0]), -1)
    torch_cell = (time.perf_counter() - t0) / reps
    print("\nStreaming inference per hand sample (30 Hz budget: 33 ms; issue bar: <= 1 ms)")
    print(f"  {'hrc numpy stream':>18} {'torch re-run prefix':>20} {'torch LSTMCell step':>20}")
    print(f"  {ours * 1e6:>15.1f} us {naive * 1e6:>17.1f} us {torch_cell * 1e6:>17.1f} us")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
