// Sampling, ray marching to the first zero crossing, and residuals.
#include "narrowband.hpp"

#include <openvdb/tools/Interpolation.h>

#include <algorithm>
#include <cmath>

namespace vsi {
namespace nb {

double sample(const FloatGrid &phi, const Vec3 &world) {
    ConstAccessor acc(phi.tree());
    const Vec3 ijk = world / phi.voxelSize()[0];
    return openvdb::tools::BoxSampler::sample(acc, ijk);
}

Vec3 gradient(const FloatGrid &phi, const Vec3 &world) {
    ConstAccessor acc(phi.tree());
    const double h = phi.voxelSize()[0];
    const Vec3 p = world / h;
    const Coord base(int(std::floor(p.x())), int(std::floor(p.y())), int(std::floor(p.z())));
    const Vec3 f = p - Vec3(base.x(), base.y(), base.z());
    Vec3 g(0.0);
    for (int c = 0; c < 8; ++c) {
        const Coord q = base.offsetBy(c & 1, (c >> 1) & 1, (c >> 2) & 1);
        const double w = ((c & 1) ? f.x() : 1 - f.x()) * (((c >> 1) & 1) ? f.y() : 1 - f.y()) *
                         (((c >> 2) & 1) ? f.z() : 1 - f.z());
        const Vec3 gc(acc.getValue(q.offsetBy(1, 0, 0)) - acc.getValue(q.offsetBy(-1, 0, 0)),
                      acc.getValue(q.offsetBy(0, 1, 0)) - acc.getValue(q.offsetBy(0, -1, 0)),
                      acc.getValue(q.offsetBy(0, 0, 1)) - acc.getValue(q.offsetBy(0, 0, -1)));
        g += w * gc;
    }
    return g / (2 * h);
}

namespace {
/// grad phi / |grad phi| at a world position (0 where the gradient is).
Vec3 unitGradient(const FloatGrid &phi, const Vec3 &world) {
    const Vec3 g = gradient(phi, world);
    const double gl = g.length();
    return gl > 0 ? g / gl : Vec3(0.0);
}
} // namespace

RayHit firstCrossing(const FloatGrid &phi, const Vec3 &o, const Vec3 &r,
                     const openvdb::BBoxd &box) {
    RayHit out;
    // Clip the ray to the box (slab method).
    double t0 = 0, t1 = std::numeric_limits<double>::max();
    for (int a = 0; a < 3; ++a) {
        if (std::fabs(r[a]) < 1e-300) {
            if (o[a] < box.min()[a] || o[a] > box.max()[a]) return out;
            continue;
        }
        double ta = (box.min()[a] - o[a]) / r[a], tb = (box.max()[a] - o[a]) / r[a];
        if (ta > tb) std::swap(ta, tb);
        t0 = std::max(t0, ta);
        t1 = std::min(t1, tb);
    }
    if (!(t0 < t1)) return out;
    ConstAccessor acc(phi.tree());
    const double h = phi.voxelSize()[0];
    auto f = [&](double t) { return openvdb::tools::BoxSampler::sample(acc, (o + t * r) / h); };
    // March: |phi| is (at most) the distance to the zero set on a signed
    // distance band; outside the band phi = +-background, also a bound.
    double t = t0, ft = f(t);
    if (ft == 0) {
        out.hit = true;
    } else {
        const double minStep = 0.5 * h;
        bool found = false;
        double ta = t, fa = ft;
        while (t < t1) {
            const double step = std::max(minStep, 0.8 * std::fabs(fa));
            const double tb = std::min(t1, ta + step);
            const double fb = f(tb);
            if ((fa < 0) != (fb < 0) || fb == 0) {
                // Bisection on the bracketing interval [ta, tb].
                double lo = ta, hi = tb, flo = fa;
                for (int it = 0; it < 40 && hi - lo > 1e-6 * h; ++it) {
                    const double mid = 0.5 * (lo + hi), fm = f(mid);
                    if ((fm < 0) == (flo < 0) && fm != 0) {
                        lo = mid;
                        flo = fm;
                    } else
                        hi = mid;
                }
                // Final linear interpolation inside the tiny bracket.
                const double fh = f(hi);
                t = (flo != fh) ? lo + (hi - lo) * flo / (flo - fh) : hi;
                found = true;
                break;
            }
            if (tb >= t1) break;
            ta = tb;
            fa = fb;
        }
        if (!found) return out;
        out.hit = true;
    }
    out.t = t;
    out.position = o + t * r;
    out.normal = unitGradient(phi, out.position);
    return out;
}

RayHit chordMiddle(const FloatGrid &phi, const Vec3 &o, const Vec3 &r, const openvdb::BBoxd &box,
                   RayHit *entry) {
    const RayHit in = firstCrossing(phi, o, r, box);
    if (entry) *entry = in;
    if (!in.hit) return in;
    // The exit: the next crossing, from a little inside (a chord shorter
    // than that is a tangency at the entry).
    const double h = phi.voxelSize()[0], d = 0.05 * h;
    double t = in.t + 0.5 * d;
    if (sample(phi, o + (in.t + d) * r) < 0) {
        const RayHit out = firstCrossing(phi, o + (in.t + d) * r, r, box);
        if (!out.hit) return RayHit(); // it does not leave the box
        t = in.t + 0.5 * (d + out.t);
    }
    RayHit mid;
    mid.hit = true;
    mid.t = t;
    mid.position = o + t * r;
    mid.normal = unitGradient(phi, mid.position);
    mid.phi = sample(phi, mid.position);
    return mid;
}

} // namespace nb
} // namespace vsi
