#!/usr/bin/env python3
"""mkmesh.py SHAPE LEVEL OUT.ply [OFFSET]

Test helper for score.py: writes a binary little-endian PLY triangle mesh of
the true surface of SHAPE, every vertex exactly on it (star shapes: a
subdivided icosahedron, LEVEL subdivisions, mapped radially; torus: a
(40*2^LEVEL/4) x (16*2^LEVEL/4) parameter grid), each vertex then moved by
OFFSET (world units, default 0) along the true outward normal.
"""
import math
import struct
import sys

import shapes as S


def icosphere(level):
    t = (1 + math.sqrt(5)) / 2
    V = [S.unit(v) for v in [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t),
                             (0, -1, -t), (0, 1, -t), (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]]
    F = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2),
         (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5),
         (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    for _ in range(level):
        cache, NF = {}, []
        def mid(i, j):
            k = (min(i, j), max(i, j))
            if k not in cache:
                V.append(S.unit(S.mul(S.add(V[i], V[j]), 0.5)))
                cache[k] = len(V) - 1
            return cache[k]
        for a, b, c in F:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            NF += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        F = NF
    return V, F


def main(argv):
    if len(argv) not in (4, 5):
        sys.exit(__doc__)
    shape = S.get(argv[1])
    level = int(argv[2])
    off = float(argv[4]) if len(argv) == 5 else 0.0
    if shape.star:
        U, F = icosphere(level)
        V = [shape.radial_point(u) for u in U]
    else:
        nu, nv = int(40 * 2 ** level / 4), int(16 * 2 ** level / 4)
        V = []
        for i in range(nu):
            for j in range(nv):
                u, v = 2 * math.pi * i / nu, 2 * math.pi * j / nv
                rho = shape.R + shape.rr * math.cos(v)
                V.append((rho * math.cos(u), rho * math.sin(u), shape.rr * math.sin(v)))
        F = []
        for i in range(nu):
            for j in range(nv):
                a, b = i * nv + j, ((i + 1) % nu) * nv + j
                c, d = ((i + 1) % nu) * nv + (j + 1) % nv, i * nv + (j + 1) % nv
                F += [(a, b, c), (a, c, d)]
    V = [S.add(p, S.mul(shape.normal(p), off)) for p in V]
    with open(argv[3], "wb") as fh:
        fh.write(("ply\nformat binary_little_endian 1.0\nelement vertex %d\nproperty float x\n"
                  "property float y\nproperty float z\nelement face %d\n"
                  "property list uchar int vertex_indices\nend_header\n" % (len(V), len(F))).encode())
        for p in V:
            fh.write(struct.pack("<3f", *p))
        for f in F:
            fh.write(struct.pack("<B3i", 3, *f))


if __name__ == "__main__":
    main(sys.argv)
