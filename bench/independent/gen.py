#!/usr/bin/env python3
"""gen.py SHAPE SEED NPOINTS NHIGHLIGHTS OUT.txt

Writes a vsi constraint file (docs/cli.md) for an analytic shape:
  domain  the shape's bounding box grown on every side by 25% of its longest side
  point   NPOINTS points exactly on the surface, uniform by area
  normal  NHIGHLIGHTS records 'normal O D N': a camera O uniform on a sphere of
          radius 3.5 x size (size = the largest half extent of the bounding box)
          about the box centre, a ray direction D aimed at a random surface
          point, and the true outward unit normal N at the ray's first hit
          (exact root finding along the ray, Newton-polished).  Rays whose
          first hit is grazing (|N.D| < 0.15) are redrawn.
"""
import math
import random
import sys

import shapes as S


def main(argv):
    if len(argv) != 6:
        sys.exit(__doc__)
    shape = S.get(argv[1])
    seed, npts, nhl, out = int(argv[2]), int(argv[3]), int(argv[4]), argv[5]
    rng = random.Random(seed * 1000003 + sum(map(ord, shape.name)))

    lo, hi = shape.bbox
    longest = max(hi[i] - lo[i] for i in range(3))
    m = 0.25 * longest
    dlo = tuple(lo[i] - m for i in range(3))
    dhi = tuple(hi[i] + m for i in range(3))

    pts = shape.sample_surface(npts, rng)

    c = shape.center()
    Rcam = 3.5 * shape.size()
    rays = []
    worst_f = 0.0
    while len(rays) < nhl:
        o = S.add(c, S.mul(S.random_unit(rng), Rcam))
        target = shape.sample_surface(1, rng)[0]
        d = S.unit(S.sub(target, o))
        hit = shape.first_hit(o, d)
        if hit is None:
            continue
        p, t = hit
        n = shape.normal(p)
        if -S.dot(n, d) < 0.15:
            continue
        worst_f = max(worst_f, abs(shape.f(p)))
        rays.append((o, d, n, p))

    g = lambda v: " ".join("%.12g" % x for x in v)
    with open(out, "w") as fh:
        fh.write("# %s seed %d: %d points, %d normal rays (gen.py, independent generator)\n"
                 % (shape.name, seed, npts, nhl))
        fh.write("# camera sphere radius %.6g about %s; max |f| at hits %.3g\n"
                 % (Rcam, g(c), worst_f))
        fh.write("domain %s  %s\n" % (g(dlo), g(dhi)))
        for p in pts:
            fh.write("point %s\n" % g(p))
        for o, d, n, p in rays:
            fh.write("normal %s  %s  %s   # hit %s\n" % (g(o), g(d), g(n), g(p)))


if __name__ == "__main__":
    main(sys.argv)
