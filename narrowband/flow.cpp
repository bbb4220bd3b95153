// The explicit flow step of (14) / (15) on the narrow band.
//
//   dphi/dt = alpha*kappa|grad phi|                 smoothing (area), or
//             alpha*(kappa - kappaBar)|grad phi|    area at fixed volume
//           + wN * div(n - N)|grad phi|             normal term, on the balls
//           + wZ * (grad d . grad phi + d kappa|grad phi|)   Zhao (15) / (8)
//           - point term (11), integrated exactly afterwards
//
// (1+alpha)kappa - div N = alpha*kappa + div(n - N) because N = n outside the
// balls (docs/method.md, One step), so the normal term is non-zero only on
// the balls and their one-voxel halo. The smoothing models and point terms
// are types in terms.hpp.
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
template <typename Acc> inline Vec3 centralGrad(const Acc &acc, const Coord &p, double h) {
    return Vec3(acc.getValue(p.offsetBy(1, 0, 0)) - acc.getValue(p.offsetBy(-1, 0, 0)),
                acc.getValue(p.offsetBy(0, 1, 0)) - acc.getValue(p.offsetBy(0, -1, 0)),
                acc.getValue(p.offsetBy(0, 0, 1)) - acc.getValue(p.offsetBy(0, 0, -1))) /
           (2.0 * h);
}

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

// The normal term on the balls, split from the bulk step and sub-cycled:
// wN div(n - N)|grad phi| is a curvature term of weight wN on the balls
// only, so it alone needs the small explicit step h^2/(6 wN); the bulk
// takes the step of alpha. V = n - N on the ball voxels (N of the nearest
// ball centre where balls overlap), zero elsewhere; the speed
// div(V)|grad phi| on the balls and their face halo.
//
// Built once per step (the balls move with the ray hits only between
// steps): the ball voxels, their halo and the halo's face neighbours, as
// compact arrays with neighbour indices, so that each sub-step is a few
// array passes (serial: the balls hold a few thousand voxels; fixed order,
// so the sums are deterministic).
struct BallStencil {
    std::vector<Coord> ijk;             // every voxel read: halo first, then its neighbours
    std::vector<std::array<int, 6>> nb; // face neighbours (indices into ijk), halo voxels only
    size_t nHalo = 0;                   // ijk[0, nHalo): voxels that move (active)
    std::vector<int> owned;             // indices of the ball voxels (subset of the halo)
    std::vector<int> ball;              // their ball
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
        const Coord lo(int(std::floor(c.x() - r)), int(std::floor(c.y() - r)),
                       int(std::floor(c.z() - r)));
        const Coord hi(int(std::ceil(c.x() + r)), int(std::ceil(c.y() + r)),
                       int(std::ceil(c.z() + r)));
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
        if (std::fabs(f0[i]) < h) maxMove = std::max(maxMove, std::fabs(double(f[i]) - f0[i]) / h);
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
// v(dx, dy, dz) (floats: the differences are taken in float; world units): alpha*kappa|grad phi| (minus kappaBar|grad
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
        kGrad = num / g2 * invH2;   // kappa |grad phi|, world units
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
    const Coord lo(int(std::floor(c.x() - R)), int(std::floor(c.y() - R)),
                   int(std::floor(c.z() - R)));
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
    lm.foreach ([&](ILeafT &leaf, size_t n) {
        ConstAccessor pacc(phi.tree());
        for (auto it = leaf.beginValueOn(); it; ++it) {
            const Coord p = it.getCoord();
            const Vec3 x = Vec3(p.x(), p.y(), p.z()) * h;
            double best = std::numeric_limits<double>::max();
            int bi = 0;
            for (size_t i = 0; i < points.size(); ++i) {
                const double d2 = (x - points[i]).lengthSqr();
                if (d2 < best) {
                    best = d2;
                    bi = int(i);
                }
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

// The normal term's part of a step. Explicit, it is split off (Strang:
// half, the bulk step, half; second order in dt, so the split scheme's
// equilibrium stays within O(dt^2) of the flow's) and sub-cycled at its
// own stable step. Preconditioned (the stage path) it is part of every
// stage instead, unsplit and slowed by its mobility: over a super-step
// split parts would each relax on their own (docs/method.md).
struct NormalPart {
    bool on = false, split = false;
    BallStencil bs;
    int mHalf = 1, mAll = 2;     // sub-steps of each half, of the step
    double firstMove = 0;        // split: the first half's largest interface move
    std::vector<float> f, speed; // unsplit: stencil values and speed of the current stage
    std::vector<openvdb::Vec3s> V;
};

// Builds the stencil on the state before the step; split, applies the
// first half of the sub-steps; unsplit, the speed at Y0. E_N into eN.
void normalBegin(FloatGrid &phi, const StepParams &p, const std::vector<Ball> &balls, Workspace &ws,
                 NormalPart &N, double &eN) {
    N.on = p.wNormal > 0 && !balls.empty();
    N.split = N.on && !p.precondition;
    N.mHalf = (std::max(1, p.normalSubsteps) + 1) / 2;
    N.mAll = 2 * N.mHalf;
    if (!N.on) return;
    N.bs = ballStencil(phi, balls, ws.stencil);
    double e = 0;
    if (N.split) {
        applyNormalSubsteps(phi, N.bs, balls, p.wNormal, p.dt / N.mAll, N.mHalf, e, N.firstMove);
    } else {
        stencilValues(phi, N.bs, N.f);
        N.speed.resize(N.bs.nHalo);
        N.V.assign(N.bs.nHalo, openvdb::Vec3s(0.0f));
        normalSpeed(N.f, N.bs, balls, phi.voxelSize()[0], N.V, N.speed, &e);
    }
    eN = e;
}

// Preconditioning (the stage path): each voxel's speed scaled by its
// mobility, by whether it is on the balls (their stencil's moving voxels)
// and on the point supports.
struct Mobility {
    bool on = false;
    double mob[4] = {1, 1, 1, 1}; // [onBall + 2 onPoint]
    PointMask ballMask;
    std::vector<float> normal, point; // per ball-stencil voxel, per point-support voxel
};

Mobility mobility(const StepParams &p, double h, const NormalPart &N, bool pointsInStages,
                  const PointMask &pointMask, const std::vector<PointKernel> &points) {
    Mobility M;
    M.on = p.precondition && p.bulkStiffness > 0;
    if (!M.on) return M;
    const double D0 = p.bulkStiffness, nS = 12.0 * p.wNormal / (h * h);
    const double pS = pointsInStages ? p.pointStiffness : 0.0;
    for (int f = 0; f < 4; ++f) M.mob[f] = D0 / (D0 + ((f & 1) ? nS : 0.0) + ((f & 2) ? pS : 0.0));
    const BallStencil &bs = N.bs;
    if (N.on) {
        M.ballMask = voxelMask(std::vector<Coord>(bs.ijk.begin(), bs.ijk.begin() + long(bs.nHalo)));
        M.normal.resize(bs.nHalo);
        for (size_t i = 0; i < bs.nHalo; ++i)
            M.normal[i] =
                float(M.mob[1 + (pointsInStages && maskHas(pointMask, bs.ijk[i]) ? 2 : 0)]);
    }
    if (pointsInStages)
        for (const PointKernel &k : points)
            for (const Coord &c : k.ijk)
                M.point.push_back(float(M.mob[2 + (maskHas(M.ballMask, c) ? 1 : 0)]));
    return M;
}

// The first stage's sums, per leaf (added in leaf order afterwards), and
// whether each leaf stayed finite.
struct LeafSums {
    std::vector<double> area, karea, zE, move;
    std::vector<char> finite;
    explicit LeafSums(size_t n)
        : area(n, 0.0), karea(n, 0.0), zE(n, 0.0), move(n, 0.0), finite(n, 1) {}
};

// One stage of the bulk step on one leaf (a LeafManager op): reads Y(j-1)
// from the leaves (a dense 10^3 copy of the leaf and its halo) and Y(j-2)
// from the second buffer, writes Y(j) into the second buffer (dt = 0: a
// scratch copy, only the sums). The first stage also sums the energies.
template <typename Smoothing> struct BulkStage {
    const FloatGrid &phi;
    const StepParams &p;
    const DistanceField *dist;
    const PointMask *supp; // point supports, left out of maxKernelMove
    const Mobility &M;
    const PointMask *ballMask;  // non-null: mobility on the balls
    const PointMask *pointMask; // non-null: mobility on the point supports
    float *second;              // the second buffer (nullptr: dt = 0)
    LeafSums &sums;
    bool first;
    double mu, nu, dtj, h;

    void operator()(LeafT &leaf, size_t n) const {
        const double h3 = h * h * h, w = 1.5 * h, dt = p.dt;
        // Dense copy of the leaf and its one-voxel halo: B(i,j,k), i in [-1,8].
        float B[10][10][10];
        const Coord o = leaf.origin();
        const float *src = leaf.buffer().data();
        denseWithHalo(phi.tree(), leaf, B);
        const uint64_t *sLeaf = supp ? supp->find(o) : nullptr;
        const uint64_t *bLeaf = ballMask ? ballMask->find(o) : nullptr;
        const uint64_t *pLeaf = pointMask ? pointMask->find(o) : nullptr;
        const auto *dLeaf = dist ? dist->nearest->tree().probeConstLeaf(o) : nullptr;
        float scratch[LeafT::SIZE], prev[LeafT::SIZE];
        float *dst = second ? second + n * LeafT::SIZE : scratch;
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
                [&](int dx, int dy, int dz) { return B[x + dx][y + dy][z + dz]; }, p, h, dist, ijk,
                nearest);
            double speed = bsp.speed;
            if (bLeaf || pLeaf) speed *= M.mob[mobilityClass(bLeaf, pLeaf, off)];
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
            sums.area[n] = sArea;
            sums.karea[n] = sK;
            sums.zE[n] = sZ;
            sums.move[n] = sMove;
        }
        sums.finite[n] = ok;
    }
};

// The normal term's part of a stage (unsplit), from Y(j-1)'s speed.
void addNormalStage(FloatGrid &phi, const StepParams &p, const NormalPart &N, const Mobility &M,
                    double dtj) {
    auto acc = phi.getAccessor();
    const BallStencil &bs = N.bs;
    for (size_t i = 0; i < bs.nHalo; ++i)
        if (p.interior.empty() || p.interior.isInside(bs.ijk[i]))
            acc.setValueOnly(bs.ijk[i],
                             float(acc.getValue(bs.ijk[i]) +
                                   dtj * p.wNormal * N.speed[i] * (M.on ? M.normal[i] : 1.0f)));
}

// The point term's part of a stage, from Y(j-1)'s speeds sPoint.
void addPointStage(FloatGrid &phi, const std::vector<PointKernel> &points,
                   const std::vector<float> &sPoint, const Mobility &M, double dtj) {
    auto acc = phi.getAccessor();
    size_t q = 0;
    for (const PointKernel &k : points)
        for (size_t i = 0; i < k.ijk.size(); ++i, ++q)
            if (sPoint[q] != 0.0f && acc.isValueOn(k.ijk[i]))
                acc.setValueOnly(k.ijk[i], float(acc.getValue(k.ijk[i]) +
                                                 dtj * sPoint[q] * (M.on ? M.point[q] : 1.0f)));
}

// How far the zero set moved in the step (StepStats maxChange,
// meanChange), a LeafManager op: on each grid edge inside a leaf that the
// zero set crosses before and after the step, the crossing's position
// (linear in phi along the edge) before and after. Not phi's change near
// the zero set, which does not vanish at rest (docs/method.md,
// Equilibrium). The state before: the second buffer (after the swap), or
// for a multi-stage step the snapshot y0.
struct ZeroSetMotion {
    const StepParams &p;
    const float *second;
    const FrontSnapshot *y0;
    const Mobility &M;
    const PointMask *ballMask, *pointMask; // non-null: mobility classes
    double h;
    std::vector<double> &mx, &sum;
    std::vector<size_t> &cnt;

    void operator()(const LeafT &leaf, size_t n) const {
        const float *now = leaf.buffer().data();
        const float *old = second + n * LeafT::SIZE;
        float fromY0[LeafT::SIZE];
        if (y0) {
            // NaN where the snapshot kept nothing: that edge is left out.
            std::fill(fromY0, fromY0 + LeafT::SIZE, std::numeric_limits<float>::quiet_NaN());
            y0->unpack(n, fromY0, float(h));
            old = fromY0;
        }
        const auto &on = leaf.getValueMask();
        const bool edge = !p.interior.empty() && !p.interior.isInside(leaf.getNodeBoundingBox());
        const uint64_t *bLeaf = ballMask ? ballMask->find(leaf.origin()) : nullptr;
        const uint64_t *pLeaf = pointMask ? pointMask->find(leaf.origin()) : nullptr;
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
                // Preconditioned: the crossing's shift times the normal's
                // component along the edge (|a1 - b1|/h, at most 1), the
                // motion along the normal; an edge nearly in the surface
                // would otherwise slide far for a tiny motion
                // (docs/method.md). The explicit path keeps the plain shift.
                const double d = std::fabs(a1 / (a1 - b1) - a0 / (a0 - b0)) *
                                 (p.precondition ? std::min(1.0, std::fabs(a1 - b1) / h) : 1.0);
                m = std::max(m, d);
                // The mean (the stop rule's) is of the flow's own speed:
                // the motion over the voxel's mobility. The largest (the
                // stage count's) is of the motion.
                sm += d / M.mob[mobilityClass(bLeaf, pLeaf, off)];
                ++c;
            }
        }
        mx[n] = m;
        sum[n] = sm;
        cnt[n] = c;
    }
};

// The explicit (or preconditioned multi-stage) step for one smoothing
// model and one point term (flowStep's dispatch). Time levels: Y0 the
// state on entry, Y(j) after stage j; the leaves hold the newest.
template <typename Smoothing, typename Term>
StepStats explicitStep(FloatGrid &phi, const StepParams &p, const std::vector<Ball> &balls,
                       const std::vector<PointKernel> &points, const DistanceField *dist,
                       Workspace &ws) {
    StepStats st;
    const double h = phi.voxelSize()[0], h3 = h * h * h;
    const double dt = p.dt;
    const bool write = dt > 0;

    // 1. Normal term, first half (split) or its speed at Y0 (unsplit).
    //    Leaves: Y0 (split: Y0 after the first half).
    NormalPart N;
    normalBegin(phi, p, balls, ws, N, st.eNormal);

    // 2. The point term's energy, before its update.
    {
        auto acc0 = phi.getConstAccessor();
        for (const PointKernel &k : points) Term::energy(acc0, k, p, h3, st.ePoint);
    }

    // 3. The workspace: the point supports' mask (left out of
    //    maxKernelMove: there curvature and pull balance at rest, and a
    //    rebuild before the pull has made its zero crossing would erase
    //    it), the leaf manager, the second buffer (one array kept between
    //    steps: docs/bench.md, Memory).
    if (!points.empty() && !ws.pointMaskMade) {
        ws.pointMask = pointMask(points);
        ws.pointMaskMade = true;
    }
    const PointMask *supp =
        (!points.empty() && p.wPoint > 0 && Term::kSupport) ? &ws.pointMask : nullptr;
    if (!ws.lm) ws.lm.reset(new openvdb::tree::LeafManager<TreeT>(phi.tree()));
    openvdb::tree::LeafManager<TreeT> &lm = *ws.lm;
    const size_t nLeaves = lm.leafCount();
    if (write) ws.old.resize(nLeaves * LeafT::SIZE);
    LeafSums sums(nLeaves);

    // 4. The bulk step: one explicit step, or (preconditioned) S stages of
    //    the first-order Runge-Kutta-Legendre scheme (RKL1, Meyer, Balsara
    //    & Aslam 2012) over dt, stable up to (S^2+S)/2 explicit steps:
    //    Y1 = Y0 + w1 dt F(Y0), Yj = mu_j Y(j-1) + nu_j Y(j-2) + mu_j w1 dt
    //    F(Y(j-1)), mu_j = (2j-1)/j, nu_j = (1-j)/j, w1 = 2/(S^2+S).
    const int S = p.precondition ? std::max(1, p.stages) : 1;
    const double w1 = 2.0 / (double(S) * S + S);
    FrontSnapshot *y0 = (p.measureChange && S > 1 && write) ? &ws.y0 : nullptr;
    if (y0) snapshotFront(phi, *y0, 1.5, 4096);
    const bool pointsInStages = p.precondition && p.wPoint > 0 && Term::kSupport && write;
    const Mobility M = mobility(p, h, N, pointsInStages, ws.pointMask, points);
    const PointMask *ballMob = M.on && N.on ? &M.ballMask : nullptr;
    const PointMask *pointMob = M.on && pointsInStages ? &ws.pointMask : nullptr;
    std::vector<float> sPoint;
    for (int j = 1; j <= S; ++j) {
        // Stage j. Before: leaves Y(j-1), second buffer Y(j-2). After the
        // swap: leaves Y(j), second buffer Y(j-1).
        const bool first = j == 1;
        if (pointsInStages) pointSpeeds<Term>(phi, points, p, sPoint); // from Y(j-1)
        const double mu = first ? 1.0 : (2.0 * j - 1.0) / j, nu = first ? 0.0 : (1.0 - j) / j;
        const double dtj = mu * w1 * dt;
        lm.foreach (BulkStage<Smoothing>{phi, p, dist, supp, M, ballMob, pointMob,
                                         write ? ws.old.data() : nullptr, sums, first, mu, nu, dtj,
                                         h});
        if (write) ws.swapOld();
        for (size_t n = 0; n < nLeaves; ++n) {
            if (first) {
                st.area += sums.area[n];
                st.kappaArea += sums.karea[n];
                st.maxKernelMove = std::max(st.maxKernelMove, sums.move[n]);
                if (!Term::kSupport) st.ePoint += p.wPoint * sums.zE[n];
            }
            if (!sums.finite[n]) st.finite = false;
        }
        // A fault stops the stages: undoStep() then returns Y(j-1).
        if (!st.finite || !write) break;
        // The stage's normal and point parts (from Y(j-1)'s speeds) into
        // Y(j), its ghost voxels, and the normal speed at Y(j).
        if (N.on && !N.split) addNormalStage(phi, p, N, M, dtj);
        if (pointsInStages) addPointStage(phi, points, sPoint, M, dtj);
        if (j < S && !p.interior.empty()) applyNeumann(phi, p.interior, lm);
        if (N.on && !N.split && j < S) {
            stencilValues(phi, N.bs, N.f);
            normalSpeed(N.f, N.bs, balls, h, N.V, N.speed, nullptr);
        }
    }

    // 5. Normal term, second half (split). Leaves: Y1 after it.
    if (N.split) {
        double eN = 0, mv = 0;
        applyNormalSubsteps(phi, N.bs, balls, p.wNormal, dt / N.mAll, N.mHalf, eN, mv);
        st.maxKernelMove = std::max(st.maxKernelMove, std::max(N.firstMove, mv));
    }

    // 6. Point term, integrated exactly over dt (serial: tens of points);
    //    preconditioned, it was in every stage.
    if (dt > 0 && p.wPoint > 0 && !pointsInStages) {
        auto acc = phi.getAccessor();
        for (const PointKernel &k : points) Term::update(acc, k, p, dt, h3);
    }

    // 7. Zero flux at the domain's faces: the ghost voxels of the new state.
    if (!p.interior.empty() && dt > 0) applyNeumann(phi, p.interior, lm);

    // 8. The zero set's motion: the second buffer still holds the state
    //    before the last stage (Y0 for one stage; y0 otherwise).
    if (p.measureChange && write) {
        std::vector<double> mx(nLeaves, 0.0), sum(nLeaves, 0.0);
        std::vector<size_t> cnt(nLeaves, 0);
        lm.foreach (ZeroSetMotion{p, ws.old.data(), y0, M, ballMob, pointMob, h, mx, sum, cnt});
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
    lm->foreach ([o](LeafT &leaf, size_t n) {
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
    lm.foreach ([&](const LeafT &leaf, size_t n) {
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
    lm.foreach ([&](const LeafT &leaf, size_t n) {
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
    lm.foreach ([&](const LeafT &leaf, size_t n) {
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
