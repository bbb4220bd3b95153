// Highlights and apparent contours of an analytic shape (see observe.hpp).
#include "observe.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace vsi_acc {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Tangential part of the bisector at a surface point: zero at a highlight.
V3 misalignment(const Shape &s, const V3 &y, const V3 &camera, const Light &light) {
    const V3 n = s.normal(y), h = halfway(y, camera, light);
    return h - h.dot(n) * n;
}

// Newton's method on the tangential misalignment, in the tangent chart
// y(a, b) = closest(x + a t1 + b t2) rebuilt at every iterate; the Jacobian
// by central differences, the step halved until the misalignment falls.
bool refine(const Shape &s, const V3 &camera, const Light &light, V3 x, V3 &out, double &res) {
    const double size = s.size(), e = 1e-6 * size;
    double m = misalignment(s, x, camera, light).length();
    for (int it = 0; it < 80 && m > 1e-15; ++it) {
        V3 t1, t2;
        tangentFrame(s.normal(x), t1, t2);
        auto R = [&](double a, double b) {
            const V3 g = misalignment(s, s.closest(x + a * t1 + b * t2), camera, light);
            return std::make_pair(g.dot(t1), g.dot(t2));
        };
        const auto r0 = R(0, 0), ra = R(e, 0), rb = R(-e, 0), rc = R(0, e), rd = R(0, -e);
        const double j00 = (ra.first - rb.first) / (2 * e), j01 = (rc.first - rd.first) / (2 * e);
        const double j10 = (ra.second - rb.second) / (2 * e), j11 = (rc.second - rd.second) / (2 * e);
        const double det = j00 * j11 - j01 * j10;
        if (!(std::fabs(det) > 1e-300)) break;
        double da = -(j11 * r0.first - j01 * r0.second) / det;
        double db = -(-j10 * r0.first + j00 * r0.second) / det;
        const double len = std::hypot(da, db), cap = 0.2 * size;
        if (len > cap) da *= cap / len, db *= cap / len;
        bool accepted = false;
        for (int k = 0; k < 40; ++k) {
            const V3 y = s.closest(x + da * t1 + db * t2);
            const double my = misalignment(s, y, camera, light).length();
            if (my < m) {
                x = y;
                m = my;
                accepted = true;
                break;
            }
            da *= 0.5;
            db *= 0.5;
        }
        if (!accepted) break;
    }
    out = x;
    res = std::asin(std::min(1.0, m));
    return m < 1e-11;
}

} // namespace

V3 halfway(const V3 &y, const V3 &camera, const Light &light) {
    const V3 v = (camera - y).unitSafe();
    return light.flash ? v : (v + light.dir).unitSafe();
}

bool visible(const Shape &s, const V3 &camera, const V3 &x) {
    const V3 d = x - camera;
    double t;
    if (!s.intersect(camera, d, 0.0, t)) return false;
    return (camera + t * d - x).length() < 1e-7 * s.size();
}

std::vector<Highlight> findHighlights(const Shape &s, const V3 &camera, const Light &light,
                                      double maxIncidenceDeg) {
    // Seeds: local minima of 1 - n.h on a parameter grid, where the surface
    // faces both the camera and the light.
    const int nu = 96, nv = 192;
    const bool pu = s.periodicU(), pv = s.periodicV();
    auto uAt = [&](int i) { return pu ? double(i) / nu : (s.closed() ? (i + 0.5) / nu : double(i) / (nu - 1)); };
    auto vAt = [&](int j) { return pv ? double(j) / nv : double(j) / (nv - 1); };
    const double inf = std::numeric_limits<double>::infinity();
    std::vector<double> m(size_t(nu) * nv, inf);
    std::vector<V3> pts(m.size());
    for (int i = 0; i < nu; ++i)
        for (int j = 0; j < nv; ++j) {
            const V3 x = s.param(uAt(i), vAt(j));
            const V3 n = s.normal(x), v = (camera - x).unitSafe();
            const V3 l = light.flash ? v : light.dir;
            pts[size_t(i) * nv + j] = x;
            if (n.dot(v) > 0 && n.dot(l) > 0) m[size_t(i) * nv + j] = 1 - n.dot(halfway(x, camera, light));
        }
    std::vector<V3> roots;
    std::vector<Highlight> out;
    const double size = s.size();
    for (int i = 0; i < nu; ++i)
        for (int j = 0; j < nv; ++j) {
            const double c = m[size_t(i) * nv + j];
            if (!(c < 0.5)) continue;
            bool isMin = true;
            for (int di = -1; di <= 1 && isMin; ++di)
                for (int dj = -1; dj <= 1 && isMin; ++dj) {
                    if (!di && !dj) continue;
                    int a = i + di, b = j + dj;
                    if (pu) a = (a + nu) % nu;
                    if (pv) b = (b + nv) % nv;
                    if (a < 0 || a >= nu || b < 0 || b >= nv) continue;
                    const double o = m[size_t(a) * nv + b];
                    // strict on one side so a flat pair yields one seed
                    if (o < c || (o == c && (di < 0 || (di == 0 && dj < 0)))) isMin = false;
                }
            if (!isMin) continue;
            V3 x;
            double res;
            if (!refine(s, camera, light, pts[size_t(i) * nv + j], x, res)) continue;
            bool dup = false;
            for (const V3 &r : roots)
                if ((r - x).length() < 1e-6 * size) dup = true;
            if (dup) continue;
            roots.push_back(x);
            const V3 n = s.normal(x), v = (camera - x).unitSafe();
            const V3 l = light.flash ? v : light.dir;
            if (!(n.dot(v) > 0 && n.dot(l) > 0) || !s.inPatch(x)) continue;
            const double inc = std::acos(std::min(1.0, n.dot(v))) * 180 / kPi;
            if (inc > maxIncidenceDeg) continue;
            if (!visible(s, camera, x)) continue;
            if (!light.flash) { // the sun's shadow
                double t;
                if (s.intersect(x + 1e-9 * size * n, light.dir, 1e-9 * size, t)) continue;
            }
            out.push_back(Highlight{x, n, res, inc});
        }
    return out;
}

bool findContour(const Shape &s, const V3 &camera, double theta, ContourPoint &out) {
    V3 lo, hi;
    s.bounds(lo, hi);
    const V3 c = s.centre();
    const double rho = 0.5 * (hi - lo).length(), D = (c - camera).length();
    if (!(D > rho)) return false;
    const V3 a = (c - camera) / D;
    V3 u, w;
    tangentFrame(a, u, w);
    const V3 e = std::cos(theta) * u + std::sin(theta) * w;
    auto dir = [&](double beta) { return std::cos(beta) * a + std::sin(beta) * e; };
    auto hits = [&](double beta, double *t) {
        double tt;
        const bool h = s.intersect(camera, dir(beta), 0.0, tt);
        if (t) *t = tt;
        return h;
    };
    // From outside the bounding sphere's cone inwards, to the first hit,
    // then bisection between the last miss and the hit.
    double bMiss = std::asin(rho / D) + 1e-3, bHit = -1;
    const int steps = 2000;
    for (int k = 1; k <= steps; ++k) {
        const double b = bMiss * (1 - double(k) / steps);
        if (hits(b, nullptr)) {
            bHit = b;
            break;
        }
        bMiss = b;
    }
    if (bHit < 0) return false;
    for (int k = 0; k < 200 && bMiss - bHit > 1e-15; ++k) {
        const double b = 0.5 * (bMiss + bHit);
        (hits(b, nullptr) ? bHit : bMiss) = b;
    }
    double t;
    hits(bHit, &t);
    const V3 x = s.closest(camera + t * dir(bHit));
    const V3 n = s.normal(x), r = (x - camera).unitSafe();
    out.x = x;
    out.normal = n;
    out.residualRad = std::asin(std::min(1.0, std::fabs(n.dot(r))));
    return true;
}

} // namespace vsi_acc
