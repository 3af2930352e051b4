#!/usr/bin/python3
"""PyTorch side of the EmissionsNN benchmark: the same network, data sizes and loop as
bench_emissionsnn.cpp (10-1024-512-32-2 ReLU, linear output, SGD momentum 0.9, batch 40, 14000
training rows, validation forward on 3000 rows after the epoch).

Usage: bench_pytorch.py [--threads N] [--epochs N]   -> one JSON object on stdout.
Optional tooling: the project never needs PyTorch to build or test (Debian: python3-torch)."""
import argparse
import json
import statistics
import time

import torch
from torch import nn


def model():
    return nn.Sequential(nn.Linear(10, 1024), nn.ReLU(), nn.Linear(1024, 512), nn.ReLU(),
                         nn.Linear(512, 32), nn.ReLU(), nn.Linear(32, 2))


def data(n, gen):
    x = torch.randn(n, 10, generator=gen)
    y = torch.stack([torch.tanh(x[:, 0] + 0.5 * x[:, 1] * x[:, 2]) + 0.3 * x[:, 3],
                     torch.sin(x[:, 4]) - 0.2 * x[:, 5] ** 2 + 0.1 * x[:, 6]], dim=1)
    return x, y


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--epochs", type=int, default=1)
    ap.add_argument("--calls", type=int, default=3000)
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    torch.manual_seed(1)
    gen = torch.Generator().manual_seed(3)
    net = model()
    x, y = data(14000, gen)
    xv, yv = data(3000, gen)

    # Single-sample inference latency (what an FMU doStep would do).
    lat = []
    with torch.inference_mode():
        s = torch.zeros(1, 10)
        c0 = time.process_time()
        for i in range(a.calls):
            s[0, :] = torch.sin(torch.arange(10.0) + 0.01 * i)
            t0 = time.perf_counter()
            out = net(s)
            lat.append(time.perf_counter() - t0)
        inference_cpu = (time.process_time() - c0) / a.calls  # includes the input update
        _ = out[0, 0].item()
    lat.sort()

    opt = torch.optim.SGD(net.parameters(), lr=1e-4, momentum=0.9)
    sched = torch.optim.lr_scheduler.StepLR(opt, step_size=100, gamma=0.5)
    loss_fn = nn.MSELoss()

    def epoch_manual():
        perm = torch.randperm(x.shape[0])
        for k in range(0, x.shape[0], 40):
            idx = perm[k:k + 40]
            opt.zero_grad(set_to_none=True)
            loss = loss_fn(net(x[idx]), y[idx])
            loss.backward()
            opt.step()
        sched.step()
        with torch.no_grad():
            return loss_fn(net(xv), yv).item()

    loader = torch.utils.data.DataLoader(torch.utils.data.TensorDataset(x, y), batch_size=40, shuffle=True)

    def epoch_loader():
        for xb, yb in loader:
            opt.zero_grad(set_to_none=True)
            loss = loss_fn(net(xb), yb)
            loss.backward()
            opt.step()
        sched.step()
        with torch.no_grad():
            return loss_fn(net(xv), yv).item()

    def timed(fn):
        ts, cs = [], []
        for _ in range(a.epochs):
            t0, c0 = time.perf_counter(), time.process_time()
            fn()
            ts.append(time.perf_counter() - t0)
            cs.append(time.process_time() - c0)
        return statistics.median(ts), statistics.median(cs)

    cfg = torch.__config__.show()
    blas = [tok.rstrip(",") for tok in cfg.split() if tok.startswith(("BLAS_INFO=", "LAPACK_INFO=", "USE_MKLDNN="))]
    em, el = timed(epoch_manual), timed(epoch_loader)
    print(json.dumps({
        "torch": torch.__version__,
        "threads": torch.get_num_threads(),
        "blas": blas,
        "cpu_capability": torch.backends.cpu.get_cpu_capability() if hasattr(torch.backends, "cpu") else "",
        "inference_median_us": 1e6 * lat[len(lat) // 2],
        "inference_p10_us": 1e6 * lat[len(lat) // 10],
        "inference_cpu_us": 1e6 * inference_cpu,
        "epoch_manual_s": em[0], "epoch_manual_cpu_s": em[1],
        "epoch_dataloader_s": el[0], "epoch_dataloader_cpu_s": el[1],
    }))


if __name__ == "__main__":
    main()
