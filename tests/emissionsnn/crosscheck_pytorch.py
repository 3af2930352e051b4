#!/usr/bin/python3
"""Replays dieselmpc's training in PyTorch and compares: reads our weights file with an independent
reader written from docs/emissionsnn.md, loads the initial weights into nn.Linear layers, trains
with torch.optim.SGD(momentum) + StepLR + nn.MSELoss on the same batches, and checks the final
parameters and per-epoch losses against ours. Exit 77 (ctest: skipped) when torch is missing.

Usage: crosscheck_pytorch.py DUMP_EXECUTABLE WORK_DIR"""
import os
import struct
import subprocess
import sys
import zlib

try:
    import torch
    from torch import nn
except ImportError:
    print("PyTorch not importable: skipped")
    sys.exit(77)


def read_weights(path):
    data = open(path, "rb").read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode().splitlines()
    assert header[0] == "dieselmpc-nn-weights 1", header[0]
    sizes, acts, payload = None, None, None
    for line in header[1:]:
        t = line.split()
        if not t or t[0].startswith("#"):
            continue
        if t[0] == "layers":
            sizes = [int(v) for v in t[1:]]
        elif t[0] == "activations":
            acts = t[1:]
        elif t[0] == "payload":
            assert t[1] == "float32le" and t[3] == "crc32"
            payload = (int(t[2]), int(t[4], 16))
    body = data[end:]
    assert len(body) == payload[0], "payload size"
    assert zlib.crc32(body) == payload[1], "payload CRC-32 (zlib)"
    layers, off = [], 0
    for i, o in zip(sizes[:-1], sizes[1:]):
        w = struct.unpack_from("<%df" % (o * i), body, off); off += 4 * o * i
        b = struct.unpack_from("<%df" % o, body, off); off += 4 * o
        layers.append((torch.tensor(w, dtype=torch.float32).reshape(o, i), torch.tensor(b, dtype=torch.float32)))
    assert off == len(body)
    return sizes, acts, layers


def main():
    exe, work = sys.argv[1], sys.argv[2]
    os.makedirs(work, exist_ok=True)
    subprocess.run([exe, work], check=True)
    torch.set_num_threads(1)
    sizes, acts, init = read_weights(os.path.join(work, "init.weights"))
    assert acts == ["relu", "relu", "linear"], acts
    mods = []
    for k, (w, b) in enumerate(init):
        lin = nn.Linear(w.shape[1], w.shape[0])
        bound = 1.0 / w.shape[1] ** 0.5
        # Our initialisation must lie inside nn.Linear's documented U(-1/sqrt(fan_in), 1/sqrt(fan_in)).
        assert w.abs().max() <= bound and b.abs().max() <= bound, "init bound"
        with torch.no_grad():
            lin.weight.copy_(w)
            lin.bias.copy_(b)
        mods.append(lin)
        if acts[k] == "relu":
            mods.append(nn.ReLU())
    net = nn.Sequential(*mods)
    rows = [[float(v) for v in line.split(",")] for line in open(os.path.join(work, "data.csv"))]
    data = torch.tensor(rows, dtype=torch.float32)
    x, y = data[:, :10], data[:, 10:]
    cfg, ours = {}, []
    for line in open(os.path.join(work, "config.txt")):
        t = line.split()
        if t[0] == "train_loss":
            ours.append(float(t[2]))
        else:
            cfg[t[0]] = float(t[1])
    orders = [[int(v) for v in line.split()] for line in open(os.path.join(work, "order.txt"))]
    opt = torch.optim.SGD(net.parameters(), lr=cfg["lr"], momentum=cfg["momentum"])
    sched = torch.optim.lr_scheduler.StepLR(opt, step_size=int(cfg["lr_step"]), gamma=cfg["lr_gamma"])
    loss_fn = nn.MSELoss()
    batch = int(cfg["batch"])
    theirs = []
    for order in orders:
        total = 0.0
        for s in range(0, len(order), batch):
            idx = torch.tensor(order[s:s + batch])
            opt.zero_grad()
            loss = loss_fn(net(x[idx]), y[idx])
            loss.backward()
            opt.step()
            total += loss.item() * len(idx)
        sched.step()
        theirs.append(total / len(order))
    _, _, final = read_weights(os.path.join(work, "final.weights"))
    worst = 0.0
    for k, (w, b) in enumerate(final):
        lin = net[2 * k]
        for mine, ref in ((w, lin.weight.detach()), (b, lin.bias.detach())):
            worst = max(worst, ((mine - ref).abs().max() / (ref.abs().max() + 1e-12)).item())
    print("per-epoch train loss (dieselmpc vs PyTorch):")
    for e, (a, b) in enumerate(zip(ours, theirs)):
        print(f"  epoch {e + 1}: {a:.7f} {b:.7f}")
    print(f"largest parameter difference relative to the layer's largest |parameter|: {worst:.2e}")
    ok = worst < 1e-4 and all(abs(a - b) <= 1e-4 * max(1.0, abs(b)) for a, b in zip(ours, theirs))
    print("OK" if ok else "MISMATCH")
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
