// The explicit flow step of (14) / (15) on the narrow band.
//
//   dphi/dt = alpha*kappa|grad phi|                 smoothing (area), or
//             alpha*(kappa - kappaBar)|grad phi|    area at fixed volume
//           + wN * div(n - N)|grad phi|             normal term, on the balls
//           + wZ * (grad d . grad phi + d kappa|grad phi|)   Zhao (15) / (8)
//           - point term (11), integrated exactly afterwards
//
// (1+alpha)kappa - div N = alpha*kappa + div(n - N) because N = n outside the
// balls (DESIGN.md), so the normal term is non-zero only on the balls and
// their one-voxel halo.
#include "narrowband.hpp"
#include "terms.hpp"

#include <openvdb/tools/LevelSetMeasure.h>
#include <openvdb/tree/LeafManager.h>

#include <sys/mman.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

namespace vsi {
namespace nb {

using LeafT = FloatGrid::TreeType::LeafNodeType;
using TreeT = FloatGrid::TreeType;

namespace {

inline double smearedDelta(double phi, double w) {
    if (std::fabs(phi) >= w) return 0.0;
    return (1.0 + std::cos(M_PI * phi / w)) / (2.0 * w);
}

// Central-difference gradient (world units) through an accessor.
template <typename Acc>
inline Vec3 centralGrad(const Acc &acc, const Coord &p, double h) {
    return Vec3(acc.getValue(p.offsetBy(1, 0, 0)) - acc.getValue(p.offsetBy(-1, 0, 0)),
                acc.getValue(p.offsetBy(0, 1, 0)) - acc.getValue(p.offsetBy(0, -1, 0)),
                acc.getValue(p.offsetBy(0, 0, 1)) - acc.getValue(p.offsetBy(0, 0, -1))) /
           (2.0 * h);
}

// The normal term on the balls, split from the bulk step (Lie splitting)
// and sub-cycled: wN div(n - N)|grad phi| is a curvature term of weight wN
// on the balls only, so it alone needs the small explicit step
// h^2/(6 wN); the bulk takes the step of alpha. V = n - N on the ball
// voxels (N of the nearest ball centre where balls overlap), zero elsewhere;
// the speed div(V)|grad phi| on the balls and their face halo.
//
// Built once per step (the balls move with the ray hits only between
// steps): the ball voxels, their halo and the halo's face neighbours, as
// compact arrays with neighbour indices, so that each sub-step is a few
// array passes (serial: the balls hold a few thousand voxels; fixed order,
// so the sums are deterministic).
// Whether bit off (a voxel's offset in its leaf) is set in a leaf's
// 512-bit mask (PointMask, FrontSnapshot); a null mask has none.
inline bool maskBit(const uint64_t *m, openvdb::Index off) {
    return m && (m[off >> 6] >> (off & 63) & 1);
}

// A voxel's mobility class (the index into the step's mob[]): 1 if on the
// balls' voxels, plus 2 if on the point supports.
inline int mobilityClass(const uint64_t *ballLeaf, const uint64_t *pointLeaf, openvdb::Index off) {
    return (maskBit(ballLeaf, off) ? 1 : 0) + (maskBit(pointLeaf, off) ? 2 : 0);
}

const Coord kFace6[6] = {Coord(1, 0, 0),  Coord(-1, 0, 0), Coord(0, 1, 0),
                         Coord(0, -1, 0), Coord(0, 0, 1),  Coord(0, 0, -1)};

struct BallStencil {
    std::vector<Coord> ijk;         // every voxel read: halo first, then its neighbours
    std::vector<std::array<int, 6>> nb; // face neighbours (indices into ijk), halo voxels only
    size_t nHalo = 0;               // ijk[0, nHalo): voxels that move (active)
    std::vector<int> owned;         // indices of the ball voxels (subset of the halo)
    std::vector<int> ball;          // their ball
};

BallStencil ballStencil(const FloatGrid &phi, const std::vector<Ball> &balls,
                        Workspace::StencilScratch &ws) {
    BallStencil S;
    const double h = phi.voxelSize()[0];
    auto acc = phi.getConstAccessor();
    // Owner: nearest ball centre (distance in voxels, then the lower ball
    // index); the ball voxels in index order (x, y, z), so that the sums
    // over them have a fixed order.
    std::vector<Coord> ownedAt;
    std::vector<std::pair<float, int>> best; // per owned voxel: distance, ball
    CoordIndex &own = ws.own;
    own.reset(balls.size() * 64);
    for (size_t b = 0; b < balls.size(); ++b) {
        const Vec3 c = balls[b].center / h;
        const double r = balls[b].radius / h;
        const Coord lo(int(std::floor(c.x() - r)), int(std::floor(c.y() - r)), int(std::floor(c.z() - r)));
        const Coord hi(int(std::ceil(c.x() + r)), int(std::ceil(c.y() + r)), int(std::ceil(c.z() + r)));
        for (int i = lo.x(); i <= hi.x(); ++i)
            for (int j = lo.y(); j <= hi.y(); ++j)
                for (int k = lo.z(); k <= hi.z(); ++k) {
                    const Coord p(i, j, k);
                    const double d = (Vec3(i, j, k) - c).length();
                    if (d > r || !acc.isValueOn(p)) continue;
                    bool fresh;
                    const int at = own.insert(p, int(ownedAt.size()), fresh);
                    if (fresh) {
                        ownedAt.push_back(p);
                        best.emplace_back(float(d), int(b));
                    } else if (d < best[size_t(at)].first) {
                        best[size_t(at)] = {float(d), int(b)};
                    }
                }
    }
    std::vector<int> order(ownedAt.size());
    for (size_t i = 0; i < order.size(); ++i) order[i] = int(i);
    std::sort(order.begin(), order.end(),
              [&](int a, int b) { return ownedAt[size_t(a)] < ownedAt[size_t(b)]; });
    CoordIndex &index = ws.index;
    index.reset(ownedAt.size() * 3);
    auto add = [&](const Coord &p) {
        bool fresh;
        const int i = index.insert(p, int(S.ijk.size()), fresh);
        if (fresh) S.ijk.push_back(p);
        return i;
    };
    for (int o : order) {
        S.owned.push_back(add(ownedAt[size_t(o)]));
        S.ball.push_back(best[size_t(o)].second);
    }
    // The halo: the ball voxels and their active face neighbours.
    const size_t nOwned = S.ijk.size();
    for (size_t i = 0; i < nOwned; ++i)
        for (const Coord &d : kFace6) {
            const Coord q = S.ijk[i] + d;
            if (acc.isValueOn(q)) add(q);
        }
    S.nHalo = S.ijk.size();
    S.nb.resize(S.nHalo);
    for (size_t i = 0; i < S.nHalo; ++i)
        for (int f = 0; f < 6; ++f) S.nb[i][f] = add(S.ijk[i] + kFace6[f]);
    return S;
}

// div(n - N)|grad phi| on the stencil's halo voxels for the values f (all
// its voxels), into speed; V = n - N on the ball voxels. With eN, E_N over
// the ball voxels is added to it.
void normalSpeed(const std::vector<float> &f, const BallStencil &S, const std::vector<Ball> &balls,
                 double h, std::vector<openvdb::Vec3s> &V, std::vector<float> &speed, double *eN) {
    const double h3 = h * h * h, w = 1.5 * h;
    auto grad = [&](size_t i) {
        const std::array<int, 6> &n = S.nb[i];
        return Vec3(f[n[0]] - f[n[1]], f[n[2]] - f[n[3]], f[n[4]] - f[n[5]]) / (2.0 * h);
    };
    for (size_t o = 0; o < S.owned.size(); ++o) {
        const size_t i = size_t(S.owned[o]);
        const Vec3 g = grad(i);
        const double gl = g.length();
        if (!(gl > 1e-12)) {
            V[i] = openvdb::Vec3s(0.0f);
            continue;
        }
        const Vec3 n = g / gl;
        const Vec3 &N = balls[size_t(S.ball[o])].N;
        V[i] = openvdb::Vec3s(n - N);
        if (eN) *eN += (1.0 - N.dot(n)) * smearedDelta(f[i], w) * gl * h3;
    }
    auto Vat = [&](int j) { return size_t(j) < S.nHalo ? V[size_t(j)] : openvdb::Vec3s(0.0f); };
    for (size_t i = 0; i < S.nHalo; ++i) {
        const std::array<int, 6> &n = S.nb[i];
        const double div = (Vat(n[0])[0] - Vat(n[1])[0] + Vat(n[2])[1] - Vat(n[3])[1] +
                            Vat(n[4])[2] - Vat(n[5])[2]) /
                           (2.0 * h);
        speed[i] = float(div * grad(i).length());
    }
}

// The stencil's values from phi (all its voxels), into f.
void stencilValues(const FloatGrid &phi, const BallStencil &S, std::vector<float> &f) {
    auto acc = phi.getConstAccessor();
    f.resize(S.ijk.size());
    for (size_t i = 0; i < S.ijk.size(); ++i) f[i] = acc.getValue(S.ijk[i]);
}

// The largest change of an interface voxel (voxels) and the new values
// written back (when write).
double writeBack(FloatGrid &phi, const BallStencil &S, const std::vector<float> &f,
                 const std::vector<float> &f0, bool write) {
    const double h = phi.voxelSize()[0];
    auto acc = phi.getAccessor();
    double maxMove = 0;
    for (size_t i = 0; i < S.nHalo; ++i) {
        if (std::fabs(f0[i]) < h)
            maxMove = std::max(maxMove, std::fabs(double(f[i]) - f0[i]) / h);
        if (write) acc.setValueOnly(S.ijk[i], f[i]);
    }
    return maxMove;
}

// m sub-steps of wN div(n - N)|grad phi| of length dts on the stencil's
// halo voxels. E_N of the state before (over the ball voxels) in eN; the
// largest total change of an interface voxel, in voxels, in maxMove.
void applyNormalSubsteps(FloatGrid &phi, const BallStencil &S, const std::vector<Ball> &balls,
                         double wN, double dts, int m, double &eN, double &maxMove) {
    const double h = phi.voxelSize()[0];
    std::vector<float> f;
    stencilValues(phi, S, f);
    const std::vector<float> f0(f.begin(), f.begin() + S.nHalo);
    std::vector<openvdb::Vec3s> V(S.nHalo, openvdb::Vec3s(0.0f));
    std::vector<float> speed(S.nHalo);
    eN = 0;
    for (int s = 0; s < m; ++s) {
        normalSpeed(f, S, balls, h, V, speed, s == 0 ? &eN : nullptr);
        if (dts <= 0) break;
        for (size_t i = 0; i < S.nHalo; ++i) f[i] = float(f[i] + dts * wN * speed[i]);
    }
    maxMove = writeBack(phi, S, f, f0, dts > 0);
}

// The point term as a speed (a multi-stage step takes it in every stage,
// unsplit): d phi/dt at each support voxel of each point, in the order of
// the kernels and their voxels, from the state phi: the linearisation of
// the term's exact update.
template <typename Term>
void pointSpeeds(const FloatGrid &phi, const std::vector<PointKernel> &points, const StepParams &p,
                 std::vector<float> &out) {
    out.clear();
    auto acc = phi.getConstAccessor();
    for (const PointKernel &k : points) Term::speed(acc, k, p, out);
}

// The bulk speed of (14) / (15) at one voxel from its 3^3 neighbourhood
// v(dx, dy, dz) (floats: the differences are taken in float, as they
// always were; world units): alpha*kappa|grad phi| (minus kappaBar|grad
// phi| at fixed volume) plus Zhao's term where a nearest point is given.
struct BulkSpeed {
    double speed = 0, grad = 0, kappa = 0;
    double zhaoD = -1; // distance to the nearest point, when Zhao's term acts
};
template <typename Smoothing, typename V>
inline BulkSpeed bulkSpeed(const V &v, const StepParams &p, double h, const DistanceField *dist,
                           const Coord &ijk, int nearest) {
    BulkSpeed r;
    const double invH2 = 1.0 / (h * h);
    const double c = v(0, 0, 0);
    const double Dx = 0.5 * (v(1, 0, 0) - v(-1, 0, 0));
    const double Dy = 0.5 * (v(0, 1, 0) - v(0, -1, 0));
    const double Dz = 0.5 * (v(0, 0, 1) - v(0, 0, -1));
    const double Dxx = v(1, 0, 0) - 2 * c + v(-1, 0, 0);
    const double Dyy = v(0, 1, 0) - 2 * c + v(0, -1, 0);
    const double Dzz = v(0, 0, 1) - 2 * c + v(0, 0, -1);
    const double Dxy = 0.25 * (v(1, 1, 0) - v(1, -1, 0) - v(-1, 1, 0) + v(-1, -1, 0));
    const double Dxz = 0.25 * (v(1, 0, 1) - v(1, 0, -1) - v(-1, 0, 1) + v(-1, 0, -1));
    const double Dyz = 0.25 * (v(0, 1, 1) - v(0, 1, -1) - v(0, -1, 1) + v(0, -1, -1));
    const double g2 = Dx * Dx + Dy * Dy + Dz * Dz;
    double kGrad = 0;
    if (g2 > 1e-20 * h * h) {
        const double num = Dx * Dx * (Dyy + Dzz) + Dy * Dy * (Dxx + Dzz) + Dz * Dz * (Dxx + Dyy) -
                           2 * (Dx * Dy * Dxy + Dx * Dz * Dxz + Dy * Dz * Dyz);
        kGrad = num / g2 * invH2; // kappa |grad phi|, world units
        r.grad = std::sqrt(g2) / h; // |grad phi|
        r.kappa = kGrad / r.grad;
    }
    r.speed = Smoothing::speed(p, kGrad, r.grad);
    if (dist && p.wZhao > 0 && nearest >= 0) {
        const Vec3 xy = Vec3(ijk.x(), ijk.y(), ijk.z()) * h - dist->points[size_t(nearest)];
        const double d = xy.length();
        const Vec3 gd = d > 0 ? xy / d : Vec3(0.0);
        // Upwind grad phi for the advection grad d . grad phi (velocity
        // -grad d): backward difference where gd < 0.
        const double px = gd[0] < 0 ? c - v(-1, 0, 0) : v(1, 0, 0) - c;
        const double py = gd[1] < 0 ? c - v(0, -1, 0) : v(0, 1, 0) - c;
        const double pz = gd[2] < 0 ? c - v(0, 0, -1) : v(0, 0, 1) - c;
        const double adv = (gd[0] * px + gd[1] * py + gd[2] * pz) / h;
        r.speed += p.wZhao * (adv + d * kGrad);
        r.zhaoD = d;
    }
    return r;
}

} // namespace

void denseWithHalo(const TreeT &tree, const LeafT &leaf, float (&B)[10][10][10]) {
    ConstAccessor acc(tree);
    const Coord o = leaf.origin();
    const float *src = leaf.buffer().data();
    for (int i = 0; i < 8; ++i)
        for (int j = 0; j < 8; ++j)
            for (int k = 0; k < 8; ++k) B[i + 1][j + 1][k + 1] = src[(i << 6) | (j << 3) | k];
    for (int di = -1; di <= 1; ++di)
        for (int dj = -1; dj <= 1; ++dj)
            for (int dk = -1; dk <= 1; ++dk) {
                if (!di && !dj && !dk) continue;
                const Coord no = o.offsetBy(8 * di, 8 * dj, 8 * dk);
                const LeafT *nl = acc.probeConstLeaf(no);
                const float tile = nl ? 0.0f : acc.getValue(no);
                const float *nv = nl ? nl->buffer().data() : nullptr;
                // The halo voxels this neighbour holds, and where they are in it.
                const int i0 = di < 0 ? -1 : di > 0 ? 8 : 0, i1 = di ? i0 + 1 : 8;
                const int j0 = dj < 0 ? -1 : dj > 0 ? 8 : 0, j1 = dj ? j0 + 1 : 8;
                const int k0 = dk < 0 ? -1 : dk > 0 ? 8 : 0, k1 = dk ? k0 + 1 : 8;
                for (int i = i0; i < i1; ++i)
                    for (int j = j0; j < j1; ++j)
                        for (int k = k0; k < k1; ++k)
                            B[i + 1][j + 1][k + 1] =
                                nv ? nv[((i & 7) << 6) | ((j & 7) << 3) | (k & 7)] : tile;
            }
}

PointKernel pointKernel(const Vec3 &y, double sigma, double h) {
    PointKernel k;
    k.y = y;
    const Vec3 c = y / h;
    const double s = sigma / h, R = 3.0 * s;
    const Coord lo(int(std::floor(c.x() - R)), int(std::floor(c.y() - R)), int(std::floor(c.z() - R)));
    const Coord hi(int(std::ceil(c.x() + R)), int(std::ceil(c.y() + R)), int(std::ceil(c.z() + R)));
    double sum = 0;
    for (int i = lo.x(); i <= hi.x(); ++i)
        for (int j = lo.y(); j <= hi.y(); ++j)
            for (int kk = lo.z(); kk <= hi.z(); ++kk) {
                const double r2 = (Vec3(i, j, kk) - c).lengthSqr();
                if (r2 > R * R) continue;
                const double w = std::exp(-0.5 * r2 / (s * s));
                k.ijk.emplace_back(i, j, kk);
                k.w.push_back(float(w));
                sum += w;
            }
    const double h3 = h * h * h, norm = 1.0 / (sum * h3);
    k.c = 0;
    for (float &w : k.w) {
        w = float(w * norm);
        k.c += double(w) * double(w) * h3;
    }
    const Coord base(int(std::floor(c.x())), int(std::floor(c.y())), int(std::floor(c.z())));
    const Vec3 f = c - Vec3(base.x(), base.y(), base.z());
    k.g = 0;
    for (int q = 0; q < 8; ++q) {
        k.corner[q] = base.offsetBy(q & 1, (q >> 1) & 1, (q >> 2) & 1);
        k.tri[q] = ((q & 1) ? f.x() : 1 - f.x()) * (((q >> 1) & 1) ? f.y() : 1 - f.y()) *
                   (((q >> 2) & 1) ? f.z() : 1 - f.z());
        const double r2 = (Vec3(k.corner[q].x(), k.corner[q].y(), k.corner[q].z()) - c).lengthSqr();
        k.g += k.tri[q] * std::exp(-0.5 * r2 / (s * s)) * norm;
    }
    return k;
}

DistanceField distanceField(const FloatGrid &phi, const std::vector<Vec3> &points) {
    DistanceField df;
    df.points = points;
    const double h = phi.voxelSize()[0];
    df.nearest = openvdb::Int32Grid::create(-1);
    df.nearest->setTransform(phi.transform().copy());
    df.nearest->tree().topologyUnion(phi.tree());
    using ILeafT = openvdb::Int32Tree::LeafNodeType;
    openvdb::tree::LeafManager<openvdb::Int32Tree> lm(df.nearest->tree());
    std::vector<double> maxD(lm.leafCount(), 0.0);
    lm.foreach([&](ILeafT &leaf, size_t n) {
        ConstAccessor pacc(phi.tree());
        for (auto it = leaf.beginValueOn(); it; ++it) {
            const Coord p = it.getCoord();
            const Vec3 x = Vec3(p.x(), p.y(), p.z()) * h;
            double best = std::numeric_limits<double>::max();
            int bi = 0;
            for (size_t i = 0; i < points.size(); ++i) {
                const double d2 = (x - points[i]).lengthSqr();
                if (d2 < best) { best = d2; bi = int(i); }
            }
            it.setValue(bi);
            if (std::fabs(pacc.getValue(p)) < h) maxD[n] = std::max(maxD[n], std::sqrt(best));
        }
    });
    for (double m : maxD) df.maxInterfaceD = std::max(df.maxInterfaceD, m);
    return df;
}

PointMask pointMask(const std::vector<PointKernel> &points) {
    std::vector<Coord> all;
    for (const PointKernel &k : points) all.insert(all.end(), k.ijk.begin(), k.ijk.end());
    return voxelMask(std::move(all));
}

PointMask voxelMask(std::vector<Coord> all) {
    auto leafOf = [](const Coord &c) { return Coord(c.x() & ~7, c.y() & ~7, c.z() & ~7); };
    // By leaf (then voxel), so that each leaf's voxels are consecutive.
    std::sort(all.begin(), all.end(), [&](const Coord &a, const Coord &b) {
        const Coord la = leafOf(a), lb = leafOf(b);
        return la != lb ? la < lb : a < b;
    });
    PointMask m;
    for (const Coord &c : all) {
        const Coord o = leafOf(c);
        if (m.leaves.empty() || m.leaves.back().first != o) m.leaves.push_back({o, {}});
        const unsigned off = unsigned(((c.x() & 7) << 6) | ((c.y() & 7) << 3) | (c.z() & 7));
        m.leaves.back().second[off >> 6] |= uint64_t(1) << (off & 63);
    }
    return m;
}

bool maskHas(const PointMask &m, const Coord &c) {
    const uint64_t *l = m.find(Coord(c.x() & ~7, c.y() & ~7, c.z() & ~7));
    if (!l) return false;
    const unsigned off = unsigned(((c.x() & 7) << 6) | ((c.y() & 7) << 3) | (c.z() & 7));
    return maskBit(l, off);
}

const uint64_t *PointMask::find(const Coord &origin) const {
    auto it = std::lower_bound(leaves.begin(), leaves.end(), origin,
                               [](const auto &a, const Coord &o) { return a.first < o; });
    return it != leaves.end() && it->first == origin ? it->second.data() : nullptr;
}

namespace {

// The explicit (or preconditioned multi-stage) step for one smoothing
// model and one point term (flowStep's dispatch).
template <typename Smoothing, typename Term>
StepStats explicitStep(FloatGrid &phi, const StepParams &p, const std::vector<Ball> &balls,
                       const std::vector<PointKernel> &points, const DistanceField *dist,
                       Workspace &ws) {
    StepStats st;
    const double h = phi.voxelSize()[0], h3 = h * h * h, w = 1.5 * h;
    const double dt = p.dt;

    // The normal term's stencil, on the state before the step, and the
    // first half of its sub-steps (Strang splitting: half the normal term,
    // the bulk step, the other half; second order in dt, so the split
    // scheme's equilibrium stays within O(dt^2) of the flow's).
    const bool normal = p.wNormal > 0 && !balls.empty();
    BallStencil bs;
    const int mHalf = (std::max(1, p.normalSubsteps) + 1) / 2, mAll = 2 * mHalf;
    double mvNormal = 0;
    // Explicit, the normal term is split off (Strang: half, the bulk step,
    // half) and sub-cycled at its own stable step. Preconditioned (the
    // stage path) it is part of every stage instead (unsplit, slowed by
    // its mobility): over a super-step the split parts each relax on their
    // own and the split scheme rests away from the flow's equilibrium, the
    // normal term having the last word on the balls (measured:
    // docs/method.md).
    const bool split = normal && !p.precondition;
    std::vector<float> fN, sNormal;
    std::vector<openvdb::Vec3s> VN;
    if (normal) {
        bs = ballStencil(phi, balls, ws.stencil);
        double eN = 0;
        if (split) {
            applyNormalSubsteps(phi, bs, balls, p.wNormal, dt / mAll, mHalf, eN, mvNormal);
        } else {
            stencilValues(phi, bs, fN);
            sNormal.resize(bs.nHalo);
            VN.assign(bs.nHalo, openvdb::Vec3s(0.0f));
            normalSpeed(fN, bs, balls, h, VN, sNormal, &eN);
        }
        st.eNormal = eN;
    }

    // Energy of the point term before the update.
    {
        auto acc0 = phi.getConstAccessor();
        for (const PointKernel &k : points) Term::energy(acc0, k, p, h3, st.ePoint);
    }

    // Voxels of the point supports are left out of maxKernelMove: there the
    // curvature and the point pull balance at rest, and the pull lies well
    // inside the band (captured points only), so it never needs a rebuild;
    // a rebuild while the pull has not yet made a zero crossing would erase it.
    if (!points.empty() && !ws.pointMaskMade) {
        ws.pointMask = pointMask(points);
        ws.pointMaskMade = true;
    }
    const PointMask *supp =
        (!points.empty() && p.wPoint > 0 && Term::kSupport) ? &ws.pointMask : nullptr;

    if (!ws.lm) ws.lm.reset(new openvdb::tree::LeafManager<TreeT>(phi.tree()));
    openvdb::tree::LeafManager<TreeT> &lm = *ws.lm;
    const size_t nLeaves = lm.leafCount();
    // The second buffer: one contiguous array, kept between steps and band
    // rebuilds (docs/bench.md: per-leaf auxiliary buffers, freed at every
    // rebuild, fragmented the heap between the new leaves).
    const bool write = dt > 0;
    if (write) ws.old.resize(nLeaves * LeafT::SIZE);
    std::vector<double> area(nLeaves, 0.0), karea(nLeaves, 0.0), zE(nLeaves, 0.0),
        move(nLeaves, 0.0);
    std::vector<char> finite(nLeaves, 1);

    // The bulk step: one explicit step, or (preconditioned) S stages of the first-order
    // Runge-Kutta-Legendre scheme (RKL1, Meyer, Balsara & Aslam 2012) over
    // dt, stable up to (S^2+S)/2 explicit steps: Y1 = Y0 + w1 dt F(Y0),
    // Yj = mu_j Y(j-1) + nu_j Y(j-2) + mu_j w1 dt F(Y(j-1)), mu_j =
    // (2j-1)/j, nu_j = (1-j)/j, w1 = 2/(S^2+S). The two buffers hold
    // Y(j-1) (the leaves) and Y(j-2) (the second buffer).
    const int S = p.precondition ? std::max(1, p.stages) : 1;
    const double w1 = 2.0 / (double(S) * S + S);
    FrontSnapshot *y0 = (p.measureChange && S > 1 && write) ? &ws.y0 : nullptr;
    if (y0) snapshotFront(phi, *y0, 1.5, 4096);
    const bool pointsInStages = p.precondition && p.wPoint > 0 && Term::kSupport && write;
    // Preconditioning: the mobility of a voxel by whether it is on the
    // balls (their stencil's moving voxels) and on the point supports.
    const bool pre = p.precondition && p.bulkStiffness > 0;
    double mob[4] = {1, 1, 1, 1}; // [onBall + 2 onPoint]
    PointMask ballMask;
    std::vector<float> mobN, mobP; // per ball-stencil voxel, per point-support voxel
    if (pre) {
        const double D0 = p.bulkStiffness, nS = 12.0 * p.wNormal / (h * h);
        const double pS = pointsInStages ? p.pointStiffness : 0.0;
        for (int f = 0; f < 4; ++f) mob[f] = D0 / (D0 + ((f & 1) ? nS : 0.0) + ((f & 2) ? pS : 0.0));
        if (normal) {
            ballMask = voxelMask(std::vector<Coord>(bs.ijk.begin(), bs.ijk.begin() + long(bs.nHalo)));
            mobN.resize(bs.nHalo);
            for (size_t i = 0; i < bs.nHalo; ++i)
                mobN[i] = float(mob[1 + (pointsInStages && maskHas(ws.pointMask, bs.ijk[i]) ? 2 : 0)]);
        }
        if (pointsInStages)
            for (const PointKernel &k : points)
                for (const Coord &c : k.ijk) mobP.push_back(float(mob[2 + (maskHas(ballMask, c) ? 1 : 0)]));
    }
    std::vector<float> sPoint;
    for (int j = 1; j <= S; ++j) {
        const bool first = j == 1;
        if (pointsInStages) pointSpeeds<Term>(phi, points, p, sPoint); // from Y(j-1)
        const double mu = first ? 1.0 : (2.0 * j - 1.0) / j, nu = first ? 0.0 : (1.0 - j) / j;
        const double dtj = mu * w1 * dt;
        lm.foreach([&](LeafT &leaf, size_t n) {
            // Dense copy of the leaf and its one-voxel halo: B(i,j,k), i in [-1,8].
            float B[10][10][10];
            const Coord o = leaf.origin();
            const float *src = leaf.buffer().data();
            denseWithHalo(phi.tree(), leaf, B);
            const uint64_t *sLeaf = supp ? supp->find(o) : nullptr;
            const uint64_t *bLeaf = pre && normal ? ballMask.find(o) : nullptr;
            const uint64_t *pLeaf = pre && pointsInStages ? ws.pointMask.find(o) : nullptr;
            const auto *dLeaf = dist ? dist->nearest->tree().probeConstLeaf(o) : nullptr;
            float scratch[LeafT::SIZE], prev[LeafT::SIZE];
            float *dst = write ? ws.old.data() + n * LeafT::SIZE : scratch;
            if (!first) std::copy(dst, dst + LeafT::SIZE, prev); // Y(j-2)
            std::copy(src, src + LeafT::SIZE, dst);
            double sArea = 0, sK = 0, sZ = 0, sMove = 0;
            bool ok = true;
            // Leaves that reach outside the interior: skip its ghost voxels.
            const bool edge = !p.interior.empty() && !p.interior.isInside(leaf.getNodeBoundingBox());
            for (auto it = leaf.cbeginValueOn(); it; ++it) {
                const openvdb::Index off = it.pos();
                const int x = int(off >> 6) + 1, y = int((off >> 3) & 7) + 1, z = int(off & 7) + 1;
                if (edge && !p.interior.isInside(o.offsetBy(x - 1, y - 1, z - 1))) continue;
                const double c = B[x][y][z];
                const Coord ijk = o.offsetBy(x - 1, y - 1, z - 1);
                const int nearest = dLeaf ? dLeaf->getValue(off) : -1;
                const BulkSpeed bsp = bulkSpeed<Smoothing>(
                    [&](int dx, int dy, int dz) { return B[x + dx][y + dy][z + dz]; }, p, h,
                    dist, ijk, nearest);
                double speed = bsp.speed;
                if (bLeaf || pLeaf) speed *= mob[mobilityClass(bLeaf, pLeaf, off)];
                const double grad = bsp.grad, kappa = bsp.kappa;
                if (first && bsp.zhaoD >= 0) sZ += bsp.zhaoD * smearedDelta(c, w) * grad * h3;
                const double nv = first ? c + dtj * speed : mu * c + nu * prev[off] + dtj * speed;
                dst[off] = float(nv);
                if (!std::isfinite(nv)) ok = false;
                if (!first) continue;
                const double del = smearedDelta(c, w) * grad * h3;
                sArea += del;
                sK += kappa * del;
                if (std::fabs(c) < h && !maskBit(sLeaf, off))
                    sMove = std::max(sMove, std::fabs(dt * speed) / h);
            }
            if (first) {
                area[n] = sArea;
                karea[n] = sK;
                zE[n] = sZ;
                move[n] = sMove;
            }
            finite[n] = ok;
        });
        // The new values into the leaves, the old ones into the second buffer.
        if (write) ws.swapOld();
        for (size_t n = 0; n < nLeaves; ++n) {
            if (first) {
                st.area += area[n];
                st.kappaArea += karea[n];
                st.maxKernelMove = std::max(st.maxKernelMove, move[n]);
                if (!Term::kSupport) st.ePoint += p.wPoint * zE[n];
            }
            if (!finite[n]) st.finite = false;
        }
        // A fault stops the stages: undoStep() then returns Y(j-1).
        if (!st.finite || !write) break;
        if (normal && !split) {
            // The normal term's part of the stage, from Y(j-1) (fN, sNormal);
            // its speed at Y(j) for the next stage below.
            auto acc = phi.getAccessor();
            for (size_t i = 0; i < bs.nHalo; ++i)
                if (p.interior.empty() || p.interior.isInside(bs.ijk[i]))
                    acc.setValueOnly(bs.ijk[i], float(acc.getValue(bs.ijk[i]) +
                                                      dtj * p.wNormal * sNormal[i] *
                                                          (pre ? mobN[i] : 1.0f)));
        }
        if (pointsInStages) {
            auto acc = phi.getAccessor();
            size_t q = 0;
            for (const PointKernel &k : points)
                for (size_t i = 0; i < k.ijk.size(); ++i, ++q)
                    if (sPoint[q] != 0.0f && acc.isValueOn(k.ijk[i]))
                        acc.setValueOnly(k.ijk[i], float(acc.getValue(k.ijk[i]) +
                                                         dtj * sPoint[q] * (pre ? mobP[q] : 1.0f)));
        }
        if (j < S && !p.interior.empty()) applyNeumann(phi, p.interior, lm);
        if (normal && !split && j < S) {
            stencilValues(phi, bs, fN);
            normalSpeed(fN, bs, balls, h, VN, sNormal, nullptr);
        }
    }

    // The second half of the normal term's sub-steps.
    if (split) {
        double eN = 0, mv = 0;
        applyNormalSubsteps(phi, bs, balls, p.wNormal, dt / mAll, mHalf, eN, mv);
        st.maxKernelMove = std::max(st.maxKernelMove, std::max(mvNormal, mv));
    }

    // Point term, integrated exactly over dt (serial: tens of points);
    // preconditioned, it was in every stage.
    if (dt > 0 && p.wPoint > 0 && !pointsInStages) {
        auto acc = phi.getAccessor();
        for (const PointKernel &k : points) Term::update(acc, k, p, dt, h3);
    }
    if (!p.interior.empty() && dt > 0) applyNeumann(phi, p.interior, lm);

    // How far the zero set moved in the step: the auxiliary buffers still
    // hold the state before the step (swapped), so no copy is needed. On
    // each grid edge inside a leaf that the zero set crosses before and
    // after the step, the crossing's position (linear in phi along the
    // edge) before and after. Not phi's change at the voxels near it:
    // there phi keeps changing at rest (each level set of a distance
    // function moves with its own curvature, ~alpha*2s/R^2 at distance s),
    // which on a sphere at 64 across is a floor of 5e-4 voxel a step.
    if (p.measureChange && write) {
        std::vector<double> mx(nLeaves, 0.0), sum(nLeaves, 0.0);
        std::vector<size_t> cnt(nLeaves, 0);
        lm.foreach([&](const LeafT &leaf, size_t n) {
            const float *now = leaf.buffer().data();
            const float *old = ws.old.data() + n * LeafT::SIZE;
            float fromY0[LeafT::SIZE];
            if (y0) {
                // Multi-stage: the state before the step from the snapshot
                // (NaN where it kept nothing: that edge is left out).
                std::fill(fromY0, fromY0 + LeafT::SIZE, std::numeric_limits<float>::quiet_NaN());
                y0->unpack(n, fromY0, float(h));
                old = fromY0;
            }
            const auto &on = leaf.getValueMask();
            const bool edge = !p.interior.empty() && !p.interior.isInside(leaf.getNodeBoundingBox());
            const uint64_t *bLeaf = pre && normal ? ballMask.find(leaf.origin()) : nullptr;
            const uint64_t *pLeaf = pre && pointsInStages ? ws.pointMask.find(leaf.origin()) : nullptr;
            double m = 0, sm = 0;
            size_t c = 0;
            for (auto it = leaf.cbeginValueOn(); it; ++it) {
                const openvdb::Index off = it.pos();
                const int x = int(off >> 6), y = int((off >> 3) & 7), z = int(off & 7);
                if (edge && !p.interior.isInside(it.getCoord())) continue;
                const int step[3] = {64, 8, 1};
                const bool inLeaf[3] = {x < 7, y < 7, z < 7};
                for (int a = 0; a < 3; ++a) {
                    if (!inLeaf[a]) continue;
                    const openvdb::Index q = off + openvdb::Index(step[a]);
                    if (!on.isOn(q)) continue;
                    const double a0 = old[off], b0 = old[q], a1 = now[off], b1 = now[q];
                    if (!(a0 == a0) || !(b0 == b0)) continue;
                    if ((a0 < 0) == (b0 < 0) || (a1 < 0) == (b1 < 0)) continue;
                    // Preconditioned (the stage path): the crossing's
                    // shift along the edge times the normal's component
                    // along it (|a1 - b1|/h with |grad phi| = 1, at most 1),
                    // the zero set's motion along its normal. Where an edge
                    // nearly lies in the surface the crossing slides far for
                    // a tiny normal motion: unweighted, the largest motion
                    // stayed at 0.5-1 voxel an iteration on the window at
                    // rest and held the stage count at 5 (docs/method.md).
                    // The explicit path keeps the unweighted shift, which
                    // its stop rule's tested bounds were measured with.
                    const double d = std::fabs(a1 / (a1 - b1) - a0 / (a0 - b0)) *
                                     (p.precondition ? std::min(1.0, std::fabs(a1 - b1) / h) : 1.0);
                    m = std::max(m, d);
                    // The mean (the stop rule's) is of the flow's own
                    // speed: the motion over the voxel's mobility, the
                    // speed the explicit flow would have there. The largest
                    // (the stage count's) is of the motion.
                    sm += d / mob[mobilityClass(bLeaf, pLeaf, off)];
                    ++c;
                }
            }
            mx[n] = m;
            sum[n] = sm;
            cnt[n] = c;
        });
        double s1 = 0;
        size_t c1 = 0;
        for (size_t n = 0; n < nLeaves; ++n) {
            st.maxChange = std::max(st.maxChange, mx[n]);
            s1 += sum[n];
            c1 += cnt[n];
        }
        st.meanChange = c1 ? s1 / double(c1) : 0.0;
    }
    return st;
}

} // namespace

StepStats flowStep(FloatGrid &phi, const StepParams &p, const std::vector<Ball> &balls,
                   const std::vector<PointKernel> &points, const DistanceField *dist,
                   Workspace &ws) {
    // Once per step: the smoothing model and the point term as types (the
    // leaf kernels are instantiated for them; no per-voxel dispatch).
    return terms::withSmoothing(p, [&](auto model) {
        using Smoothing = decltype(model);
        if constexpr (Smoothing::kOwnsStep) {
            return Smoothing::step(phi, p, balls, points, dist, ws);
        } else {
            return terms::withPointTerm(p.pointTerm, [&](auto term) {
                return explicitStep<Smoothing, decltype(term)>(phi, p, balls, points, dist, ws);
            });
        }
    });
}

double smoothingAdvection(const StepParams &p) {
    return terms::withSmoothing(p, [&](auto model) { return decltype(model)::advection(p); });
}

double pointStiffness(const StepParams &p, const std::vector<PointKernel> &points) {
    return terms::withPointTerm(p.pointTerm, [&](auto term) {
        double s = 0;
        for (const PointKernel &k : points) s = std::max(s, p.wPoint * decltype(term)::rate(k));
        return s;
    });
}

void undoStep(Workspace &ws) {
    if (ws.lm && ws.old.size() == ws.lm->leafCount() * LeafT::SIZE) ws.swapOld();
}

template <typename T> void PageArray<T>::resize(size_t n) {
    if (n > cap_) {
        release(); // no two at once
        const size_t bytes = std::max<size_t>(n * sizeof(T), 1);
        void *m = mmap(nullptr, bytes, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
        if (m == MAP_FAILED) throw std::bad_alloc();
        p_ = static_cast<T *>(m);
        cap_ = n;
    }
    n_ = n;
}

template <typename T> void PageArray<T>::release() {
    if (p_) munmap(p_, std::max<size_t>(cap_ * sizeof(T), 1));
    p_ = nullptr;
    n_ = cap_ = 0;
}

template class PageArray<float>;
template class PageArray<int16_t>;
template class PageArray<uint32_t>;
template class PageArray<uint64_t>;

void Workspace::swapOld() {
    float *o = old.data();
    lm->foreach([o](LeafT &leaf, size_t n) {
        float *v = leaf.buffer().data();
        std::swap_ranges(v, v + LeafT::SIZE, o + n * LeafT::SIZE);
    });
}

StepStats evaluateEnergies(FloatGrid &phi, const StepParams &p, const std::vector<Ball> &balls,
                           const std::vector<PointKernel> &points, const DistanceField *dist) {
    StepParams q = p;
    q.dt = 0; // phi + 0*speed: no change, only the sums
    Workspace ws;
    return flowStep(phi, q, balls, points, dist, ws);
}

void snapshotFront(const FloatGrid &phi, FrontSnapshot &f, double reach, double scale) {
    f.scale = scale;
    const double h = phi.voxelSize()[0];
    const double r = std::min(reach, FrontSnapshot::kMaxReach);
    openvdb::tree::LeafManager<const TreeT> lm(phi.tree());
    f.leaves = lm.leafCount();
    f.mask.resize(f.leaves * 8);
    f.start.resize(f.leaves + 1);
    uint64_t *mask = f.mask.data();
    uint32_t *start = f.start.data();
    lm.foreach([&](const LeafT &leaf, size_t n) {
        uint64_t *m = mask + n * 8;
        std::fill(m, m + 8, uint64_t(0));
        for (auto it = leaf.cbeginValueOn(); it; ++it)
            if (std::fabs(*it / h) < r) m[it.pos() >> 6] |= uint64_t(1) << (it.pos() & 63);
        uint32_t c = 0;
        for (int w = 0; w < 8; ++w) c += uint32_t(__builtin_popcountll(m[w]));
        start[n + 1] = c;
    });
    start[0] = 0;
    for (size_t n = 0; n < f.leaves; ++n) start[n + 1] += start[n];
    f.q.resize(start[f.leaves]);
    int16_t *q = f.q.data();
    lm.foreach([&](const LeafT &leaf, size_t n) {
        const uint64_t *m = mask + n * 8;
        const float *v = leaf.buffer().data();
        uint32_t k = start[n];
        for (int w = 0; w < 8; ++w)
            for (uint64_t b = m[w]; b; b &= b - 1) {
                const int off = w * 64 + __builtin_ctzll(b);
                q[k++] = int16_t(std::lround(double(v[off]) / h * scale));
            }
    });
}

void FrontSnapshot::unpack(size_t n, float *out, float h) const {
    const uint64_t *m = mask.data() + n * 8;
    const int16_t *v = q.data() + start.data()[n];
    const float s = float(h / scale);
    for (int w = 0; w < 8; ++w)
        for (uint64_t b = m[w]; b; b &= b - 1) out[w * 64 + __builtin_ctzll(b)] = float(*v++) * s;
}

double maxInterfaceChange(const FloatGrid &now, const FrontSnapshot &f, const PointMask *skip) {
    const double h = now.voxelSize()[0];
    openvdb::tree::LeafManager<const TreeT> lm(now.tree());
    if (lm.leafCount() != f.leaves) return std::numeric_limits<double>::max();
    const uint64_t *mask = f.mask.data();
    const uint32_t *start = f.start.data();
    const int16_t *q = f.q.data();
    std::vector<double> m(lm.leafCount(), 0.0);
    lm.foreach([&](const LeafT &leaf, size_t n) {
        const uint64_t *mk = mask + n * 8;
        const uint64_t *sk = skip ? skip->find(leaf.origin()) : nullptr;
        double mm = 0;
        for (auto it = leaf.cbeginValueOn(); it; ++it) {
            const double v = *it / h;
            if (std::fabs(v) >= 1.0) continue;
            const openvdb::Index off = it.pos();
            if (maskBit(sk, off)) continue;
            const int w = int(off >> 6);
            const uint64_t bit = uint64_t(1) << (off & 63);
            if (!(mk[w] & bit)) {
                mm = 1e3; // was reach voxels away or more
                break;
            }
            uint32_t k = start[n];
            for (int u = 0; u < w; ++u) k += uint32_t(__builtin_popcountll(mk[u]));
            k += uint32_t(__builtin_popcountll(mk[w] & (bit - 1)));
            mm = std::max(mm, std::fabs(v - q[k] / f.scale));
        }
        m[n] = mm;
    });
    double r = 0;
    for (double v : m) r = std::max(r, v);
    return r;
}

double volume(const FloatGrid &phi) {
    // LevelSetMeasure throws on a grid without active voxels (a surface
    // that shrank away: the flow reports that as a fault itself).
    if (phi.tree().activeLeafVoxelCount() == 0) return 0.0;
    return openvdb::tools::levelSetVolume(phi, true);
}

double stableDt(double h, double b, double a, double cfl) {
    double dt = std::numeric_limits<double>::max();
    if (b > 0) dt = std::min(dt, h * h / (6.0 * b));
    if (a > 0) dt = std::min(dt, h / a);
    return cfl * dt;
}

void setTimeStep(StepParams &p, double h, double b, double a, bool balls, double cfl) {
    p.bulkStiffness = 12.0 * b / (h * h);
    if (p.precondition) {
        // The mobility brings every voxel to the bulk term's stiffness: a
        // stage's explicit limit is the bulk's, 2/(12 b/h^2), whatever the
        // normal and point terms' weights.
        const int S = std::max(1, p.stages);
        const double e1 = cfl * 2.0 / p.bulkStiffness;
        p.dt = e1 * 0.5 * (double(S) * S + S);
        if (a > 0) p.dt = std::min(p.dt, cfl * h / a);
        // The fewest stages stable over the step the advective limit left.
        const double e = p.dt / e1;
        int s = 1;
        while (s < S && 0.5 * (double(s) * s + s) < e * (1.0 - 1e-12)) ++s;
        p.stages = s;
        p.normalSubsteps = 1;
        return;
    }
    p.stages = 1;
    p.dt = stableDt(h, std::max(b, balls ? p.wNormal / kMaxNormalSubsteps : 0.0), a, cfl);
    p.normalSubsteps = 1;
    if (p.wNormal > 0 && p.dt > 0) {
        const double s = stableDt(h, p.wNormal, 0.0, cfl);
        p.normalSubsteps = std::max(1, int(std::ceil(p.dt / s * (1.0 - 1e-12))));
    }
}

} // namespace nb
} // namespace vsi
