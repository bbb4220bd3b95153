// Convex hull as half-spaces: see hull.hpp for the contract.
#include "hull.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <unordered_map>
#include <unordered_set>

namespace vsi {
namespace {

// Symmetric 3x3 eigen-decomposition by cyclic Jacobi rotations. a is
// overwritten; on return the columns of v are the eigenvectors.
void jacobiEigen(double a[3][3], double v[3][3], double w[3]) {
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) v[i][j] = (i == j) ? 1.0 : 0.0;
    for (int sweep = 0; sweep < 50; ++sweep) {
        const double off = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
        const double diag = a[0][0] * a[0][0] + a[1][1] * a[1][1] + a[2][2] * a[2][2];
        if (off <= 1e-30 * diag || off == 0.0) break;
        for (int p = 0; p < 2; ++p) {
            for (int q = p + 1; q < 3; ++q) {
                if (a[p][q] == 0.0) continue;
                const double theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
                const double t =
                    (theta >= 0 ? 1.0 : -1.0) / (std::fabs(theta) + std::sqrt(theta * theta + 1.0));
                const double c = 1.0 / std::sqrt(t * t + 1.0), s = t * c;
                for (int k = 0; k < 3; ++k) { // A <- A J
                    const double akp = a[k][p], akq = a[k][q];
                    a[k][p] = c * akp - s * akq;
                    a[k][q] = s * akp + c * akq;
                }
                for (int k = 0; k < 3; ++k) { // A <- J^T A
                    const double apk = a[p][k], aqk = a[q][k];
                    a[p][k] = c * apk - s * aqk;
                    a[q][k] = s * apk + c * aqk;
                }
                for (int k = 0; k < 3; ++k) { // V <- V J
                    const double vkp = v[k][p], vkq = v[k][q];
                    v[k][p] = c * vkp - s * vkq;
                    v[k][q] = s * vkp + c * vkq;
                }
            }
        }
    }
    for (int i = 0; i < 3; ++i) w[i] = a[i][i];
}

// Any unit vector perpendicular to unit u.
Vec3 perpendicular(const Vec3 &u) {
    const Vec3 a = (std::fabs(u.x()) < 0.6)   ? Vec3(1, 0, 0)
                   : (std::fabs(u.y()) < 0.6) ? Vec3(0, 1, 0)
                                              : Vec3(0, 0, 1);
    Vec3 p = u.cross(a);
    p.normalize();
    return p;
}

double support(const std::vector<Vec3> &pts, const Vec3 &n) {
    double m = -HUGE_VAL;
    for (const Vec3 &p : pts) m = std::max(m, n.dot(p));
    return m;
}

// Adds the half-space with unit normal n at the support of pts, plus thicken.
void addSupported(std::vector<HalfSpace> &out, const std::vector<Vec3> &pts, const Vec3 &n,
                  double thicken) {
    out.push_back(HalfSpace{n, support(pts, n) + thicken});
}

uint64_t edgeKey(int a, int b) { return (uint64_t(uint32_t(a)) << 32) | uint32_t(b); }

struct Face {
    int v[3];
    Vec3 n;   // unit outward normal
    double d; // plane n·x = d
    bool alive;
};

// 2D hull (Andrew's monotone chain) of points projected on the plane spanned
// by unit u, v (w = u x v its normal); emits the edge planes and the slab.
void hull2D(const std::vector<Vec3> &pts, const Vec3 &u, const Vec3 &v, const Vec3 &w, double eps,
            double thicken, std::vector<HalfSpace> &out) {
    struct P2 {
        double x, y;
    };
    std::vector<P2> q(pts.size());
    for (size_t i = 0; i < pts.size(); ++i) q[i] = {u.dot(pts[i]), v.dot(pts[i])};
    std::sort(q.begin(), q.end(),
              [](const P2 &a, const P2 &b) { return a.x < b.x || (a.x == b.x && a.y < b.y); });
    auto cross = [](const P2 &o, const P2 &a, const P2 &b) {
        return (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x);
    };
    // A turn counts as convex only if it is clearly left (area > eps·|edge|).
    auto left = [&](const P2 &o, const P2 &a, const P2 &b) {
        const double len = std::hypot(b.x - o.x, b.y - o.y);
        return cross(o, a, b) > eps * len;
    };
    std::vector<P2> h(2 * q.size() + 1);
    size_t k = 0;
    for (size_t i = 0; i < q.size(); ++i) {
        while (k >= 2 && !left(h[k - 2], h[k - 1], q[i])) --k;
        h[k++] = q[i];
    }
    for (size_t i = q.size() - 1, t = k + 1; i-- > 0;) {
        while (k >= t && !left(h[k - 2], h[k - 1], q[i])) --k;
        h[k++] = q[i];
    }
    h.resize(k > 1 ? k - 1 : k); // CCW, last == first removed
    for (size_t i = 0; i < h.size(); ++i) {
        const P2 &a = h[i], &b = h[(i + 1) % h.size()];
        double nx = b.y - a.y, ny = -(b.x - a.x); // right of a CCW edge: outward
        const double len = std::hypot(nx, ny);
        if (!(len > 0)) continue;
        Vec3 n = u * (nx / len) + v * (ny / len);
        n.normalize();
        addSupported(out, pts, n, thicken);
    }
    addSupported(out, pts, w, thicken);
    addSupported(out, pts, -w, thicken);
}

} // namespace

bool insideAll(const std::vector<HalfSpace> &hull, const Vec3 &x, double tol) {
    for (const HalfSpace &h : hull)
        if (h.n.dot(x) > h.d + tol) return false;
    return true;
}

PointSpread pointSpread(const std::vector<Vec3> &pts) {
    PointSpread s;
    if (pts.empty()) return s;
    Vec3 c(0.0);
    for (const Vec3 &p : pts) c += p;
    c /= double(pts.size());
    double a[3][3] = {{0, 0, 0}, {0, 0, 0}, {0, 0, 0}};
    for (const Vec3 &p : pts) {
        const Vec3 d = p - c;
        for (int i = 0; i < 3; ++i)
            for (int j = 0; j < 3; ++j) a[i][j] += d[i] * d[j];
    }
    double v[3][3], w[3];
    jacobiEigen(a, v, w);
    int order[3] = {0, 1, 2};
    std::sort(order, order + 3, [&](int i, int j) { return w[i] > w[j]; });
    s.centroid = c;
    for (int k = 0; k < 3; ++k) {
        Vec3 ax(v[0][order[k]], v[1][order[k]], v[2][order[k]]);
        ax.normalize();
        s.axis[k] = ax;
    }
    // Right-handed, exactly orthonormal frame.
    s.axis[2] = s.axis[0].cross(s.axis[1]);
    s.axis[2].normalize();
    s.axis[1] = s.axis[2].cross(s.axis[0]);
    for (int k = 0; k < 3; ++k) {
        double lo = HUGE_VAL, hi = -HUGE_VAL;
        for (const Vec3 &p : pts) {
            const double t = s.axis[k].dot(p);
            lo = std::min(lo, t);
            hi = std::max(hi, t);
        }
        s.extent[k] = hi - lo;
    }
    // Sort again by the measured extents (eigenvalues and extents can
    // disagree in order for very uneven distributions).
    for (int i = 0; i < 2; ++i)
        for (int j = 0; j < 2 - i; ++j)
            if (s.extent[j] < s.extent[j + 1]) {
                std::swap(s.extent[j], s.extent[j + 1]);
                std::swap(s.axis[j], s.axis[j + 1]);
            }
    return s;
}

std::vector<Vec3> padThinDirections(const std::vector<Vec3> &pts, double minExtent, double pad) {
    const PointSpread s = pointSpread(pts);
    std::vector<Vec3> out = pts;
    for (int k = 0; k < 3; ++k) {
        if (!(s.extent[k] < minExtent)) continue;
        const size_t n = out.size();
        out.reserve(3 * n);
        for (size_t i = 0; i < n; ++i) {
            out.push_back(out[i] + s.axis[k] * pad);
            out.push_back(out[i] - s.axis[k] * pad);
        }
    }
    return out;
}

namespace {

// Tolerances from the set's scale: visibility (eps) and dimension (degTol).
struct HullTolerances {
    double eps, degTol;
};

HullTolerances hullTolerances(const std::vector<Vec3> &pts) {
    Vec3 lo(HUGE_VAL), hi(-HUGE_VAL);
    for (const Vec3 &p : pts)
        for (int k = 0; k < 3; ++k) {
            lo[k] = std::min(lo[k], p[k]);
            hi[k] = std::max(hi[k], p[k]);
        }
    double scale = (hi - lo).length();
    for (int k = 0; k < 3; ++k)
        scale = std::max(scale, std::max(std::fabs(lo[k]), std::fabs(hi[k])));
    if (!(scale > 0)) scale = 1.0;
    return HullTolerances{1e-11 * scale, 1e-9 * scale};
}

// The initial simplex: the most distant pair among the axis extremes, then
// the point farthest from their line, then the farthest from that plane.
// dim is the set's dimension (0 to 3, within degTol); u is the first edge's
// direction (dim >= 1), w the first face's normal (dim >= 2).
struct Simplex {
    int dim = 0;
    int v[4] = {0, 0, 0, 0};
    Vec3 u{0.0}, w{0.0};
};

Simplex initialSimplex(const std::vector<Vec3> &pts, double degTol) {
    Simplex s;
    int ext[6] = {0, 0, 0, 0, 0, 0};
    for (int i = 0; i < int(pts.size()); ++i)
        for (int k = 0; k < 3; ++k) {
            if (pts[i][k] < pts[ext[2 * k]][k]) ext[2 * k] = i;
            if (pts[i][k] > pts[ext[2 * k + 1]][k]) ext[2 * k + 1] = i;
        }
    int i0 = ext[0], i1 = ext[1];
    double best = -1;
    for (int a = 0; a < 6; ++a)
        for (int b = a + 1; b < 6; ++b) {
            const double dd = (pts[ext[a]] - pts[ext[b]]).lengthSqr();
            if (dd > best) {
                best = dd;
                i0 = ext[a];
                i1 = ext[b];
            }
        }
    if (std::sqrt(best) <= degTol) return s; // a single point
    s.dim = 1;
    s.u = pts[i1] - pts[i0];
    s.u.normalize();
    int i2 = -1;
    best = -1;
    for (int i = 0; i < int(pts.size()); ++i) {
        const Vec3 d = pts[i] - pts[i0];
        const double dd = (d - s.u * s.u.dot(d)).lengthSqr();
        if (dd > best) {
            best = dd;
            i2 = i;
        }
    }
    if (std::sqrt(best) <= degTol) return s; // collinear
    s.dim = 2;
    s.w = (pts[i1] - pts[i0]).cross(pts[i2] - pts[i0]);
    s.w.normalize();
    int i3 = -1;
    best = -1;
    for (int i = 0; i < int(pts.size()); ++i) {
        const double dd = std::fabs(s.w.dot(pts[i] - pts[i0]));
        if (dd > best) {
            best = dd;
            i3 = i;
        }
    }
    if (best <= degTol) return s; // coplanar
    s.dim = 3;
    const int v[4] = {i0, i1, i2, i3};
    std::copy(v, v + 4, s.v);
    return s;
}

// The 3D incremental hull: faces with an index of their directed edges; a
// point is added by growing the region of faces it sees, finding its horizon
// and fanning new faces from it.
class IncrementalHull {
public:
    IncrementalHull(const std::vector<Vec3> &pts, double eps, const int t[4])
        : pts_(pts), eps_(eps) {
        const Vec3 centre = (pts[t[0]] + pts[t[1]] + pts[t[2]] + pts[t[3]]) * 0.25;
        const int tri[4][3] = {{0, 1, 2}, {0, 3, 1}, {1, 3, 2}, {0, 2, 3}};
        for (const auto &tr : tri) {
            Face f = makeFace(t[tr[0]], t[tr[1]], t[tr[2]], Vec3(0, 0, 1));
            if (f.n.dot(centre) > f.d) f = makeFace(t[tr[0]], t[tr[2]], t[tr[1]], Vec3(0, 0, 1));
            addFace(f);
        }
    }

    void add(int pi) {
        const int seed = mostVisibleFace(pts_[pi]);
        if (seed < 0) return; // inside (within tolerance)
        growVisible(pts_[pi], seed);
        if (!findHorizon()) return; // ambiguous: skip (the support pass covers it)
        for (int f : visible_) removeFace(f);
        for (size_t h = 0; h < horizon_.size(); ++h)
            addFace(
                makeFace(horizon_[h].first, horizon_[h].second, pi, faces_[horizonOwner_[h]].n));
        compactIfSparse();
    }

    const std::vector<Face> &faces() const { return faces_; }

private:
    Face makeFace(int a, int b, int c, const Vec3 &fallbackN) const {
        Face f;
        f.v[0] = a;
        f.v[1] = b;
        f.v[2] = c;
        Vec3 n = (pts_[b] - pts_[a]).cross(pts_[c] - pts_[a]);
        const double len = n.length();
        f.n = (len > 0) ? n / len : fallbackN;
        f.d = f.n.dot(pts_[a]);
        f.alive = true;
        return f;
    }

    void addFace(const Face &f) {
        const int id = int(faces_.size());
        faces_.push_back(f);
        for (int e = 0; e < 3; ++e) edgeFace_[edgeKey(f.v[e], f.v[(e + 1) % 3])] = id;
    }

    void removeFace(int f) {
        faces_[f].alive = false;
        for (int e = 0; e < 3; ++e) {
            auto it = edgeFace_.find(edgeKey(faces_[f].v[e], faces_[f].v[(e + 1) % 3]));
            if (it != edgeFace_.end() && it->second == f) edgeFace_.erase(it);
        }
    }

    int mostVisibleFace(const Vec3 &p) const {
        int seed = -1;
        double far = eps_;
        for (int f = 0; f < int(faces_.size()); ++f) {
            if (!faces_[f].alive) continue;
            const double dist = faces_[f].n.dot(p) - faces_[f].d;
            if (dist > far) {
                far = dist;
                seed = f;
            }
        }
        return seed;
    }

    // The faces p sees, grown from the most visible one so they stay connected.
    void growVisible(const Vec3 &p, int seed) {
        mark_.assign(faces_.size(), 0);
        visible_.clear();
        stack_.assign(1, seed);
        mark_[seed] = 1;
        while (!stack_.empty()) {
            const int f = stack_.back();
            stack_.pop_back();
            visible_.push_back(f);
            for (int e = 0; e < 3; ++e) {
                const int a = faces_[f].v[e], b = faces_[f].v[(e + 1) % 3];
                auto it = edgeFace_.find(edgeKey(b, a));
                if (it == edgeFace_.end()) continue;
                const int g = it->second;
                if (mark_[g]) continue;
                const bool vis = faces_[g].n.dot(p) - faces_[g].d > eps_;
                mark_[g] = vis ? 1 : 2;
                if (vis) stack_.push_back(g);
            }
        }
    }

    // The edges of visible faces whose twin is not visible; false unless
    // they form a simple loop of at least 3 edges.
    bool findHorizon() {
        horizon_.clear();
        horizonOwner_.clear();
        starts_.clear();
        bool simple = true;
        for (int f : visible_)
            for (int e = 0; e < 3; ++e) {
                const int a = faces_[f].v[e], b = faces_[f].v[(e + 1) % 3];
                auto it = edgeFace_.find(edgeKey(b, a));
                if (it == edgeFace_.end() || mark_[it->second] != 1) {
                    horizon_.emplace_back(a, b);
                    horizonOwner_.push_back(f);
                    if (!starts_.insert(a).second) simple = false;
                }
            }
        return simple && horizon_.size() >= 3;
    }

    // Drops the dead faces now and then so the scans stay proportional to the hull.
    void compactIfSparse() {
        if (!(faces_.size() > 64 && faces_.size() > 4 * edgeFace_.size() / 3 + 64)) return;
        std::vector<Face> alive;
        alive.reserve(edgeFace_.size() / 3 + 1);
        for (const Face &f : faces_)
            if (f.alive) alive.push_back(f);
        faces_.clear();
        edgeFace_.clear();
        for (const Face &f : alive) addFace(f);
    }

    const std::vector<Vec3> &pts_;
    const double eps_;
    std::vector<Face> faces_;
    std::unordered_map<uint64_t, int> edgeFace_; // directed edge -> face owning it
    std::vector<int> visible_, stack_;
    std::vector<char> mark_;                   // per face: 0 unvisited, 1 visible, 2 not visible
    std::vector<std::pair<int, int>> horizon_; // (a, b), with the face beyond it
    std::vector<int> horizonOwner_;
    std::unordered_set<int> starts_;
};

// The faces' planes moved to the support of all points, near-duplicates
// merged (sorted by normal), then pushed out by thicken.
std::vector<HalfSpace> supportPlanes(const std::vector<Face> &faces, const std::vector<Vec3> &pts,
                                     double eps, double thicken) {
    std::vector<HalfSpace> planes, out;
    for (const Face &f : faces)
        if (f.alive) planes.push_back(HalfSpace{f.n, support(pts, f.n)});
    std::sort(planes.begin(), planes.end(), [](const HalfSpace &a, const HalfSpace &b) {
        if (a.n.x() != b.n.x()) return a.n.x() < b.n.x();
        if (a.n.y() != b.n.y()) return a.n.y() < b.n.y();
        return a.n.z() < b.n.z();
    });
    for (const HalfSpace &h : planes) {
        bool dup = false;
        for (size_t j = out.size(); j-- > 0;) {
            if (h.n.x() - out[j].n.x() > 1e-9) break; // sorted by x: no more candidates
            if (h.n.dot(out[j].n) > 1.0 - 1e-12 && std::fabs(h.d - out[j].d) <= 10 * eps) {
                dup = true;
                break;
            }
        }
        if (!dup) out.push_back(h);
    }
    for (HalfSpace &h : out) h.d += thicken;
    return out;
}

} // namespace

std::vector<HalfSpace> convexHull(const std::vector<Vec3> &pts, double thicken) {
    std::vector<HalfSpace> out;
    if (pts.empty()) return out;
    if (!(thicken >= 0)) thicken = 0;
    const HullTolerances tol = hullTolerances(pts);
    const Simplex s = initialSimplex(pts, tol.degTol);
    if (s.dim == 0) { // a single point: a cube
        for (int k = 0; k < 3; ++k) {
            Vec3 e(0.0);
            e[k] = 1;
            addSupported(out, pts, e, thicken);
            addSupported(out, pts, -e, thicken);
        }
        return out;
    }
    if (s.dim == 1) { // collinear: a square prism
        const Vec3 v = perpendicular(s.u), w = s.u.cross(v);
        for (const Vec3 &n : {s.u, -s.u, v, -v, w, -w}) addSupported(out, pts, n, thicken);
        return out;
    }
    if (s.dim == 2) { // coplanar: the polygon and a slab
        const Vec3 v = s.w.cross(s.u);
        hull2D(pts, s.u, v, s.w, tol.degTol, thicken, out);
        return out;
    }
    IncrementalHull hull(pts, tol.eps, s.v);
    for (int pi = 0; pi < int(pts.size()); ++pi)
        if (pi != s.v[0] && pi != s.v[1] && pi != s.v[2] && pi != s.v[3]) hull.add(pi);
    return supportPlanes(hull.faces(), pts, tol.eps, thicken);
}

} // namespace vsi
