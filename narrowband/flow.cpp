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

#include <openvdb/tools/LevelSetMeasure.h>
#include <openvdb/tree/LeafManager.h>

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
// Turns every active voxel of a scratch grid off (back to its background),
// keeping its nodes allocated.
template <typename GridT>
void resetScratch(typename GridT::Ptr &g, const typename GridT::ValueType &bg) {
    if (!g) {
        g = GridT::create(bg);
        return;
    }
    for (auto it = g->tree().beginLeaf(); it; ++it) {
        for (auto v = it->beginValueOn(); v; ++v) it->setValueOff(v.pos(), bg);
    }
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
                        Workspace::NormalScratch &ws) {
    BallStencil S;
    const double h = phi.voxelSize()[0];
    resetScratch<FloatGrid>(ws.dist, std::numeric_limits<float>::max());
    resetScratch<openvdb::Int32Grid>(ws.owner, -1);
    resetScratch<openvdb::Int32Grid>(ws.index, -1);
    auto acc = phi.getConstAccessor();
    // Owner: nearest ball centre (distance in voxels, ball index).
    auto dAcc = ws.dist->getAccessor();
    auto oAcc = ws.owner->getAccessor();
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
                    if (d < dAcc.getValue(p)) {
                        dAcc.setValueOn(p, float(d));
                        oAcc.setValueOn(p, int(b));
                    }
                }
    }
    auto iAcc = ws.index->getAccessor();
    auto add = [&](const Coord &p) {
        const int i = iAcc.getValue(p);
        if (i >= 0) return i;
        const int n = int(S.ijk.size());
        iAcc.setValueOn(p, n);
        S.ijk.push_back(p);
        return n;
    };
    for (auto it = ws.owner->tree().cbeginValueOn(); it; ++it) {
        S.owned.push_back(add(it.getCoord()));
        S.ball.push_back(*it);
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

// m sub-steps of wN div(n - N)|grad phi| of length dts on the stencil's
// halo voxels. E_N of the state before (over the ball voxels) in eN; the
// largest total change of an interface voxel, in voxels, in maxMove.
void applyNormalSubsteps(FloatGrid &phi, const BallStencil &S, const std::vector<Ball> &balls,
                    double wN, double dts, int m, double &eN, double &maxMove) {
    const double h = phi.voxelSize()[0], h3 = h * h * h, w = 1.5 * h;
    auto acc = phi.getAccessor();
    std::vector<float> f(S.ijk.size()), f0(S.nHalo);
    for (size_t i = 0; i < S.ijk.size(); ++i) f[i] = acc.getValue(S.ijk[i]);
    std::copy(f.begin(), f.begin() + S.nHalo, f0.begin());
    std::vector<openvdb::Vec3s> V(S.nHalo, openvdb::Vec3s(0.0f));
    std::vector<float> speed(S.nHalo);
    eN = 0;
    auto grad = [&](size_t i) {
        const std::array<int, 6> &n = S.nb[i];
        return Vec3(f[n[0]] - f[n[1]], f[n[2]] - f[n[3]], f[n[4]] - f[n[5]]) / (2.0 * h);
    };
    for (int s = 0; s < m; ++s) {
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
            if (s == 0) eN += (1.0 - N.dot(n)) * smearedDelta(f[i], w) * gl * h3;
        }
        if (dts <= 0) break;
        auto Vat = [&](int j) { return size_t(j) < S.nHalo ? V[size_t(j)] : openvdb::Vec3s(0.0f); };
        for (size_t i = 0; i < S.nHalo; ++i) {
            const std::array<int, 6> &n = S.nb[i];
            const double div = (Vat(n[0])[0] - Vat(n[1])[0] + Vat(n[2])[1] - Vat(n[3])[1] +
                                Vat(n[4])[2] - Vat(n[5])[2]) /
                               (2.0 * h);
            speed[i] = float(div * grad(i).length());
        }
        for (size_t i = 0; i < S.nHalo; ++i) f[i] = float(f[i] + dts * wN * speed[i]);
    }
    maxMove = 0;
    for (size_t i = 0; i < S.nHalo; ++i) {
        if (std::fabs(f0[i]) < h)
            maxMove = std::max(maxMove, std::fabs(double(f[i]) - f0[i]) / h);
        if (dts > 0) acc.setValueOnly(S.ijk[i], f[i]);
    }
}

} // namespace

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
        auto pacc = phi.getConstAccessor();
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

openvdb::BoolGrid::Ptr pointMask(const std::vector<PointKernel> &points) {
    openvdb::BoolGrid::Ptr m = openvdb::BoolGrid::create(false);
    auto acc = m->getAccessor();
    for (const PointKernel &k : points)
        for (const Coord &c : k.ijk) acc.setValueOn(c, true);
    return m;
}

StepStats flowStep(FloatGrid &phi, const StepParams &p, const std::vector<Ball> &balls,
                   const std::vector<PointKernel> &points, const DistanceField *dist,
                   Workspace &ws) {
    StepStats st;
    const double h = phi.voxelSize()[0], h3 = h * h * h, invH2 = 1.0 / (h * h), w = 1.5 * h;
    const double dt = p.dt;

    // The normal term's stencil, on the state before the step, and the
    // first half of its sub-steps (Strang splitting: half the normal term,
    // the bulk step, the other half; second order in dt, so the split
    // scheme's equilibrium stays within O(dt^2) of the flow's).
    const bool normal = p.wNormal > 0 && !balls.empty();
    BallStencil bs;
    const int mHalf = (std::max(1, p.normalSubsteps) + 1) / 2, mAll = 2 * mHalf;
    double mvNormal = 0;
    if (normal) {
        bs = ballStencil(phi, balls, ws.normal);
        double eN = 0;
        applyNormalSubsteps(phi, bs, balls, p.wNormal, dt / mAll, mHalf, eN, mvNormal);
        st.eNormal = eN;
    }

    // Energy of the point term before the update (all variants).
    auto acc0 = phi.getConstAccessor();
    if (p.pointTerm == POINT_KERNEL) {
        for (const PointKernel &k : points) {
            double s0 = 0, s1 = 0;
            for (size_t i = 0; i < k.ijk.size(); ++i)
                if (acc0.isValueOn(k.ijk[i])) {
                    s0 += k.w[i] * acc0.getValue(k.ijk[i]);
                    s1 += k.w[i];
                }
            const double pe = s1 > 0 ? s0 / s1 : acc0.getValue(k.ijk.empty() ? Coord() : k.ijk[0]);
            st.ePoint += 0.5 * p.wPoint * pe * pe;
        }
    } else if (p.pointTerm == POINT_SAMPLE) {
        for (const PointKernel &k : points) {
            double pe = 0;
            for (int q = 0; q < 8; ++q) pe += k.tri[q] * acc0.getValue(k.corner[q]);
            st.ePoint += 0.5 * p.wPoint * pe * pe;
        }
    } else if (p.pointTerm == POINT_PAPER) {
        for (const PointKernel &k : points)
            for (size_t i = 0; i < k.ijk.size(); ++i) {
                const double v = acc0.getValue(k.ijk[i]);
                st.ePoint += 0.5 * p.wPoint * v * v * k.w[i] * h3;
            }
    }

    // Voxels of the point supports are left out of maxKernelMove: there the
    // curvature and the point pull balance at rest, and the pull lies well
    // inside the band (captured points only), so it never needs a rebuild;
    // a rebuild while the pull has not yet made a zero crossing would erase it.
    if (!points.empty() && !ws.pointMask) ws.pointMask = pointMask(points);
    const openvdb::BoolTree *suppTree =
        (!points.empty() && p.wPoint > 0 && p.pointTerm != POINT_ZHAO) ? &ws.pointMask->tree() : nullptr;

    if (!ws.lm) ws.lm.reset(new openvdb::tree::LeafManager<TreeT>(phi.tree(), 1));
    openvdb::tree::LeafManager<TreeT> &lm = *ws.lm;
    const size_t nLeaves = lm.leafCount();
    std::vector<double> area(nLeaves, 0.0), karea(nLeaves, 0.0), zE(nLeaves, 0.0),
        move(nLeaves, 0.0);
    std::vector<char> finite(nLeaves, 1);

    lm.foreach([&](LeafT &leaf, size_t n) {
        // Dense copy of the leaf and its one-voxel halo: B(i,j,k), i in [-1,8].
        float B[10][10][10];
        const Coord o = leaf.origin();
        const float *src = leaf.buffer().data();
        auto acc = phi.getConstAccessor();
        for (int i = -1; i <= 8; ++i)
            for (int j = -1; j <= 8; ++j)
                for (int k = -1; k <= 8; ++k) {
                    float v;
                    if (i >= 0 && i < 8 && j >= 0 && j < 8 && k >= 0 && k < 8)
                        v = src[(i << 6) | (j << 3) | k];
                    else
                        v = acc.getValue(o.offsetBy(i, j, k));
                    B[i + 1][j + 1][k + 1] = v;
                }
        const auto *sLeaf = suppTree ? suppTree->probeConstLeaf(o) : nullptr;
        const auto *dLeaf = dist ? dist->nearest->tree().probeConstLeaf(o) : nullptr;
        float *dst = lm.getBuffer(n, 1).data();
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
            const double Dx = 0.5 * (B[x + 1][y][z] - B[x - 1][y][z]);
            const double Dy = 0.5 * (B[x][y + 1][z] - B[x][y - 1][z]);
            const double Dz = 0.5 * (B[x][y][z + 1] - B[x][y][z - 1]);
            const double Dxx = B[x + 1][y][z] - 2 * c + B[x - 1][y][z];
            const double Dyy = B[x][y + 1][z] - 2 * c + B[x][y - 1][z];
            const double Dzz = B[x][y][z + 1] - 2 * c + B[x][y][z - 1];
            const double Dxy = 0.25 * (B[x + 1][y + 1][z] - B[x + 1][y - 1][z] -
                                       B[x - 1][y + 1][z] + B[x - 1][y - 1][z]);
            const double Dxz = 0.25 * (B[x + 1][y][z + 1] - B[x + 1][y][z - 1] -
                                       B[x - 1][y][z + 1] + B[x - 1][y][z - 1]);
            const double Dyz = 0.25 * (B[x][y + 1][z + 1] - B[x][y + 1][z - 1] -
                                       B[x][y - 1][z + 1] + B[x][y - 1][z - 1]);
            const double g2 = Dx * Dx + Dy * Dy + Dz * Dz;
            double kGrad = 0, grad = 0, kappa = 0;
            if (g2 > 1e-20 * h * h) {
                const double num = Dx * Dx * (Dyy + Dzz) + Dy * Dy * (Dxx + Dzz) +
                                   Dz * Dz * (Dxx + Dyy) -
                                   2 * (Dx * Dy * Dxy + Dx * Dz * Dxz + Dy * Dz * Dyz);
                kGrad = num / g2 * invH2;    // kappa |grad phi|, world units
                grad = std::sqrt(g2) / h;    // |grad phi|
                kappa = kGrad / grad;
            }
            double speed = p.alpha * (p.volume ? kGrad - p.kappaBar * grad : kGrad);
            if (dLeaf && p.wZhao > 0 && dLeaf->getValue(off) >= 0) {
                const Vec3 xy = Vec3(o.x() + x - 1, o.y() + y - 1, o.z() + z - 1) * h -
                                dist->points[size_t(dLeaf->getValue(off))];
                const double d = xy.length();
                const Vec3 gd = d > 0 ? xy / d : Vec3(0.0);
                // Upwind grad phi for the advection grad d . grad phi
                // (velocity -grad d): backward difference where gd < 0.
                const double px = gd[0] < 0 ? c - B[x - 1][y][z] : B[x + 1][y][z] - c;
                const double py = gd[1] < 0 ? c - B[x][y - 1][z] : B[x][y + 1][z] - c;
                const double pz = gd[2] < 0 ? c - B[x][y][z - 1] : B[x][y][z + 1] - c;
                const double adv = (gd[0] * px + gd[1] * py + gd[2] * pz) / h;
                speed += p.wZhao * (adv + d * kGrad);
                sZ += d * smearedDelta(c, w) * grad * h3;
            }
            const double nv = c + dt * speed;
            dst[off] = float(nv);
            if (!std::isfinite(nv)) ok = false;
            const double del = smearedDelta(c, w) * grad * h3;
            sArea += del;
            sK += kappa * del;
            if (std::fabs(c) < h && !(sLeaf && sLeaf->isValueOn(off)))
                sMove = std::max(sMove, std::fabs(dt * speed) / h);
        }
        area[n] = sArea;
        karea[n] = sK;
        zE[n] = sZ;
        move[n] = sMove;
        finite[n] = ok;
    });
    lm.swapLeafBuffer(1);
    for (size_t n = 0; n < nLeaves; ++n) {
        st.area += area[n];
        st.kappaArea += karea[n];
        st.maxKernelMove = std::max(st.maxKernelMove, move[n]);
        if (!finite[n]) st.finite = false;
        if (p.pointTerm == POINT_ZHAO) st.ePoint += p.wPoint * zE[n];
    }

    // The second half of the normal term's sub-steps.
    if (normal) {
        double eN = 0, mv = 0;
        applyNormalSubsteps(phi, bs, balls, p.wNormal, dt / mAll, mHalf, eN, mv);
        st.maxKernelMove = std::max(st.maxKernelMove, std::max(mvNormal, mv));
    }

    // Point term, integrated exactly over dt (serial: tens of points).
    if (dt > 0 && p.wPoint > 0) {
        auto acc = phi.getAccessor();
        if (p.pointTerm == POINT_KERNEL) {
            // E_P = 1/2 sum_y phi_eps(y)^2, phi_eps(y) = sum_x w(x) phi(x) h^3.
            // Descent: dphi(x)/dt = -phi_eps(y) w(x); alone, phi_eps(y)
            // decays as exp(-c t), c = sum w^2 h^3, so the exact update is
            // phi -= phi_eps (1 - exp(-dt wP c))/c * w.
            // Over the active part of the support only (a point near the
            // band's edge): pe is the w-weighted mean of phi, c = S2/S1.
            for (const PointKernel &k : points) {
                double s0 = 0, s1 = 0, s2 = 0;
                for (size_t i = 0; i < k.ijk.size(); ++i)
                    if (acc.isValueOn(k.ijk[i])) {
                        s0 += k.w[i] * acc.getValue(k.ijk[i]);
                        s1 += k.w[i];
                        s2 += double(k.w[i]) * k.w[i];
                    }
                if (!(s1 > 0)) continue;
                const double pe = s0 / s1, c = s2 * h3 / (s1 * h3);
                if (!(std::fabs(pe) <= p.pointCapture)) continue;
                const double f = pe * (1.0 - std::exp(-dt * p.wPoint * c)) / c;
                for (size_t i = 0; i < k.ijk.size(); ++i)
                    if (acc.isValueOn(k.ijk[i]))
                        acc.setValueOnly(k.ijk[i], float(acc.getValue(k.ijk[i]) - f * k.w[i]));
            }
        } else if (p.pointTerm == POINT_SAMPLE) {
            // E_P = 1/2 sum_y phi(y)^2, (9) with phi(y) read trilinearly,
            // descended along the Gaussian profile w: phi -= f w drives
            // phi(y) to 0 at the rate wP c of the kernel variant, exactly:
            // phi(y) <- phi(y) exp(-dt wP c), f = phi(y)(1 - exp(..))/g.
            for (const PointKernel &k : points) {
                double pe = 0;
                for (int q = 0; q < 8; ++q) pe += k.tri[q] * acc.getValue(k.corner[q]);
                if (!(std::fabs(pe) <= p.pointCapture) || !(k.g > 0)) continue;
                const double f = pe * (1.0 - std::exp(-dt * p.wPoint * k.c)) / k.g;
                for (size_t i = 0; i < k.ijk.size(); ++i)
                    if (acc.isValueOn(k.ijk[i]))
                        acc.setValueOnly(k.ijk[i], float(acc.getValue(k.ijk[i]) - f * k.w[i]));
            }
        } else if (p.pointTerm == POINT_PAPER) {
            // (11): dphi/dt = -phi delta_eps(x, S): phi <- phi exp(-dt wP delta).
            for (const PointKernel &k : points)
                for (size_t i = 0; i < k.ijk.size(); ++i)
                    if (acc.isValueOn(k.ijk[i]))
                        acc.setValueOnly(k.ijk[i], float(acc.getValue(k.ijk[i]) *
                                                         std::exp(-dt * p.wPoint * k.w[i])));
        }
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
    if (p.measureChange) {
        std::vector<double> mx(nLeaves, 0.0), sum(nLeaves, 0.0);
        std::vector<size_t> cnt(nLeaves, 0);
        lm.foreach([&](const LeafT &leaf, size_t n) {
            const float *now = leaf.buffer().data();
            const float *old = lm.getBuffer(n, 1).data();
            const auto &on = leaf.getValueMask();
            const bool edge = !p.interior.empty() && !p.interior.isInside(leaf.getNodeBoundingBox());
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
                    if ((a0 < 0) == (b0 < 0) || (a1 < 0) == (b1 < 0)) continue;
                    const double d = std::fabs(a1 / (a1 - b1) - a0 / (a0 - b0));
                    m = std::max(m, d);
                    sm += d;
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

void undoStep(Workspace &ws) {
    if (ws.lm) ws.lm->swapLeafBuffer(1);
}

StepStats evaluateEnergies(FloatGrid &phi, const StepParams &p, const std::vector<Ball> &balls,
                           const std::vector<PointKernel> &points, const DistanceField *dist) {
    StepParams q = p;
    q.dt = 0; // phi + 0*speed: no change, only the sums
    Workspace ws;
    return flowStep(phi, q, balls, points, dist, ws);
}

FrontSnapshot snapshotFront(const FloatGrid &phi) {
    FrontSnapshot f;
    const double h = phi.voxelSize()[0];
    openvdb::tree::LeafManager<const TreeT> lm(phi.tree());
    f.leaves = lm.leafCount();
    f.q.resize(f.leaves * LeafT::SIZE);
    lm.foreach([&](const LeafT &leaf, size_t n) {
        const float *v = leaf.buffer().data();
        int8_t *q = f.q.data() + n * LeafT::SIZE;
        for (openvdb::Index i = 0; i < LeafT::SIZE; ++i)
            q[i] = int8_t(std::lround(std::max(-127.0, std::min(127.0, double(v[i]) / h * 32.0))));
    });
    return f;
}

double maxInterfaceChange(const FloatGrid &now, const FrontSnapshot &f) {
    const double h = now.voxelSize()[0];
    openvdb::tree::LeafManager<const TreeT> lm(now.tree());
    if (lm.leafCount() != f.leaves) return std::numeric_limits<double>::max();
    std::vector<double> m(lm.leafCount(), 0.0);
    lm.foreach([&](const LeafT &leaf, size_t n) {
        const int8_t *q = f.q.data() + n * LeafT::SIZE;
        double mm = 0;
        for (auto it = leaf.cbeginValueOn(); it; ++it) {
            const double v = *it / h;
            if (std::fabs(v) >= 1.0) continue;
            const int qi = q[it.pos()];
            // A clamped snapshot value was 4 voxels or more away.
            const double was = std::abs(qi) == 127 ? (qi > 0 ? 1e3 : -1e3) : qi / 32.0;
            mm = std::max(mm, std::fabs(v - was));
        }
        m[n] = mm;
    });
    double r = 0;
    for (double v : m) r = std::max(r, v);
    return r;
}

double volume(const FloatGrid &phi) { return openvdb::tools::levelSetVolume(phi, true); }

double stableDt(double h, double b, double a, double cfl) {
    double dt = std::numeric_limits<double>::max();
    if (b > 0) dt = std::min(dt, h * h / (6.0 * b));
    if (a > 0) dt = std::min(dt, h / a);
    return cfl * dt;
}

void setTimeStep(StepParams &p, double h, double b, double a, bool balls, double cfl) {
    p.dt = stableDt(h, std::max(b, balls ? p.wNormal / kMaxNormalSubsteps : 0.0), a, cfl);
    p.normalSubsteps = 1;
    if (p.wNormal > 0 && p.dt > 0) {
        const double s = stableDt(h, p.wNormal, 0.0, cfl);
        p.normalSubsteps = std::max(1, int(std::ceil(p.dt / s * (1.0 - 1e-12))));
    }
}

} // namespace nb
} // namespace vsi
