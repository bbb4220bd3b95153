"""Analytic closed test shapes for vsi (pure Python, no numpy).

Each shape has an implicit function f (negative inside, positive outside,
zero on the surface), its analytic gradient, a bounding box, a uniform-by-area
surface sampler, exact first-hit ray intersection and an accurate closest-point
projection (used for distances).
"""
import math
import random

# ---------------------------------------------------------------- vectors

def add(a, b): return (a[0] + b[0], a[1] + b[1], a[2] + b[2])
def sub(a, b): return (a[0] - b[0], a[1] - b[1], a[2] - b[2])
def mul(a, s): return (a[0] * s, a[1] * s, a[2] * s)
def dot(a, b): return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
def norm(a): return math.sqrt(dot(a, a))
def unit(a):
    n = norm(a)
    return (a[0] / n, a[1] / n, a[2] / n)


def random_unit(rng):
    while True:
        v = (rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1))
        n2 = dot(v, v)
        if 1e-6 < n2 <= 1.0:
            return mul(v, 1.0 / math.sqrt(n2))


# ---------------------------------------------------------------- base class

class Shape:
    name = None
    bbox = None          # ((minx,miny,minz),(maxx,maxy,maxz)), exact or tight
    star = True          # star-shaped about the origin (radial sampler)

    def f(self, p): raise NotImplementedError
    def grad(self, p): raise NotImplementedError

    def normal(self, p):
        return unit(self.grad(p))

    # size: largest half extent of the bounding box
    def size(self):
        lo, hi = self.bbox
        return max((hi[i] - lo[i]) / 2 for i in range(3))

    def center(self):
        lo, hi = self.bbox
        return tuple((hi[i] + lo[i]) / 2 for i in range(3))

    def diagonal(self):
        lo, hi = self.bbox
        return norm(sub(hi, lo))

    # -- Newton projection of a point near the surface onto f = 0 (along grad)
    def newton_to_surface(self, p, iters=30):
        for _ in range(iters):
            fv = self.f(p)
            g = self.grad(p)
            g2 = dot(g, g)
            if g2 == 0:
                break
            step = fv / g2
            p = sub(p, mul(g, step))
            if abs(step) * math.sqrt(g2) < 1e-14:
                break
        return p

    # -- radial surface point for star shapes (bisection then Newton polish)
    def radial_point(self, u):
        lo, hi = 0.0, 4.0 * self.size() + 1.0
        # f(0) < 0 (origin inside), f(hi u) > 0
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if self.f(mul(u, mid)) < 0:
                lo = mid
            else:
                hi = mid
        t = 0.5 * (lo + hi)
        # Newton polish along the ray (1D)
        for _ in range(5):
            p = mul(u, t)
            d = dot(self.grad(p), u)
            if d == 0:
                break
            dt = self.f(p) / d
            t -= dt
            if abs(dt) < 1e-15:
                break
        return mul(u, t)

    # -- area-weighted sample proposal: returns (point, weight)
    def _proposal(self, rng):
        u = random_unit(rng)
        p = self.radial_point(u)
        n = self.normal(p)
        r = norm(p)
        # dA = r^2 / (n . u) dOmega
        return p, r * r / max(dot(n, u), 1e-9)

    def sample_surface(self, n, rng):
        """n points uniform by area on the surface (rejection sampling)."""
        # pilot to bound the weight
        wmax = getattr(self, "_wmax", None)
        if wmax is None:
            wmax = 0.0
            prng = random.Random(12345)
            for _ in range(4000):
                wmax = max(wmax, self._proposal(prng)[1])
            wmax *= 1.25
            self._wmax = wmax
        out = []
        while len(out) < n:
            p, w = self._proposal(rng)
            if w > wmax:  # should not happen; keep the sampler honest
                raise RuntimeError("rejection bound exceeded (%g > %g)" % (w, wmax))
            if rng.random() * wmax < w:
                out.append(p)
        return out

    # -- exact first hit of the ray o + t d (t > 0), or None
    def first_hit(self, o, d, tmax=None):
        d = unit(d)
        c = self.center()
        R = 0.5 * self.diagonal() * 1.01
        # clip the ray to the bounding sphere
        oc = sub(o, c)
        b = dot(oc, d)
        disc = b * b - (dot(oc, oc) - R * R)
        if disc <= 0:
            return None
        sq = math.sqrt(disc)
        t0, t1 = max(-b - sq, 0.0), -b + sq
        if t1 <= 0:
            return None
        # march with a fine step and watch for a sign change of f
        step = self.size() * 1e-3
        t = t0
        fa = self.f(add(o, mul(d, t)))
        if fa <= 0:
            raise RuntimeError("ray origin inside the shape")
        while t < t1:
            tb = min(t + step, t1)
            fb = self.f(add(o, mul(d, tb)))
            if fb <= 0:
                a, b2 = t, tb
                for _ in range(80):  # bisection
                    m = 0.5 * (a + b2)
                    if self.f(add(o, mul(d, m))) > 0:
                        a = m
                    else:
                        b2 = m
                tt = 0.5 * (a + b2)
                for _ in range(6):  # Newton polish along the ray
                    p = add(o, mul(d, tt))
                    dd = dot(self.grad(p), d)
                    if dd == 0:
                        break
                    dt = self.f(p) / dd
                    if abs(dt) > step:
                        break
                    tt -= dt
                    if abs(dt) < 1e-15:
                        break
                return add(o, mul(d, tt)), tt
            t = tb
        return None

    # -- closest point on the surface to p, starting from the surface point q0
    def closest_point(self, p, q0, iters=100):
        q = self.newton_to_surface(q0)
        best = norm(sub(p, q))
        for _ in range(iters):
            n = self.normal(q)
            v = sub(p, q)
            tang = sub(v, mul(n, dot(v, n)))
            tl = norm(tang)
            if tl < 1e-13:
                break
            s = 1.0
            while s > 1e-6:
                qn = self.newton_to_surface(add(q, mul(tang, s)))
                dn = norm(sub(p, qn))
                if dn <= best:
                    break
                s *= 0.5
            else:
                break
            moved = norm(sub(qn, q))
            q, best = qn, dn
            if moved < 1e-13:
                break
        return q

    def signed_distance(self, p, q0):
        q = self.closest_point(p, q0)
        d = norm(sub(p, q))
        return d if self.f(p) >= 0 else -d


# ---------------------------------------------------------------- shapes

class PowerEllipsoid(Shape):
    """|x/a|^k + |y/b|^k + |z/c|^k = 1 (k even: 2 an ellipsoid, 4 a superellipsoid)."""

    def __init__(self, name, axes, k):
        self.name, self.axes, self.k = name, axes, k
        self.bbox = (tuple(-x for x in axes), tuple(axes))

    def f(self, p):
        return sum((p[i] / self.axes[i]) ** self.k for i in range(3)) - 1.0

    def grad(self, p):
        k = self.k
        return tuple(k * p[i] ** (k - 1) / self.axes[i] ** k for i in range(3))


class RadialShape(Shape):
    """|p| = r(p/|p|) with r a smooth polynomial function of the unit vector u.
    f(p) = |p| - r(u); grad f = u - (I - u u^T) grad_u r / |p|."""

    def r(self, u): raise NotImplementedError
    def gr(self, u): raise NotImplementedError

    def f(self, p):
        L = norm(p)
        if L == 0:
            return -self.r((1.0, 0.0, 0.0))
        return L - self.r(mul(p, 1.0 / L))

    def grad(self, p):
        L = norm(p)
        u = mul(p, 1.0 / L)
        g = self.gr(u)
        gt = sub(g, mul(u, dot(g, u)))
        return sub(u, mul(gt, 1.0 / L))

    # exact radial point: no root finding needed
    def radial_point(self, u):
        return mul(u, self.r(u))


class Peanut(RadialShape):
    """r(theta) = 1 + 0.35 cos(2 theta), theta the angle from the x axis
    (cos 2theta = 2 ux^2 - 1): two lobes on the x axis with a concave waist."""
    name = "peanut"
    k = 0.35
    # x extent exact (1.35); y, z extent max_theta r sin(theta), by dense 1D scan
    _ymax = max((1 + 0.35 * math.cos(2 * t)) * math.sin(t)
                for t in [i * math.pi / 200000 for i in range(200001)])
    bbox = ((-1.35, -_ymax, -_ymax), (1.35, _ymax, _ymax))

    def r(self, u):
        return 1.0 + self.k * (2 * u[0] * u[0] - 1.0)

    def gr(self, u):
        return (4 * self.k * u[0], 0.0, 0.0)


class Bumpy(RadialShape):
    """r(u) = 1 + 0.08 cos(3 theta) + 0.08 sin^3(theta) cos(3 phi)
       = 1 + 0.08 (4 uz^3 - 3 uz) + 0.08 (ux^3 - 3 ux uy^2)
    (theta, phi the polar and azimuthal angles about z): a sphere with gentle,
    smooth bumps (two spherical-harmonic-like terms of degree 3)."""
    name = "bumpy"
    A = 0.08
    bbox = None  # filled below by a dense scan

    def r(self, u):
        x, y, z = u
        return 1.0 + self.A * (4 * z ** 3 - 3 * z) + self.A * (x ** 3 - 3 * x * y * y)

    def gr(self, u):
        x, y, z = u
        return (self.A * (3 * x * x - 3 * y * y), self.A * (-6 * x * y),
                self.A * (12 * z * z - 3))


def _bumpy_bbox():
    # dense scan of directions (Fibonacci sphere) then local refinement
    s = Bumpy()
    N = 40000
    lo = [1e9] * 3
    hi = [-1e9] * 3
    ga = math.pi * (3 - math.sqrt(5))
    best = [None] * 6
    for i in range(N):
        z = 1 - 2 * (i + 0.5) / N
        rr = math.sqrt(1 - z * z)
        u = (rr * math.cos(ga * i), rr * math.sin(ga * i), z)
        p = s.radial_point(u)
        for k in range(3):
            if p[k] < lo[k]:
                lo[k] = p[k]
            if p[k] > hi[k]:
                hi[k] = p[k]
    # the scan spacing is ~0.018 rad: the extent is low by < ~2e-4; pad it
    pad = 1e-3
    return (tuple(v - pad for v in lo), tuple(v + pad for v in hi))


class Torus(Shape):
    """Torus about z: major radius R = 1, minor radius r = 0.4.
    f is the exact signed distance sqrt((rho - R)^2 + z^2) - r."""
    name = "torus"
    R, rr = 1.0, 0.4
    bbox = ((-1.4, -1.4, -0.4), (1.4, 1.4, 0.4))
    star = False

    def f(self, p):
        rho = math.hypot(p[0], p[1])
        return math.hypot(rho - self.R, p[2]) - self.rr

    def grad(self, p):
        rho = math.hypot(p[0], p[1])
        q = math.hypot(rho - self.R, p[2])
        if rho == 0 or q == 0:
            return (0.0, 0.0, 1.0)
        dr = (rho - self.R) / q
        return (dr * p[0] / rho, dr * p[1] / rho, p[2] / q)

    def sample_surface(self, n, rng):
        out = []
        while len(out) < n:
            u = rng.uniform(0, 2 * math.pi)
            v = rng.uniform(0, 2 * math.pi)
            # area element (R + r cos v) r du dv
            if rng.random() * (self.R + self.rr) < self.R + self.rr * math.cos(v):
                rho = self.R + self.rr * math.cos(v)
                out.append((rho * math.cos(u), rho * math.sin(u), self.rr * math.sin(v)))
        return out

    # exact closest point
    def closest_point(self, p, q0=None, iters=0):
        rho = math.hypot(p[0], p[1])
        if rho == 0:
            cu, su = 1.0, 0.0
        else:
            cu, su = p[0] / rho, p[1] / rho
        c = (self.R * cu, self.R * su, 0.0)
        v = sub(p, c)
        L = norm(v)
        if L == 0:
            v, L = (cu, su, 0.0), 1.0
        return add(c, mul(v, self.rr / L))


SHAPES = {
    "superellipsoid": lambda: PowerEllipsoid("superellipsoid", (1.0, 0.8, 0.6), 4),
    "peanut": Peanut,
    "flatellipsoid": lambda: PowerEllipsoid("flatellipsoid", (1.3, 0.9, 0.35), 2),
    "bumpy": Bumpy,
    "torus": Torus,
}


def get(name):
    if name not in SHAPES:
        raise SystemExit("unknown shape %r (one of %s)" % (name, ", ".join(SHAPES)))
    cls = SHAPES[name]
    if getattr(cls, "bbox", False) is None:
        cls.bbox = _bumpy_bbox()
    return cls()
