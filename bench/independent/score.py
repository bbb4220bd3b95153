#!/usr/bin/env python3
"""score.py SHAPE MESH.ply VOXEL_SIZE [--samples N] [--verbose]

Scores a triangle mesh against the analytic SHAPE (see shapes.py) and prints
  {"rms_voxels": ..., "coverage": ..., "vertices": ...}
rms_voxels  root mean square, over the mesh vertices, of the exact distance from
            each vertex to the true surface (closest-point projection onto the
            implicit surface: Newton onto f = 0, then tangent steps until p - q
            is normal), divided by VOXEL_SIZE.
coverage    fraction of N (default 20000) true-surface points, uniform by area
            (fixed seed), whose exact point-to-triangle distance to the mesh
            is at most 1% of the shape's bounding-box diagonal.
Reads ASCII, binary_little_endian and binary_big_endian PLY (triangles or
polygons, fan-triangulated).  --verbose also prints mean signed distance, max
distance and the threshold to stderr.
"""
import json
import math
import random
import struct
import sys

import shapes as S

PLY_TYPES = {
    "char": "b", "int8": "b", "uchar": "B", "uint8": "B",
    "short": "h", "int16": "h", "ushort": "H", "uint16": "H",
    "int": "i", "int32": "i", "uint": "I", "uint32": "I",
    "float": "f", "float32": "f", "double": "d", "float64": "d",
}


def read_ply(path):
    with open(path, "rb") as fh:
        data = fh.read()
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or end < 0:
        raise SystemExit("%s: not a PLY file" % path)
    nl = data.find(b"\n", end)
    header = data[:nl].decode("ascii").replace("\r", "").split("\n")
    body = data[nl + 1:]
    fmt = None
    elements = []  # (name, count, [props]) ; prop = (name, type) or (name, 'list', ctype, itype)
    for line in header:
        w = line.split()
        if not w:
            continue
        if w[0] == "format":
            fmt = w[1]
        elif w[0] == "element":
            elements.append((w[1], int(w[2]), []))
        elif w[0] == "property":
            if w[1] == "list":
                elements[-1][2].append((w[4], "list", w[2], w[3]))
            else:
                elements[-1][2].append((w[2], w[1]))
    verts, faces = [], []
    if fmt == "ascii":
        tok = body.decode("ascii").split()
        pos = 0
        for name, count, props in elements:
            for _ in range(count):
                rec = {}
                for pr in props:
                    if pr[1] == "list":
                        k = int(tok[pos]); pos += 1
                        rec[pr[0]] = [int(x) for x in tok[pos:pos + k]]; pos += k
                    else:
                        rec[pr[0]] = float(tok[pos]); pos += 1
                if name == "vertex":
                    verts.append((rec["x"], rec["y"], rec["z"]))
                elif name == "face":
                    faces.append(rec.get("vertex_indices", rec.get("vertex_index")))
    elif fmt in ("binary_little_endian", "binary_big_endian"):
        e = "<" if fmt == "binary_little_endian" else ">"
        off = 0
        for name, count, props in elements:
            if all(pr[1] != "list" for pr in props):
                st = struct.Struct(e + "".join(PLY_TYPES[pr[1]] for pr in props))
                names = [pr[0] for pr in props]
                ix, iy, iz = (names.index(c) for c in "xyz") if name == "vertex" else (0, 0, 0)
                chunk = body[off:off + st.size * count]
                off += st.size * count
                if name == "vertex":
                    verts = [(r[ix], r[iy], r[iz]) for r in st.iter_unpack(chunk)]
            else:
                for _ in range(count):
                    for pr in props:
                        if pr[1] == "list":
                            cs = struct.Struct(e + PLY_TYPES[pr[2]])
                            k = cs.unpack_from(body, off)[0]; off += cs.size
                            ist = struct.Struct(e + PLY_TYPES[pr[3]] * k)
                            vals = ist.unpack_from(body, off); off += ist.size
                            if name == "face" and pr[0] in ("vertex_indices", "vertex_index"):
                                faces.append(vals)
                        else:
                            off += struct.calcsize(PLY_TYPES[pr[1]])
    else:
        raise SystemExit("%s: unknown PLY format %r" % (path, fmt))
    tris = []
    for f in faces:
        for i in range(1, len(f) - 1):
            tris.append((f[0], f[i], f[i + 1]))
    return verts, tris


def closest_on_triangle(p, a, b, c):
    """Squared distance from p to triangle abc (Ericson, Real-Time Collision Detection)."""
    ab = S.sub(b, a); ac = S.sub(c, a); ap = S.sub(p, a)
    d1 = S.dot(ab, ap); d2 = S.dot(ac, ap)
    if d1 <= 0 and d2 <= 0:
        q = a
    else:
        bp = S.sub(p, b); d3 = S.dot(ab, bp); d4 = S.dot(ac, bp)
        if d3 >= 0 and d4 <= d3:
            q = b
        else:
            vc = d1 * d4 - d3 * d2
            if vc <= 0 and d1 >= 0 and d3 <= 0:
                q = S.add(a, S.mul(ab, d1 / (d1 - d3)))
            else:
                cp = S.sub(p, c); d5 = S.dot(ab, cp); d6 = S.dot(ac, cp)
                if d6 >= 0 and d5 <= d6:
                    q = c
                else:
                    vb = d5 * d2 - d1 * d6
                    if vb <= 0 and d2 >= 0 and d6 <= 0:
                        q = S.add(a, S.mul(ac, d2 / (d2 - d6)))
                    else:
                        va = d3 * d6 - d5 * d4
                        if va <= 0 and (d4 - d3) >= 0 and (d5 - d6) >= 0:
                            q = S.add(b, S.mul(S.sub(c, b), (d4 - d3) / ((d4 - d3) + (d5 - d6))))
                        else:
                            den = 1.0 / (va + vb + vc)
                            v = vb * den; w = vc * den
                            q = S.add(a, S.add(S.mul(ab, v), S.mul(ac, w)))
    d = S.sub(p, q)
    return S.dot(d, d)


def initial_guess(shape, p):
    if shape.star:
        L = S.norm(p)
        u = S.mul(p, 1.0 / L) if L > 0 else (1.0, 0.0, 0.0)
        return shape.radial_point(u)
    return shape.closest_point(p)  # torus: exact already


def vertex_distances(shape, verts):
    out = []
    for p in verts:
        q = shape.closest_point(p, initial_guess(shape, p))
        d = S.norm(S.sub(p, q))
        out.append(d if shape.f(p) >= 0 else -d)
    return out


def coverage(shape, verts, tris, thr, nsamp):
    if not tris:
        return 0.0
    rng = random.Random(987654321)
    samples = shape.sample_surface(nsamp, rng)
    thr2 = thr * thr
    inv = 1.0 / thr
    vgrid = {}
    used = {i for t in tris for i in t}   # only vertices of some triangle
    for v in (verts[i] for i in used):
        key = (math.floor(v[0] * inv), math.floor(v[1] * inv), math.floor(v[2] * inv))
        vgrid.setdefault(key, []).append(v)
    # triangle grid, cell size cs >= thr
    edge = 0.0
    for t in tris[:2000]:
        edge = max(edge, S.norm(S.sub(verts[t[0]], verts[t[1]])))
    cs = max(thr, edge)
    ics = 1.0 / cs
    tgrid = {}
    for t in tris:
        a, b, c = verts[t[0]], verts[t[1]], verts[t[2]]
        lo = [math.floor(min(a[k], b[k], c[k]) * ics) for k in range(3)]
        hi = [math.floor(max(a[k], b[k], c[k]) * ics) for k in range(3)]
        for i in range(lo[0], hi[0] + 1):
            for j in range(lo[1], hi[1] + 1):
                for k in range(lo[2], hi[2] + 1):
                    tgrid.setdefault((i, j, k), []).append((a, b, c))
    covered = 0
    for p in samples:
        kx, ky, kz = (math.floor(p[0] * inv), math.floor(p[1] * inv), math.floor(p[2] * inv))
        hit = False
        for i in (kx - 1, kx, kx + 1):
            for j in (ky - 1, ky, ky + 1):
                for k in (kz - 1, kz, kz + 1):
                    for v in vgrid.get((i, j, k), ()):
                        dx = v[0] - p[0]; dy = v[1] - p[1]; dz = v[2] - p[2]
                        if dx * dx + dy * dy + dz * dz <= thr2:
                            hit = True
                            break
                    if hit: break
                if hit: break
            if hit: break
        if not hit:
            lo = [math.floor((p[k] - thr) * ics) for k in range(3)]
            hi = [math.floor((p[k] + thr) * ics) for k in range(3)]
            seen = set()
            for i in range(lo[0], hi[0] + 1):
                for j in range(lo[1], hi[1] + 1):
                    for k in range(lo[2], hi[2] + 1):
                        for tri in tgrid.get((i, j, k), ()):
                            if id(tri) in seen:
                                continue
                            seen.add(id(tri))
                            if closest_on_triangle(p, *tri) <= thr2:
                                hit = True
                                break
                        if hit: break
                    if hit: break
                if hit: break
        covered += hit
    return covered / len(samples)


def main(argv):
    args, verbose, nsamp = [], False, 20000
    it = iter(argv[1:])
    for a in it:
        if a == "--verbose":
            verbose = True
        elif a == "--samples":
            nsamp = int(next(it))
        else:
            args.append(a)
    if len(args) != 3:
        sys.exit(__doc__)
    shape = S.get(args[0])
    verts, tris = read_ply(args[1])
    h = float(args[2])
    thr = 0.01 * shape.diagonal()
    if verts:
        d = vertex_distances(shape, verts)
        rms = math.sqrt(sum(x * x for x in d) / len(d)) / h
    else:
        d, rms = [], None
    cov = coverage(shape, verts, tris, thr, nsamp)
    if verbose and d:
        sys.stderr.write("mean signed %.4g vox, max |d| %.4g vox, threshold %.4g (%.3g vox), %d triangles\n"
                         % (sum(d) / len(d) / h, max(abs(x) for x in d) / h, thr, thr / h, len(tris)))
    print(json.dumps({"rms_voxels": None if rms is None else round(rms, 5),
                      "coverage": round(cov, 5), "vertices": len(verts)}))


if __name__ == "__main__":
    main(sys.argv)
