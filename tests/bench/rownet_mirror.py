#!/usr/bin/env python3
"""Writes the mirror image of a rownet weight file: the net that sees the image flipped left to right and flips
its answer back, net_m(x) = flip(net(flip(x))), as weights of the same architecture (session 20; context
nets, RWN5 and RWN6, since session 35).

    python3 tests/bench/rownet_mirror.py IN.bin OUT.bin

Running IN and OUT together (`rowpilot detect --rownet IN.bin --rownet OUT.bin`) is test-time flip
augmentation through the shipped ensemble code, with no change to rownet.rs. How: the 3 × 3 kernels are
flipped along x; the first 1 × 1 layer's input channels and the last layer's output channels are permuted,
because pixel (un)shuffle puts the two columns of each 2 × 2 block in different channels. The script checks
the identity on a random input (to float rounding) before it writes. Needs numpy and torch.
"""
import copy
import os
import sys

import torch

sys.path.insert(0, os.path.dirname(__file__))
from rownet_vs_torch import load  # noqa: E402
from train_rownet import write_net  # noqa: E402


def mirror(net):
    m = copy.deepcopy(net)
    # pixel_unshuffle(x, 2) puts x[c, 2h + i, 2w + j] in channel 4c + 2i + j; a flip swaps j.
    p_in = [4 * c + 2 * i + (1 - j) for c in range(3) for i in range(2) for j in range(2)]
    p_out = [2 * i + (1 - j) for i in range(2) for j in range(2)]
    with torch.no_grad():
        m.p1.weight[:] = net.p1.weight[:, p_in]
        for a, b in [(m.c2.dw, net.c2.dw), (m.c3, net.c3), (m.c4, net.c4), (m.c5, net.c5), (m.c6, net.c6),
                     (m.c7, net.c7), (m.c8.dw, net.c8.dw)]:
            a.weight[:] = b.weight.flip(-1)
        for a, b in zip(m.ctx, net.ctx):
            a.weight[:] = b.weight.flip(-1)
        m.out.weight[:] = net.out.weight[p_out]
        m.out.bias[:] = net.out.bias[p_out]
    return m


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    src, dst = sys.argv[1], sys.argv[2]
    net = load(src)
    if net.normalise or net.coords or net.fine:
        sys.exit(f"{src}: an RWN2, RWN3 or RWN4 net; only RWN1, RWN5 and RWN6 nets are mirrored (their input is "
                 "the cell colours alone, in 4 px cells)")
    m = mirror(net)
    torch.manual_seed(0)
    x = torch.rand(1, 3, 128, 128) - 0.5
    with torch.no_grad():
        d = (m(x) - net(x.flip(-1)).flip(-1)).abs().max().item()
    print(f"max |net_m(x) - flip(net(flip(x)))| = {d:.2e} (logits)")
    if d > 1e-4:
        sys.exit("the mirrored net does not match: not written")
    write_net(dst, {0: b"RWN1", 2: b"RWN5", 4: b"RWN6"}[net.context], m)
    print("wrote", dst)


if __name__ == "__main__":
    main()
