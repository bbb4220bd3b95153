// The bending model's outer loop and its linear solves (bending.hpp;
// docs/method.md, "Bending model").
#include "bending.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>

#ifdef __GLIBC__
#include <malloc.h>
#endif

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <unordered_map>

namespace vsi {
namespace nb {

namespace {

using Int32Tree = openvdb::Int32Tree;
using IdxAccessor = openvdb::tree::ValueAccessor<const Int32Tree, false>;

/// A least-squares row w (a . x - b)^2 over the unknowns.
struct Row {
    std::vector<int> idx;
    std::vector<double> a;
    double b = 0, w = 0;
    void add(int i, double c) {
        for (size_t k = 0; k < idx.size(); ++k)
            if (idx[k] == i) {
                a[k] += c;
                return;
            }
        idx.push_back(i);
        a.push_back(c);
    }
    double dot(const std::vector<double> &x) const {
        double s = 0;
        for (size_t k = 0; k < idx.size(); ++k) s += a[k] * x[idx[k]];
        return s;
    }
};

// Unknowns in blocks of this many: per-block partial sums added in block
// order make every reduction independent of the thread count.
constexpr size_t kBlock = 2048;
// Weight of the distance-keeping term against lambda_B / h^2 (measured:
// docs/method.md).
constexpr double kEikonal = 4;

struct System {
    size_t n = 0;
    std::vector<double> phi0; // phi^k at the unknowns
    std::vector<Coord> xyz;   // their voxels
    std::vector<int32_t> nb;  // 6 neighbours an unknown (clamped to the interior), -1: none
    std::vector<uint8_t> inS; // the Laplacian's stencil is in the band
    std::vector<float> n3;    // unit grad phi^k (3 an unknown, in S)
    std::vector<double> diag; // Jacobi
    std::vector<Row> rows;    // points and normals
    size_t nPointRows = 0;
    double cB = 0, cMu = 0, cE = 0, h = 0;
    int raysHit = 0;
    size_t blocks() const { return (n + kBlock - 1) / kBlock; }
};

template <typename F> void forBlocks(size_t n, const F &f) {
    const size_t nb = (n + kBlock - 1) / kBlock;
    tbb::parallel_for(tbb::blocked_range<size_t>(0, nb), [&](const tbb::blocked_range<size_t> &r) {
        for (size_t b = r.begin(); b != r.end(); ++b) f(b * kBlock, std::min(n, (b + 1) * kBlock));
    });
}

/// sum_i f(i), per-block partial sums added in block order.
template <typename F> double reduce(size_t n, const F &f) {
    std::vector<double> part((n + kBlock - 1) / kBlock, 0.0);
    forBlocks(n, [&](size_t lo, size_t hi) {
        double s = 0;
        for (size_t i = lo; i < hi; ++i) s += f(i);
        part[lo / kBlock] = s;
    });
    double s = 0;
    for (double v : part) s += v;
    return s;
}

/// The unknowns: the active voxels inside the interior, leaf by leaf in
/// the tree's order; idx holds each one's number (-1 elsewhere).
void enumerate(const FloatGrid &phi, const CoordBBox &interior, Int32Tree &idx, System &s) {
    s.phi0.clear();
    s.xyz.clear();
    for (auto leaf = phi.tree().cbeginLeaf(); leaf; ++leaf) {
        auto *il = idx.probeLeaf(leaf->origin());
        for (auto v = leaf->cbeginValueOn(); v; ++v) {
            if (!interior.isInside(v.getCoord())) continue;
            il->setValueOnly(v.pos(), int(s.phi0.size()));
            s.phi0.push_back(*v);
            s.xyz.push_back(v.getCoord());
        }
    }
    s.n = s.phi0.size();
}

/// The rows of phi(y) = 0 (trilinear) and grad phi(x) = N (the trilinear
/// blend of central differences), voxels outside the unknowns fixed at phi.
void addTrilinear(Row &row, const Vec3 &world, double h, const IdxAccessor &ia,
                  const ConstAccessor &pa, const Vec3 *gradAxis) {
    const Vec3 p = world / h;
    const Coord base(int(std::floor(p.x())), int(std::floor(p.y())), int(std::floor(p.z())));
    const Vec3 f = p - Vec3(base.x(), base.y(), base.z());
    for (int c = 0; c < 8; ++c) {
        const Coord q = base.offsetBy(c & 1, (c >> 1) & 1, (c >> 2) & 1);
        const double w = ((c & 1) ? f.x() : 1 - f.x()) * (((c >> 1) & 1) ? f.y() : 1 - f.y()) *
                         (((c >> 2) & 1) ? f.z() : 1 - f.z());
        if (w == 0) continue;
        auto put = [&](const Coord &v, double coef) {
            const int i = ia.getValue(v);
            if (i >= 0)
                row.add(i, coef);
            else
                row.b -= coef * pa.getValue(v);
        };
        if (!gradAxis) {
            put(q, w);
        } else {
            // d/d(axis) of the blend: sum over the axes of axis_a (phi(q+e_a) - phi(q-e_a))/2h
            for (int a = 0; a < 3; ++a) {
                const double g = (*gradAxis)[a];
                if (g == 0) continue;
                Coord e(0, 0, 0);
                e[a] = 1;
                put(q + e, w * g / (2 * h));
                put(q - e, -w * g / (2 * h));
            }
        }
    }
}

void buildSystem(const FloatGrid &phi, const BendingParams &P, double rho,
                 const std::vector<Vec3> &points, const std::vector<BendingRay> &rays, System &s) {
    const double h = P.h;
    s.h = h;
    Int32Tree idx(phi.tree(), -1, openvdb::TopologyCopy());
    enumerate(phi, P.interior, idx, s);
    const size_t n = s.n;
    s.nb.assign(6 * n, -1);
    s.inS.assign(n, 0);
    {
        // Neighbour table, in parallel by leaf (each writes its own range).
        std::vector<const FloatGrid::TreeType::LeafNodeType *> leaves;
        for (auto leaf = phi.tree().cbeginLeaf(); leaf; ++leaf) leaves.push_back(leaf.getLeaf());
        tbb::parallel_for(tbb::blocked_range<size_t>(0, leaves.size()),
                          [&](const tbb::blocked_range<size_t> &r) {
                              IdxAccessor ia(idx);
                              for (size_t l = r.begin(); l != r.end(); ++l) {
                                  for (auto v = leaves[l]->cbeginValueOn(); v; ++v) {
                                      const Coord c = v.getCoord();
                                      const int i = ia.getValue(c);
                                      if (i < 0) continue;
                                      bool all = true;
                                      for (int d = 0; d < 6; ++d) {
                                          Coord q = c;
                                          q[d >> 1] += (d & 1) ? 1 : -1;
                                          // Zero flux at the domain's faces: the ghost is the voxel itself.
                                          for (int a = 0; a < 3; ++a)
                                              q[a] = std::max(P.interior.min()[a],
                                                              std::min(q[a], P.interior.max()[a]));
                                          const int j = ia.getValue(q);
                                          s.nb[6 * size_t(i) + d] = j;
                                          all = all && j >= 0;
                                      }
                                      s.inS[i] = all;
                                  }
                              }
                          });
    }
    // Weights (docs/method.md): the band sums are divided by the band's
    // thickness T so that they are surface integrals.
    const int W = P.rebuild.halfWidth;
    const double T = 2.0 * (W - 1) * h;
    s.cB = P.lambdaB * h * h * h / T;
    s.cMu = P.lambdaB / (T * rho * h);
    // The distance property kept: (n^k . grad_h (phi - phi^k))^2, the
    // change constant along the normals (a stabiliser: weight in units of
    // the bending's stiffness at the voxel scale).
    s.cE = kEikonal * P.lambdaB / (h * h) * h * h * h / T;
    s.n3.assign(3 * n, 0.f);
    forBlocks(n, [&](size_t lo, size_t hi) {
        for (size_t i = lo; i < hi; ++i) {
            if (!s.inS[i]) continue;
            const int32_t *q = &s.nb[6 * i];
            Vec3 g(s.phi0[q[1]] - s.phi0[q[0]], s.phi0[q[3]] - s.phi0[q[2]],
                   s.phi0[q[5]] - s.phi0[q[4]]);
            const double l = g.length();
            if (l > 0) g /= l;
            for (int a = 0; a < 3; ++a) s.n3[3 * i + a] = float(g[a]);
        }
    });
    // Data rows.
    s.rows.clear();
    IdxAccessor ia(idx);
    ConstAccessor pa(phi.tree());
    const double wP = P.lambdaP * 1e6 / (P.L * P.L);
    for (const Vec3 &y : points) {
        Row r;
        r.w = wP;
        addTrilinear(r, y, h, ia, pa, nullptr);
        if (!r.idx.empty()) s.rows.push_back(std::move(r));
    }
    s.nPointRows = s.rows.size();
    s.raysHit = 0;
    const double samples[] = {-1.0, 0.0, 1.0}; // along N, voxels: grad phi is constant there
    const double wN = P.lambdaN * 10.0 / 3.0;
    for (const BendingRay &ray : rays) {
        const RayHit hit = firstCrossing(phi, ray.origin, ray.direction, P.worldBox);
        if (!hit.hit) continue;
        ++s.raysHit;
        for (double sv : samples)
            for (int a = 0; a < 3; ++a) {
                Vec3 axis(0.0);
                axis[a] = 1;
                Row r;
                r.w = wN;
                r.b = ray.N[a];
                addTrilinear(r, hit.position + sv * h * ray.N, h, ia, pa, &axis);
                if (!r.idx.empty()) s.rows.push_back(std::move(r));
            }
    }
    // Jacobi: the diagonal of L_S^T L_S, the proximal term and the rows.
    s.diag.assign(n, 0.0);
    const double ih4 = 1.0 / (h * h * h * h);
    forBlocks(n, [&](size_t lo, size_t hi) {
        for (size_t i = lo; i < hi; ++i) {
            double d = s.inS[i] ? 36.0 : 0.0;
            for (int k = 0; k < 6; ++k) {
                const int j = s.nb[6 * i + k];
                if (j >= 0 && size_t(j) != i && s.inS[j]) d += 1.0;
            }
            s.diag[i] = s.cB * d * ih4 + s.cMu + s.cE * 0.5 / (h * h);
        }
    });
    for (const Row &r : s.rows)
        for (size_t k = 0; k < r.idx.size(); ++k) s.diag[r.idx[k]] += r.w * r.a[k] * r.a[k];
}

/// t = L_S x (the 7-point Laplacian where its stencil is in the band, else 0).
void laplacianS(const System &s, const std::vector<double> &x, std::vector<double> &t) {
    const double ih2 = 1.0 / (s.h * s.h);
    forBlocks(s.n, [&](size_t lo, size_t hi) {
        for (size_t i = lo; i < hi; ++i) {
            if (!s.inS[i]) {
                t[i] = 0;
                continue;
            }
            const int32_t *q = &s.nb[6 * i];
            t[i] = (x[q[0]] + x[q[1]] + x[q[2]] + x[q[3]] + x[q[4]] + x[q[5]] - 6 * x[i]) * ih2;
        }
    });
}

/// y = A x = cB L_S^T L_S x + cMu x + sum_rows w a (a . x). L_S^T = L on t
/// (zero outside S): the neighbour table is symmetric, the Neumann ghosts
/// are self-loops.
/// u = G x = n^k . grad_h x (central differences) on S, else 0.
void normalDerivative(const System &s, const std::vector<double> &x, std::vector<double> &u) {
    const double i2h = 0.5 / s.h;
    forBlocks(s.n, [&](size_t lo, size_t hi) {
        for (size_t i = lo; i < hi; ++i) {
            if (!s.inS[i]) {
                u[i] = 0;
                continue;
            }
            const int32_t *q = &s.nb[6 * i];
            const float *m = &s.n3[3 * i];
            u[i] = (m[0] * (x[q[1]] - x[q[0]]) + m[1] * (x[q[3]] - x[q[2]]) +
                    m[2] * (x[q[5]] - x[q[4]])) *
                   i2h;
        }
    });
}

/// y += c G^T u (u zero outside S; the Neumann self-loops handled).
void addNormalDerivativeT(const System &s, const std::vector<double> &u, double c,
                          std::vector<double> &y) {
    const double i2h = 0.5 / s.h;
    forBlocks(s.n, [&](size_t lo, size_t hi) {
        for (size_t j = lo; j < hi; ++j) {
            const int32_t *q = &s.nb[6 * j];
            double sum = 0;
            for (int a = 0; a < 3; ++a) {
                const int im = q[2 * a], ip = q[2 * a + 1]; // j - e_a, j + e_a
                // rows i whose +a neighbour is j: i = j - e_a (or j itself at the face)
                if (im == int(j))
                    sum -= s.n3[3 * j + a] * u[j];
                else if (im >= 0)
                    sum += s.n3[3 * size_t(im) + a] * u[im];
                if (ip == int(j))
                    sum += s.n3[3 * j + a] * u[j];
                else if (ip >= 0)
                    sum -= s.n3[3 * size_t(ip) + a] * u[ip];
            }
            y[j] += c * sum * i2h;
        }
    });
}

void apply(const System &s, const std::vector<double> &x, std::vector<double> &t,
           std::vector<double> &y) {
    laplacianS(s, x, t);
    const double ih2 = 1.0 / (s.h * s.h);
    forBlocks(s.n, [&](size_t lo, size_t hi) {
        for (size_t i = lo; i < hi; ++i) {
            const int32_t *q = &s.nb[6 * i];
            double sum = -6 * t[i];
            for (int k = 0; k < 6; ++k)
                if (q[k] >= 0) sum += t[q[k]];
            y[i] = s.cB * sum * ih2 + s.cMu * x[i];
        }
    });
    normalDerivative(s, x, t);
    addNormalDerivativeT(s, t, s.cE, y);
    for (const Row &r : s.rows) {
        const double v = r.w * r.dot(x);
        for (size_t k = 0; k < r.idx.size(); ++k) y[r.idx[k]] += v * r.a[k];
    }
}

// ---- The assembled matrix and its multigrid preconditioner (docs/method.md,
// "Bending model", Solve): smoothed aggregation on 2x2x2 voxel aggregates,
// Galerkin coarse operators, Chebyshev smoothing, a direct solve at the
// coarsest level. Every product is serial (Eigen) or row-parallel: the
// result does not depend on the thread count.

using SpMat = Eigen::SparseMatrix<double, Eigen::RowMajor, int>;
using Trip = Eigen::Triplet<double, int>;

// The coarsest level's size (solved directly), the most levels, the
// smoother's degree and the lower end of its interval (lambda_max / ratio).
constexpr int kCoarsest = 800;
constexpr int kMaxLevels = 8;
constexpr int kChebDegree = 2;
constexpr double kChebRatio = 30;

/// y = M x, row-parallel.
void spmv(const SpMat &M, const double *x, double *y) {
    const int *outer = M.outerIndexPtr(), *inner = M.innerIndexPtr();
    const double *val = M.valuePtr();
    forBlocks(size_t(M.rows()), [&](size_t lo, size_t hi) {
        for (size_t i = lo; i < hi; ++i) {
            double t = 0;
            for (int k = outer[i]; k < outer[i + 1]; ++k) t += val[k] * x[inner[k]];
            y[i] = t;
        }
    });
}

/// A = cB L_S^T L_S + cE G^T G + sum_rows w a a^T + cMu I: the operator
/// of apply() as a matrix.
SpMat assemble(const System &s) {
    const int n = int(s.n);
    const double ih2 = 1.0 / (s.h * s.h), i2h = 0.5 / s.h;
    std::vector<Trip> tl, tg;
    tl.reserve(7 * s.n);
    tg.reserve(6 * s.n);
    for (int i = 0; i < n; ++i) {
        if (!s.inS[i]) continue;
        const int32_t *q = &s.nb[6 * size_t(i)];
        const float *m = &s.n3[3 * size_t(i)];
        tl.emplace_back(i, i, -6 * ih2);
        for (int k = 0; k < 6; ++k) tl.emplace_back(i, q[k], ih2);
        for (int a = 0; a < 3; ++a) {
            tg.emplace_back(i, q[2 * a + 1], m[a] * i2h);
            tg.emplace_back(i, q[2 * a], -m[a] * i2h);
        }
    }
    SpMat L(n, n), G(n, n);
    L.setFromTriplets(tl.begin(), tl.end());
    G.setFromTriplets(tg.begin(), tg.end());
    const SpMat Lt = L.transpose(), Gt = G.transpose();
    const SpMat LL = Lt * L, GG = Gt * G;
    SpMat A = s.cB * LL;
    A += s.cE * GG;
    std::vector<Trip> tr;
    for (size_t r = 0; r < s.rows.size(); ++r) {
        const Row &row = s.rows[r];
        const double sw = std::sqrt(row.w);
        for (size_t k = 0; k < row.idx.size(); ++k)
            tr.emplace_back(int(r), row.idx[k], sw * row.a[k]);
    }
    SpMat R(int(s.rows.size()), n);
    R.setFromTriplets(tr.begin(), tr.end());
    const SpMat Rt = R.transpose();
    const SpMat RR = Rt * R;
    A += RR;
    SpMat I(n, n);
    I.setIdentity();
    A += s.cMu * I;
    A.makeCompressed();
    return A;
}

struct Level {
    SpMat A;
    SpMat P, R;                                // to the next coarser level and back (R = P^T)
    std::vector<double> dinv;                  // Jacobi
    double lmax = 0;                           // Gershgorin bound of D^-1 A
    mutable std::vector<double> b, x, r, d, t; // work
};

struct Hierarchy {
    std::vector<Level> lv; // lv[0]: the band's unknowns
    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> coarse;
};

int floorHalf(int v) { return v >= 0 ? v / 2 : -((1 - v) / 2); }

/// The Jacobi diagonal and lambda_max of D^-1 A: 12 power iterations on
/// D^-1/2 A D^-1/2 from a fixed start, times 1.1 (an estimate from below).
void setJacobi(Level &L) {
    const size_t n = size_t(L.A.rows());
    L.dinv.assign(n, 0.0);
    const int *outer = L.A.outerIndexPtr(), *inner = L.A.innerIndexPtr();
    const double *val = L.A.valuePtr();
    std::vector<double> sq(n), v(n), w(n);
    forBlocks(n, [&](size_t lo, size_t hi) {
        for (size_t i = lo; i < hi; ++i) {
            for (int k = outer[i]; k < outer[i + 1]; ++k)
                if (size_t(inner[k]) == i) L.dinv[i] = 1.0 / val[k];
            sq[i] = std::sqrt(L.dinv[i]);
            v[i] = 1.0 + double(i % 7) / 7.0;
        }
    });
    double lam = 0;
    for (int it = 0; it < 12; ++it) {
        const double nv = std::sqrt(reduce(n, [&](size_t i) { return v[i] * v[i]; }));
        forBlocks(n, [&](size_t lo, size_t hi) {
            for (size_t i = lo; i < hi; ++i) v[i] *= sq[i] / nv;
        });
        spmv(L.A, v.data(), w.data());
        forBlocks(n, [&](size_t lo, size_t hi) {
            for (size_t i = lo; i < hi; ++i) w[i] *= sq[i];
        });
        lam = reduce(n, [&](size_t i) { return w[i] * v[i] / sq[i]; });
        v.swap(w);
    }
    L.lmax = 1.1 * lam;
    for (auto *x : {&L.b, &L.x, &L.r, &L.d, &L.t}) x->assign(n, 0.0);
}

/// The levels below A (unknown i at voxel xyz[i]): aggregates are the 2x2x2
/// voxel blocks, the prolongator the aggregates' indicators smoothed by one
/// damped Jacobi step, the coarse operator P^T A P.
void buildHierarchy(SpMat A, std::vector<Coord> xyz, Hierarchy &H) {
    H.lv.clear();
    for (;;) {
        H.lv.emplace_back();
        Level &L = H.lv.back();
        L.A = std::move(A);
        setJacobi(L);
        const int n = int(L.A.rows());
        if (n <= kCoarsest || int(H.lv.size()) >= kMaxLevels) break;
        std::unordered_map<uint64_t, int> id;
        std::vector<int> agg(n);
        std::vector<Coord> cxyz;
        for (int i = 0; i < n; ++i) {
            const Coord c(floorHalf(xyz[i].x()), floorHalf(xyz[i].y()), floorHalf(xyz[i].z()));
            const uint64_t key = (uint64_t(c.x() + (1 << 20)) << 42) |
                                 (uint64_t(c.y() + (1 << 20)) << 21) | uint64_t(c.z() + (1 << 20));
            auto ins = id.emplace(key, int(cxyz.size()));
            if (ins.second) cxyz.push_back(c);
            agg[i] = ins.first->second;
        }
        const int nc = int(cxyz.size());
        if (nc > n * 3 / 4) break; // no coarsening: solve this level directly
        std::vector<Trip> tt;
        tt.reserve(n);
        for (int i = 0; i < n; ++i) tt.emplace_back(i, agg[i], 1.0);
        SpMat T(n, nc);
        T.setFromTriplets(tt.begin(), tt.end());
        SpMat AT = L.A * T;
        const double omega = 4.0 / (3.0 * L.lmax);
        for (int i = 0; i < n; ++i)
            for (SpMat::InnerIterator it(AT, i); it; ++it) it.valueRef() *= -omega * L.dinv[i];
        L.P = T + AT;
        L.P.makeCompressed();
        L.R = L.P.transpose();
        L.R.makeCompressed();
        const SpMat AP = L.A * L.P;
        A = L.R * AP;
        A.makeCompressed();
        xyz.swap(cxyz);
    }
    H.coarse.compute(Eigen::SparseMatrix<double>(H.lv.back().A));
    if (std::getenv("VSI_BEND_PROFILE")) {
        for (auto &L : H.lv)
            std::fprintf(stderr, "  level n %d nnz %ld lmax %.2f\n", int(L.A.rows()),
                         long(L.A.nonZeros()), L.lmax);
        std::fprintf(stderr, "  coarse L nnz %ld\n",
                     long(H.coarse.matrixL().nestedExpression().nonZeros()));
    }
}

/// Chebyshev smoothing of A x = b on [lmax/ratio, lmax] of D^-1 A, degree
/// kChebDegree; x = 0 on entry when zero.
void chebyshev(const Level &L, std::vector<double> &x, bool zero) {
    const size_t n = L.dinv.size();
    const double hi = L.lmax, lo = hi / kChebRatio;
    const double theta = 0.5 * (hi + lo), delta = 0.5 * (hi - lo), sigma = theta / delta;
    double rho = 1 / sigma;
    std::vector<double> &r = L.r, &d = L.d;
    if (zero)
        r = L.b;
    else {
        spmv(L.A, x.data(), L.t.data());
        forBlocks(n, [&](size_t a, size_t e) {
            for (size_t i = a; i < e; ++i) r[i] = L.b[i] - L.t[i];
        });
    }
    forBlocks(n, [&](size_t a, size_t e) {
        for (size_t i = a; i < e; ++i) d[i] = L.dinv[i] * r[i] / theta;
    });
    for (int k = 1;; ++k) {
        forBlocks(n, [&](size_t a, size_t e) {
            for (size_t i = a; i < e; ++i) x[i] += d[i];
        });
        if (k == kChebDegree) break;
        spmv(L.A, d.data(), L.t.data());
        const double rho1 = 1 / (2 * sigma - rho);
        const double c1 = rho1 * rho, c2 = 2 * rho1 / delta;
        forBlocks(n, [&](size_t a, size_t e) {
            for (size_t i = a; i < e; ++i) {
                r[i] -= L.t[i];
                d[i] = c1 * d[i] + c2 * L.dinv[i] * r[i];
            }
        });
        rho = rho1;
    }
}

/// x = V-cycle(b) on level l (b in H.lv[l].b, x in H.lv[l].x).
void vcycle(const Hierarchy &H, size_t l) {
    const Level &L = H.lv[l];
    const size_t n = L.dinv.size();
    std::vector<double> &x = L.x;
    if (l + 1 == H.lv.size()) {
        Eigen::Map<const Eigen::VectorXd> b(L.b.data(), Eigen::Index(n));
        Eigen::Map<Eigen::VectorXd>(x.data(), Eigen::Index(n)) = H.coarse.solve(b);
        return;
    }
    std::fill(x.begin(), x.end(), 0.0);
    chebyshev(L, x, true);
    spmv(L.A, x.data(), L.t.data());
    forBlocks(n, [&](size_t a, size_t e) {
        for (size_t i = a; i < e; ++i) L.r[i] = L.b[i] - L.t[i];
    });
    const Level &C = H.lv[l + 1];
    spmv(L.R, L.r.data(), C.b.data());
    vcycle(H, l + 1);
    spmv(L.P, C.x.data(), L.t.data());
    forBlocks(n, [&](size_t a, size_t e) {
        for (size_t i = a; i < e; ++i) x[i] += L.t[i];
    });
    chebyshev(L, x, false);
}

/// Conjugate gradients on A x = b from x (warm start), preconditioned by one
/// V-cycle; stopped at a preconditioned residual tol of the warm start's.
int solveCG2(const Hierarchy &H, const std::vector<double> &b, std::vector<double> &x, int maxIt,
             double tol) {
    const Level &L0 = H.lv[0];
    const SpMat &A = L0.A;
    const size_t n = b.size();
    std::vector<double> r(n), z(n), p(n), Ap(n);
    spmv(A, x.data(), Ap.data());
    forBlocks(n, [&](size_t lo, size_t hi) {
        for (size_t i = lo; i < hi; ++i) L0.b[i] = r[i] = b[i] - Ap[i];
    });
    vcycle(H, 0);
    p = L0.x;
    double rz = reduce(n, [&](size_t i) { return r[i] * L0.x[i]; });
    const double stop = tol * tol * rz;
    int it = 0;
    for (; it < maxIt && rz > stop; ++it) {
        spmv(A, p.data(), Ap.data());
        const double pAp = reduce(n, [&](size_t i) { return p[i] * Ap[i]; });
        if (!(pAp > 0)) break;
        const double a = rz / pAp;
        forBlocks(n, [&](size_t lo, size_t hi) {
            for (size_t i = lo; i < hi; ++i) {
                x[i] += a * p[i];
                L0.b[i] = r[i] -= a * Ap[i];
            }
        });
        vcycle(H, 0);
        const double rz1 = reduce(n, [&](size_t i) { return r[i] * L0.x[i]; });
        const double beta = rz1 / rz;
        rz = rz1;
        forBlocks(n, [&](size_t lo, size_t hi) {
            for (size_t i = lo; i < hi; ++i) p[i] = L0.x[i] + beta * p[i];
        });
    }
    return it;
}

/// Jacobi-preconditioned conjugate gradients from x (warm start).
int solveCG(const System &s, const std::vector<double> &b, std::vector<double> &x, int maxIt,
            double tol) {
    const size_t n = s.n;
    std::vector<double> r(n), z(n), p(n), Ap(n), t(n);
    apply(s, x, t, Ap);
    forBlocks(n, [&](size_t lo, size_t hi) {
        for (size_t i = lo; i < hi; ++i) {
            r[i] = b[i] - Ap[i];
            z[i] = r[i] / s.diag[i];
            p[i] = z[i];
        }
    });
    double rz = reduce(n, [&](size_t i) { return r[i] * z[i]; });
    // Relative to the warm start's residual: b holds cMu phi^k, whose
    // scale says nothing of the step's.
    const double stop = tol * tol * rz;
    int it = 0;
    for (; it < maxIt && rz > stop; ++it) {
        apply(s, p, t, Ap);
        const double pAp = reduce(n, [&](size_t i) { return p[i] * Ap[i]; });
        if (!(pAp > 0)) break;
        const double a = rz / pAp;
        forBlocks(n, [&](size_t lo, size_t hi) {
            for (size_t i = lo; i < hi; ++i) {
                x[i] += a * p[i];
                r[i] -= a * Ap[i];
                z[i] = r[i] / s.diag[i];
            }
        });
        const double rz1 = reduce(n, [&](size_t i) { return r[i] * z[i]; });
        const double beta = rz1 / rz;
        rz = rz1;
        forBlocks(n, [&](size_t lo, size_t hi) {
            for (size_t i = lo; i < hi; ++i) p[i] = z[i] + beta * p[i];
        });
    }
    return it;
}

void writeBack(FloatGrid &phi, const CoordBBox &interior, const std::vector<double> &x) {
    size_t i = 0;
    for (auto leaf = phi.tree().beginLeaf(); leaf; ++leaf)
        for (auto v = leaf->beginValueOn(); v; ++v)
            if (interior.isInside(v.getCoord())) v.setValue(float(x[i++]));
}

void rebuildBand(FloatGrid &phi, const BendingParams &P) {
    rebuildBandInPlace(phi, P.rebuild);
    applyNeumann(phi, P.interior);
#ifdef __GLIBC__
    malloc_trim(0);
#endif
}

} // namespace

BendingStats bendingFlow(FloatGrid &phi, const BendingParams &P, const std::vector<Vec3> &points,
                         const std::vector<BendingRay> &rays,
                         const std::function<bool(const BendingProgress &)> &report) {
    BendingStats st;
    const double rhoMin = 1, rhoMax = std::getenv("VSI_BEND_RHOMAX")
                                          ? std::atof(std::getenv("VSI_BEND_RHOMAX"))
                                          : 1024;
    const double growBelow =
        std::getenv("VSI_BEND_GROW") ? std::atof(std::getenv("VSI_BEND_GROW")) : 0.5;
    const double shrinkAbove =
        std::getenv("VSI_BEND_SHRINK") ? std::atof(std::getenv("VSI_BEND_SHRINK")) : 1.0;
    double rho = 4;
    double prevMean = -1;
    int calm = 0;
    System s;
    std::vector<double> b, x, t;
    static const bool prof = std::getenv("VSI_BEND_PROFILE") != nullptr;
    using clk = std::chrono::steady_clock;
    auto secs = [](clk::time_point a, clk::time_point b) {
        return std::chrono::duration<double>(b - a).count();
    };
    for (int it = 0; it < P.maxIterations; ++it) {
        auto t0 = clk::now();
        buildSystem(phi, P, rho, points, rays, s);
        auto t1 = clk::now();
        const size_t n = s.n;
        if (n == 0) {
            st.fault = "the surface vanished (the band is empty)";
            st.faultKind = BendingFault::Vanished;
            break;
        }
        b.assign(n, 0.0);
        forBlocks(n, [&](size_t lo, size_t hi) {
            for (size_t i = lo; i < hi; ++i) b[i] = s.cMu * s.phi0[i];
        });
        for (const Row &r : s.rows)
            for (size_t k = 0; k < r.idx.size(); ++k) b[r.idx[k]] += r.w * r.b * r.a[k];
        t.assign(n, 0.0);
        normalDerivative(s, s.phi0, t);
        addNormalDerivativeT(s, t, s.cE, b);
        x = s.phi0;
        auto t2 = clk::now();
        auto t2a = t2;
        int cg;
        static const bool jac = std::getenv("VSI_BEND_JACOBI") != nullptr;
        if (jac)
            cg = solveCG(s, b, x, P.cgMaxIterations, P.cgTol);
        else {
            Hierarchy H;
            buildHierarchy(assemble(s), s.xyz, H);
            t2a = clk::now();
            cg = solveCG2(H, b, x, P.cgMaxIterations, P.cgTol);
        }
        auto t3 = clk::now();
        st.cgIterations += cg;
        // The solve's change |x - phi^k| on the voxels within a voxel of the
        // zero set (the step's length: its largest value).
        double mMax = 0;
        bool finite = true;
        for (size_t i = 0; i < n; ++i) {
            if (!std::isfinite(x[i])) {
                finite = false;
                break;
            }
            if (std::fabs(s.phi0[i]) < P.h)
                mMax = std::max(mMax, std::fabs(x[i] - s.phi0[i]) / P.h);
        }
        if (!finite) {
            st.fault = "NaN or infinity in the bending solve at iteration " + std::to_string(it);
            st.faultKind = BendingFault::NotFinite;
            break;
        }
        // A step that carries the zero set near the band's edge is not
        // taken: phi stays phi^k and the next step is shorter.
        if (mMax > 0.5 * P.rebuild.halfWidth && rho > rhoMin) {
            rho = std::max(rhoMin, rho / 4);
            calm = 0;
            continue;
        }
        BendingProgress pr;
        pr.iteration = it;
        pr.motionMax = mMax;
        pr.rho = rho;
        pr.cgIterations = cg;
        pr.raysHit = s.raysHit;
        laplacianS(s, x, t);
        pr.eBend = s.cB * reduce(n, [&](size_t i) { return t[i] * t[i]; });
        for (size_t k = 0; k < s.rows.size(); ++k) {
            const double e = s.rows[k].w * std::pow(s.rows[k].dot(x) - s.rows[k].b, 2);
            (k < s.nPointRows ? pr.ePoint : pr.eNormal) += e;
        }
        std::vector<std::pair<Coord, float>> near;
        {
            for (auto v = phi.tree().cbeginValueOn(); v; ++v)
                if (std::fabs(*v) < P.h) near.emplace_back(v.getCoord(), *v);
        }
        writeBack(phi, P.interior, x);
        auto t4 = clk::now();
        rebuildBand(phi, P);
        auto t5 = clk::now();
        // The zero set's motion: the rebuilt phi^{k+1} against phi^k on the
        // voxels within a voxel of it (a distance function's change is the
        // normal displacement). The solve's own change there carries a
        // part the rebuild takes back at rest (measured: docs/method.md).
        {
            ConstAccessor a1(phi.tree());
            double mSum = 0;
            for (const auto &c : near) mSum += std::fabs(a1.getValue(c.first) - c.second) / P.h;
            pr.motionMean = near.empty() ? 0 : mSum / double(near.size());
        }
        // Displacement left: the motions fall geometrically near the rest
        // state, ratio q, so what is left is m q/(1 - q).
        const double q = prevMean > 0 ? pr.motionMean / prevMean : 1.0;
        pr.left = q < 1 ? pr.motionMean * q / (1 - q) : std::numeric_limits<double>::infinity();
        prevMean = pr.motionMean;
        if (prof)
            std::fprintf(stderr,
                         "bend it %d n %zu rho %g cg %d mMax %.3f mean %.4f left %.4f build %.3f "
                         "rhs %.3f cg %.3f eval %.3f rebuild %.3f setup %.3f\n",
                         it, n, rho, cg, mMax, pr.motionMean, pr.left, secs(t0, t1), secs(t1, t2),
                         secs(t2a, t3), secs(t3, t4), secs(t4, t5), secs(t2, t2a));
        st.iterations = it + 1;
        st.last = pr;
        if (report && !report(pr)) {
            st.cancelled = true;
            break;
        }
        // Tested only at full step length, on two estimates in a row.
        calm = rho >= rhoMax && pr.left < P.tolVoxels ? calm + 1 : 0;
        if (calm >= 2) {
            st.converged = true;
            break;
        }
        // Step length: longer while the zero set moves little, shorter when
        // the motion nears the band's half-width.
        if (pr.motionMax < growBelow)
            rho = std::min(rhoMax, rho * 2);
        else if (pr.motionMax > shrinkAbove)
            rho = std::max(rhoMin, rho / 2);
    }
    return st;
}

} // namespace nb
} // namespace vsi
