// The bending model's outer loop and its linear solves (bending.hpp;
// docs/method.md, "Bending model").
#include "bending.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#ifdef __GLIBC__
#include <malloc.h>
#endif

#include <algorithm>
#include <cmath>
#include <memory>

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
    void clear() {
        idx.clear();
        a.clear();
    }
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
// Weight of the band-edge rows against lambda_B / h^2 (the distance term's
// on S is BendingParams::distanceWeight; measured: docs/method.md).
constexpr double kEdge = 4;

struct System {
    size_t n = 0;
    std::vector<double> phi0; // phi^k at the unknowns
    std::vector<Coord> ijk;   // their voxels
    std::vector<uint8_t> inS; // the 6 neighbours are unknowns (S)
    // Bit k < 3: the mixed difference's cell in plane kQuad[k] with this
    // voxel as its lower corner has its four corners in S; bit kInS2: the
    // voxel and its 6 neighbours are in S (S2, where the curvature
    // variation's rows are).
    std::vector<uint8_t> mask;
    std::vector<float> n3;    // unit grad phi^k (3 an unknown, in S)
    std::vector<double> diag; // Jacobi
    std::vector<Row> rows;    // points and normals (the data)
    struct RowEntry {
        uint32_t row;
        double a;
    };
    // 6 neighbours an unknown (clamped to the interior: at a face the voxel
    // itself), the padding slot n where there is none (row n: all n).
    std::vector<uint32_t> nbp;
    std::vector<uint8_t> face;      // bit a: a neighbour on axis a is the voxel itself (a face)
    std::vector<uint32_t> rowStart; // each unknown's entries in the rows, in row order
    std::vector<RowEntry> rowEntry;
    size_t nPointRows = 0; // rows [0, nPointRows): points; then the normals'
    // The band edge's rows (edgeRows), one an unknown outside S at most:
    // c_Edge (sum_a c_a (x_i - x_j_a) - b)^2 over the neighbours j_a (n: none).
    struct EdgeRow {
        uint32_t j[3];
        double c[3];
    };
    std::vector<uint32_t> edgeOf;  // an unknown's edge row (UINT32_MAX: none)
    std::vector<uint8_t> nearEdge; // it or a neighbour has one
    std::vector<EdgeRow> edge;
    std::vector<openvdb::Vec3f>
        nrm; // unit grad phi^k at every unknown (the grid's central differences)
    double cB = 0, cMu = 0, cE = 0, cEdge = 0, h = 0;
    double cV = 0; // the curvature variation's weight (0: the thin plate alone)
    int raysHit = 0;
    size_t blocks() const { return (n + kBlock - 1) / kBlock; }
};

/// The mixed differences' planes: (a, b) of bit k of System::mask.
constexpr int kQuad[3][2] = {{0, 1}, {0, 2}, {1, 2}};
constexpr uint8_t kInS2 = 8;

/// j's neighbour in direction d (-x, +x, -y, +y, -z, +z), the padding slot
/// n where there is none or it is the face's ghost (j itself).
inline uint32_t realNb(const System &s, uint32_t j, int d) {
    const uint32_t k = s.nbp[6 * size_t(j) + d];
    return k == j ? uint32_t(s.n) : k;
}

/// The domain's faces are free edges (docs/method.md, "Free faces"): phi
/// continues linearly across them, so a face voxel's second difference
/// across the face is zero (its row is dropped) and its central difference
/// there is one-sided. The latter's factor on x(+a) - x(-a) over 2h, one of
/// which is the voxel itself.
inline double faceScale(const System &s, size_t i, int a) {
    return ((s.face[i] >> a) & 1) ? 2.0 : 1.0;
}

/// The corners of the cell in plane kQuad[k] with c as its lower corner:
/// c, c + a, c + b, c + a + b (meaningful where bit k of c's mask is set).
inline void cellCorners(const System &s, uint32_t c, int k, uint32_t out[4]) {
    const uint32_t *q = &s.nbp[6 * size_t(c)];
    out[0] = c;
    out[1] = q[2 * kQuad[k][0] + 1];
    out[2] = q[2 * kQuad[k][1] + 1];
    out[3] = s.nbp[6 * size_t(out[1]) + 2 * kQuad[k][1] + 1];
}

/// The lower corners of the cells in plane kQuad[k] that hold j: j,
/// j - a, j - b, j - a - b (the padding slot n where there is none).
inline void cellsHolding(const System &s, uint32_t j, int k, uint32_t out[4]) {
    out[0] = j;
    out[1] = realNb(s, j, 2 * kQuad[k][0]);
    out[2] = realNb(s, j, 2 * kQuad[k][1]);
    out[3] = realNb(s, out[1], 2 * kQuad[k][1]);
}

template <typename F> void forBlocks(size_t n, const F &f) {
    const size_t nb = (n + kBlock - 1) / kBlock;
    tbb::parallel_for(tbb::blocked_range<size_t>(0, nb), [&](const tbb::blocked_range<size_t> &r) {
        for (size_t b = r.begin(); b != r.end(); ++b) f(b * kBlock, std::min(n, (b + 1) * kBlock));
    });
}

/// The blocks' partial sums added in block order.
double sumParts(const std::vector<double> &part) {
    double s = 0;
    for (double v : part) s += v;
    return s;
}

/// sum_i f(i), per-block partial sums added in block order.
template <typename F> double reduce(size_t n, const F &f) {
    std::vector<double> part((n + kBlock - 1) / kBlock, 0.0);
    forBlocks(n, [&](size_t lo, size_t hi) {
        double s = 0;
        for (size_t i = lo; i < hi; ++i) s += f(i);
        part[lo / kBlock] = s;
    });
    return sumParts(part);
}

/// The items 0 .. key.size() grouped by key (a stable counting sort): the
/// items of key g are order[start[g] .. start[g + 1]), in increasing order.
void groupByKey(const std::vector<uint32_t> &key, size_t keys, std::vector<uint32_t> &start,
                std::vector<uint32_t> &order) {
    start.assign(keys + 1, 0);
    for (uint32_t g : key) ++start[g + 1];
    for (size_t g = 0; g < keys; ++g) start[g + 1] += start[g];
    order.resize(key.size());
    std::vector<uint32_t> fill(start.begin(), start.end() - 1);
    for (size_t i = 0; i < key.size(); ++i) order[fill[key[i]]++] = uint32_t(i);
}

/// The unknowns: the active voxels inside the interior, leaf by leaf in
/// the tree's order; idx holds each one's number (-1 elsewhere).
void enumerate(const FloatGrid &phi, const CoordBBox &interior, Int32Tree &idx, System &s) {
    s.phi0.clear();
    s.ijk.clear();
    s.phi0.reserve(size_t(phi.activeVoxelCount())); // the interior's and the ghost layer's
    s.ijk.reserve(size_t(phi.activeVoxelCount()));
    for (auto leaf = phi.tree().cbeginLeaf(); leaf; ++leaf) {
        auto *il = idx.probeLeaf(leaf->origin());
        for (auto v = leaf->cbeginValueOn(); v; ++v) {
            if (!interior.isInside(v.getCoord())) continue;
            il->setValueOnly(v.pos(), int(s.phi0.size()));
            s.phi0.push_back(*v);
            s.ijk.push_back(v.getCoord());
        }
    }
    s.n = s.phi0.size();
}

/// The unknowns' voxels and grid normals serve the band edge's rows and
/// the coarse space's closest points only: released before the solve,
/// where the memory peaks (24 bytes an unknown).
void releaseBuildScratch(System &s) {
    std::vector<Coord>().swap(s.ijk);
    std::vector<openvdb::Vec3f>().swap(s.nrm);
}

/// The rows of phi(y) = 0 (trilinear) and grad phi(x) = N (the trilinear
/// blend of central differences), voxels outside the unknowns fixed at phi;
/// beyond the interior's faces phi is their linear continuation (free
/// faces: applyLinearFaces), a combination of the voxels inside.
void addTrilinear(Row &row, const Vec3 &world, double h, const CoordBBox &interior,
                  const IdxAccessor &ia, const ConstAccessor &pa, const Vec3 *gradAxis) {
    const Vec3 p = world / h;
    const Coord base(int(std::floor(p.x())), int(std::floor(p.y())), int(std::floor(p.z())));
    const Vec3 f = p - Vec3(base.x(), base.y(), base.z());
    for (int c = 0; c < 8; ++c) {
        const Coord q = base.offsetBy(c & 1, (c >> 1) & 1, (c >> 2) & 1);
        const double w = ((c & 1) ? f.x() : 1 - f.x()) * (((c >> 1) & 1) ? f.y() : 1 - f.y()) *
                         (((c >> 2) & 1) ? f.z() : 1 - f.z());
        if (w == 0) continue;
        auto putIn = [&](const Coord &v, double coef) {
            const int i = ia.getValue(v);
            if (i >= 0)
                row.add(i, coef);
            else
                row.b -= coef * pa.getValue(v);
        };
        auto put = [&](const Coord &v, double coef) {
            if (interior.isInside(v)) return putIn(v, coef);
            const Coord q = clampToBox(v, interior);
            double cq = coef;
            for (int a = 0; a < 3; ++a) {
                if (v[a] == q[a]) continue;
                const int k = std::abs(v[a] - q[a]);
                Coord in = q;
                in[a] += v[a] < q[a] ? 1 : -1;
                cq += k * coef;
                putIn(in, -k * coef);
            }
            putIn(q, cq);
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

void rowsTranspose(System &s);

/// s.nrm from phi's central differences (the band's inactive values
/// beyond its edge), and the band edge's rows: an unknown outside S has
/// no bending and no distance term, so its value would be held only by
/// the proximal term, a mode of energy ~ 1/rho (measured: CG's iterations
/// grew as sqrt(rho), docs/method.md). Its change is kept constant along
/// the normal instead, one-sided towards the zero set:
/// c_Edge (sum_a |n_a| (x_e - x_a) / h)^2, x_a its neighbour on axis a on the
/// zero set's side (at a domain's face, where that one is missing, the
/// other side's with the opposite sign: a row missing an axis would hold
/// the change constant along the wrong direction), the change of phi^k
/// (b = a . phi^k).
void edgeRows(const FloatGrid &phi, System &s) {
    const size_t n = s.n;
    s.nrm.assign(n, openvdb::Vec3f(0.f));
    forBlocks(n, [&](size_t lo, size_t hi) {
        ConstAccessor pa(phi.tree());
        for (size_t i = lo; i < hi; ++i) {
            const Coord q = s.ijk[i];
            Vec3 g(pa.getValue(q.offsetBy(1, 0, 0)) - pa.getValue(q.offsetBy(-1, 0, 0)),
                   pa.getValue(q.offsetBy(0, 1, 0)) - pa.getValue(q.offsetBy(0, -1, 0)),
                   pa.getValue(q.offsetBy(0, 0, 1)) - pa.getValue(q.offsetBy(0, 0, -1)));
            const double l = g.length();
            if (l > 0) s.nrm[i] = openvdb::Vec3f(g / l);
        }
    });
    s.edgeOf.assign(n, UINT32_MAX);
    s.edge.clear();
    for (size_t i = 0; i < n; ++i) {
        if (s.inS[i]) continue;
        System::EdgeRow r;
        int count = 0;
        const double sgn = s.phi0[i] > 0 ? 1.0 : -1.0;
        for (int a = 0; a < 3; ++a) {
            r.j[a] = uint32_t(n);
            r.c[a] = 0;
            const double na = s.nrm[i][a];
            if (na == 0) continue;
            const int k = 2 * a + ((-sgn * na) > 0 ? 1 : 0); // towards the zero set
            size_t j = s.nbp[6 * i + k];
            double c = std::fabs(na) / s.h;
            if (j == s.n || j == i) { // at a domain face: the other side, the other sign
                j = s.nbp[6 * i + (k ^ 1)];
                c = -c;
            }
            if (j == s.n || j == i) continue;
            r.j[a] = uint32_t(j);
            r.c[a] = c;
            ++count;
        }
        if (count == 0) continue;
        s.edgeOf[i] = uint32_t(s.edge.size());
        s.edge.push_back(r);
    }
    s.nearEdge.assign(n, 0);
    forBlocks(n, [&](size_t lo, size_t hi) {
        for (size_t j = lo; j < hi; ++j) {
            bool near = s.edgeOf[j] != UINT32_MAX;
            for (int d = 0; d < 6 && !near; ++d) {
                const uint32_t k = realNb(s, uint32_t(j), d);
                near = k < n && s.edgeOf[k] != UINT32_MAX;
            }
            s.nearEdge[j] = near;
        }
    });
}

/// The coefficient of x_j in unknown k's edge row (k: j or a neighbour).
inline double edgeCoef(const System &s, uint32_t k, uint32_t j) {
    const System::EdgeRow &r = s.edge[s.edgeOf[k]];
    if (k == j) return r.c[0] + r.c[1] + r.c[2];
    for (int a = 0; a < 3; ++a)
        if (r.j[a] == j) return -r.c[a];
    return 0;
}

/// sum_a c_a (x_i - x_j_a) of the edge row r of unknown i.
inline double edgeValue(const System &s, uint32_t i, const System::EdgeRow &r, const double *x) {
    double v = 0;
    for (int a = 0; a < 3; ++a)
        if (r.j[a] < s.n) v += r.c[a] * (x[i] - x[r.j[a]]);
    return v;
}

/// ve = c_Edge times each edge row's value on x.
void edgeValues(const System &s, const double *x, std::vector<double> &ve) {
    ve.resize(s.edge.size());
    forBlocks(s.n, [&](size_t lo, size_t hi) {
        for (size_t i = lo; i < hi; ++i)
            if (s.edgeOf[i] != UINT32_MAX)
                ve[s.edgeOf[i]] = s.cEdge * edgeValue(s, uint32_t(i), s.edge[s.edgeOf[i]], x);
    });
}

/// f(k, coef) for the edge rows that hold x_j: j's own, then its
/// neighbours' in direction order.
template <typename F> inline void forEdgeRowsAt(const System &s, uint32_t j, const F &f) {
    if (!s.nearEdge[j]) return;
    if (s.edgeOf[j] != UINT32_MAX) f(j, edgeCoef(s, j, j));
    for (int d = 0; d < 6; ++d) {
        const uint32_t k = realNb(s, j, d);
        if (k < s.n && s.edgeOf[k] != UINT32_MAX) {
            const double c = edgeCoef(s, k, j);
            if (c != 0) f(k, c);
        }
    }
}

inline bool inS2(const System &s, uint32_t i) { return i < s.n && (s.mask[i] & kInS2); }

/// The curvature variation's diagonal times 4 h^6 (the Jacobi part of the
/// preconditioner only): each row u = P_n g over the S2 voxels i near j,
/// g = grad_h lap_h, counted with its interior stencil (j - i = +-b: g_b's
/// coefficient -+6, +-2b: +-1, s_b b + s_c c: s_b on g_b and s_c on g_c, in
/// units of 1/(2h^3), times f_b across a face), |P_n c|^2 = |c|^2 -
/// (n . c)^2; the Laplacians' rows dropped at a face are not told apart.
double variationDiagonal(const System &s, uint32_t j) {
    double v = 0;
    auto nOf = [&](uint32_t i) { return &s.n3[3 * size_t(i)]; };
    for (int b = 0; b < 3; ++b)
        for (int sb = 0; sb < 2; ++sb) {
            // The voxels i with j = i + sigma b, sigma = +1 for sb = 1: j's
            // neighbour on the other side.
            const int back = 2 * b + (sb ? 0 : 1);
            const uint32_t i1 = realNb(s, j, back);
            if (i1 >= s.n) continue;
            auto f2 = [&](uint32_t i, int a) { return faceScale(s, i, a) * faceScale(s, i, a); };
            if (inS2(s, i1)) v += 36 * f2(i1, b) * (1 - nOf(i1)[b] * nOf(i1)[b]);
            const uint32_t i2 = realNb(s, i1, back);
            if (inS2(s, i2)) v += f2(i2, b) * (1 - nOf(i2)[b] * nOf(i2)[b]);
            for (int c = b + 1; c < 3; ++c)
                for (int sc = 0; sc < 2; ++sc) {
                    const uint32_t i3 = realNb(s, i1, 2 * c + (sc ? 0 : 1));
                    if (!inS2(s, i3)) continue;
                    const float *m = nOf(i3);
                    const double fb = faceScale(s, i3, b), fc = faceScale(s, i3, c);
                    const double nc = (sb ? fb : -fb) * m[b] + (sc ? fc : -fc) * m[c];
                    v += fb * fb + fc * fc - nc * nc;
                }
        }
    return v;
}

void buildSystem(const FloatGrid &phi, const BendingParams &P, double rho,
                 const std::vector<Vec3> &points, const std::vector<BendingRay> &rays, System &s) {
    const double h = P.h;
    s.h = h;
    Int32Tree idx(phi.tree(), -1, openvdb::TopologyCopy());
    enumerate(phi, P.interior, idx, s);
    const size_t n = s.n;
    s.nbp.assign(6 * (n + 1), uint32_t(n));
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
                                          // At the domain's faces the neighbour is the voxel itself (s.face).
                                          const int j = ia.getValue(clampToBox(q, P.interior));
                                          if (j >= 0) s.nbp[6 * size_t(i) + d] = uint32_t(j);
                                          all = all && j >= 0;
                                      }
                                      s.inS[i] = all;
                                  }
                              }
                          });
    }
    s.face.assign(n, 0);
    s.mask.assign(n, 0);
    for (size_t i = 0; i < n; ++i)
        for (int k = 0; k < 6; ++k)
            if (s.nbp[6 * i + k] == i) s.face[i] |= uint8_t(1 << (k >> 1));
    forBlocks(n, [&](size_t lo, size_t hi) {
        for (size_t i = lo; i < hi; ++i) {
            if (!s.inS[i]) continue;
            for (int k = 0; k < 3; ++k) {
                const int a = kQuad[k][0], b = kQuad[k][1];
                const uint32_t ia = realNb(s, uint32_t(i), 2 * a + 1);
                const uint32_t ib = realNb(s, uint32_t(i), 2 * b + 1);
                if (ia >= n || ib >= n || !s.inS[ia] || !s.inS[ib]) continue;
                const uint32_t iab = realNb(s, ia, 2 * b + 1);
                if (iab >= n || !s.inS[iab] || realNb(s, ib, 2 * a + 1) != iab) continue;
                s.mask[i] |= uint8_t(1 << k);
            }
            bool all = true; // S2: the 6 neighbours in S too (real: i is in S)
            for (int d = 0; d < 6; ++d) all = all && s.inS[s.nbp[6 * i + d]];
            if (all) s.mask[i] |= kInS2;
        }
    });
    // Weights (docs/method.md): the band sums are divided by the band's
    // thickness T so that they are surface integrals.
    const int W = P.rebuild.halfWidth;
    const double T = 2.0 * (W - 1) * h;
    s.cB = P.lambdaB * h * h * h / T;
    s.cMu = P.lambdaB / (T * rho * h);
    // The distance property kept: (n^k . grad_h (phi - phi^k))^2, the
    // change constant along the normals (a stabiliser: weight in units of
    // the bending's stiffness at the voxel scale).
    s.cE = P.distanceWeight * P.lambdaB / (h * h) * h * h * h / T;
    s.cEdge = kEdge * P.lambdaB / (h * h) * h * h * h / T;
    // The curvature variation, lambda_B beta L^2 int |grad_Gamma H|^2
    // (docs/method.md, "Curvature variation"): L^2 makes it dimensionless.
    s.cV = P.lambdaB * P.curvatureVariation * P.L * P.L * h * h * h / T;
    s.n3.assign(3 * n, 0.f);
    forBlocks(n, [&](size_t lo, size_t hi) {
        for (size_t i = lo; i < hi; ++i) {
            if (!s.inS[i]) continue;
            const uint32_t *q = &s.nbp[6 * i]; // all real: i is in S
            Vec3 g;
            for (int a = 0; a < 3; ++a)
                g[a] = faceScale(s, i, a) * (s.phi0[q[2 * a + 1]] - s.phi0[q[2 * a]]);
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
        addTrilinear(r, y, h, P.interior, ia, pa, nullptr);
        if (!r.idx.empty()) s.rows.push_back(std::move(r));
    }
    s.nPointRows = s.rows.size();
    s.raysHit = 0;
    const double samples[] = {-1.0, 0.0, 1.0}; // along N, voxels: grad phi is constant there
    const double wN = P.lambdaN * 10.0 / 3.0;
    // A contour ray that cuts the surface touches it at its chord's middle
    // (docs/method.md, "Contour rays"): phi there is a row as a point's, the
    // normal rows are there; a deeper chord is met at its entry, as a
    // highlight's ray (the paper's), and one that passes outside pulls nothing.
    const double reach = 1.5 * h;
    std::vector<RayHit> hits(rays.size());
    std::vector<char> touches(rays.size(), 0);
    std::vector<double> angle(rays.size(), 0.0);
    for (size_t k = 0; k < rays.size(); ++k) {
        const BendingRay &ray = rays[k];
        RayHit hit, entry;
        if (ray.contour) hit = chordMiddle(phi, ray.origin, ray.direction, P.worldBox, &entry);
        touches[k] = hit.hit && hit.phi > -reach;
        if (!touches[k])
            hit = ray.contour ? entry : firstCrossing(phi, ray.origin, ray.direction, P.worldBox);
        hits[k] = hit;
        if (hit.hit) angle[k] = angleTo(hit, ray.N);
    }
    // The normals' robust scale (BendingParams::normalScale): the larger of
    // the floor and 3 times the median angle, so that while the surface is
    // still far from its data (every angle large) all pull alike.
    double scale = 0;
    if (P.normalScale > 0) {
        std::vector<double> a;
        for (size_t k = 0; k < rays.size(); ++k)
            if (hits[k].hit) a.push_back(angle[k]);
        scale = P.normalScale * M_PI / 180;
        if (!a.empty()) {
            std::nth_element(a.begin(), a.begin() + a.size() / 2, a.end());
            scale = std::max(scale, 3 * a[a.size() / 2]);
        }
    }
    for (size_t k = 0; k < rays.size(); ++k) {
        const BendingRay &ray = rays[k];
        const RayHit &hit = hits[k];
        const bool touch = touches[k];
        if (!hit.hit) continue;
        ++s.raysHit;
        const double q = scale > 0 ? angle[k] / scale : 0, wRay = wN / (1 + q * q);
        if (touch) {
            Row r;
            r.w = wP;
            addTrilinear(r, hit.position, h, P.interior, ia, pa, nullptr);
            if (!r.idx.empty()) s.rows.push_back(std::move(r));
        }
        for (double sv : samples)
            for (int a = 0; a < 3; ++a) {
                Vec3 axis(0.0);
                axis[a] = 1;
                Row r;
                r.w = wRay;
                r.b = ray.N[a];
                addTrilinear(r, hit.position + sv * h * ray.N, h, P.interior, ia, pa, &axis);
                if (!r.idx.empty()) s.rows.push_back(std::move(r));
            }
    }
    edgeRows(phi, s);
    // Jacobi: the diagonal of the Hessian terms, the proximal term and the rows.
    s.diag.assign(n, 0.0);
    const double ih4 = 1.0 / (h * h * h * h);
    forBlocks(n, [&](size_t lo, size_t hi) {
        for (size_t i = lo; i < hi; ++i) {
            const uint32_t u = uint32_t(i);
            double d = 0;
            for (int a = 0; a < 3; ++a) {
                // Its own second difference and its neighbours' (none across
                // a face: those rows are dropped).
                for (int side = 0; side < 2; ++side) {
                    const uint32_t k = s.nbp[6 * i + 2 * a + side];
                    if (k != u && k < n && s.inS[k] && !((s.face[k] >> a) & 1)) d += 1;
                }
                if (s.inS[i] && !((s.face[i] >> a) & 1)) d += 4;
            }
            for (int k = 0; k < 3; ++k) {
                uint32_t cells[4];
                cellsHolding(s, u, k, cells);
                for (uint32_t c : cells)
                    if (c < n && ((s.mask[c] >> k) & 1)) d += 2;
            }
            double e = 0;
            forEdgeRowsAt(s, u, [&](uint32_t, double c) { e += c * c; });
            s.diag[i] = s.cB * d * ih4 + s.cMu + s.cE * 0.5 / (h * h) + s.cEdge * e;
            if (s.cV > 0) s.diag[i] += s.cV * variationDiagonal(s, u) * ih4 / (4 * h * h);
        }
    });
    for (const Row &r : s.rows)
        for (size_t k = 0; k < r.idx.size(); ++k) s.diag[r.idx[k]] += r.w * r.a[k] * r.a[k];
    rowsTranspose(s);
}

/// Scratch of the operator's passes: t = H_S x (6 an unknown: the second
/// differences xx, yy, zz at the voxel, then the mixed xy, xz, yz of the
/// cell with it as lower corner), w3 = n^k (G x) (both with a zero padding
/// slot n, the neighbour "none" of nbp), the data rows' values, the edge
/// rows', the blocks' partial sums.
struct Work {
    std::vector<double> t, w3, v, ve, part;
    std::vector<double> gv, rv; // the curvature variation's (variationPass)
};

void rowsTranspose(System &s) {
    s.rowStart.assign(s.n + 1, 0);
    for (const Row &r : s.rows)
        for (int i : r.idx) ++s.rowStart[size_t(i) + 1];
    for (size_t i = 0; i < s.n; ++i) s.rowStart[i + 1] += s.rowStart[i];
    s.rowEntry.resize(s.rowStart[s.n]);
    std::vector<uint32_t> fill(s.rowStart.begin(), s.rowStart.end() - 1);
    for (size_t r = 0; r < s.rows.size(); ++r)
        for (size_t k = 0; k < s.rows[r].idx.size(); ++k)
            s.rowEntry[fill[size_t(s.rows[r].idx[k])]++] = {uint32_t(r), s.rows[r].a[k]};
}

/// Pass 1 on x: t = H_S x, the Hessian's differences (docs/method.md): on
/// S the second difference along each axis (none across a domain face:
/// free faces, faceScale), and the mixed
/// difference of each cell whose four corners are in S, else 0; and
/// w3 = n^k (G x), G x = n^k . grad_h x (central differences, one-sided
/// across a face) on S, else 0.
void firstPass(const System &s, const std::vector<double> &x, Work &w) {
    const size_t n = s.n;
    w.t.resize(6 * (n + 1));
    w.w3.resize(3 * (n + 1));
    for (int k = 0; k < 6; ++k) w.t[6 * n + k] = 0;
    w.w3[3 * n] = w.w3[3 * n + 1] = w.w3[3 * n + 2] = 0;
    const double ih2 = 1.0 / (s.h * s.h), i2h = 0.5 / s.h;
    forBlocks(n, [&](size_t lo, size_t hi) {
        for (size_t i = lo; i < hi; ++i) {
            double *w3 = &w.w3[3 * i], *t = &w.t[6 * i];
            if (!s.inS[i]) {
                for (int k = 0; k < 6; ++k) t[k] = 0;
                w3[0] = w3[1] = w3[2] = 0;
                continue;
            }
            const uint32_t *q = &s.nbp[6 * i];
            const uint8_t mk = s.mask[i], fc = s.face[i];
            for (int a = 0; a < 3; ++a)
                t[a] = ((fc >> a) & 1) ? 0.0 : (x[q[2 * a]] + x[q[2 * a + 1]] - 2 * x[i]) * ih2;
            for (int k = 0; k < 3; ++k) {
                if (!((mk >> k) & 1)) {
                    t[3 + k] = 0;
                    continue;
                }
                uint32_t c[4];
                cellCorners(s, uint32_t(i), k, c);
                t[3 + k] = (x[c[3]] - x[c[1]] - x[c[2]] + x[c[0]]) * ih2;
            }
            const float *m = &s.n3[3 * i];
            double f[3], u = 0;
            for (int a = 0; a < 3; ++a) {
                f[a] = faceScale(s, i, a);
                u += m[a] * f[a] * (x[q[2 * a + 1]] - x[q[2 * a]]);
            }
            u *= i2h;
            for (int a = 0; a < 3; ++a) w3[a] = m[a] * f[a] * u;
        }
    });
}

/// (H_S^T t)_j h^2, the thin-plate energy's weights (1 on the second
/// differences, 2 on the mixed ones) included: the rows whose stencils
/// hold j. The second differences' transpose is their own stencil (the
/// neighbour table is symmetric, a face's ghost a self-loop); the mixed
/// ones' goes through j's real neighbours (a ghost is none).
inline double hessT(const System &s, const double *t, uint32_t j) {
    const double *tj = &t[6 * size_t(j)];
    const uint32_t *q = &s.nbp[6 * size_t(j)];
    double sum = 0;
    for (int a = 0; a < 3; ++a)
        sum += t[6 * size_t(q[2 * a]) + a] + t[6 * size_t(q[2 * a + 1]) + a] - 2 * tj[a];
    for (int k = 0; k < 3; ++k) {
        uint32_t c[4];
        cellsHolding(s, j, k, c);
        sum += 2 * (tj[3 + k] - t[6 * size_t(c[1]) + 3 + k] - t[6 * size_t(c[2]) + 3 + k] +
                    t[6 * size_t(c[3]) + 3 + k]);
    }
    return sum;
}

/// The thin-plate energy's density at i from t = H_S x.
inline double hessSquared(const double *t) {
    return t[0] * t[0] + t[1] * t[1] + t[2] * t[2] + 2 * (t[3] * t[3] + t[4] * t[4] + t[5] * t[5]);
}

/// (G^T u)_j times 2h, from w3 = n^k u: the rows whose -a / +a neighbour
/// is j. At the domain's faces the ghost is the voxel itself: its column
/// enters with the opposite sign.
inline double gradT(const System &s, const double *w3, size_t j) {
    const uint32_t *q = &s.nbp[6 * j];
    double g = 0;
    if (!s.face[j]) {
        for (int a = 0; a < 3; ++a) {
            g += w3[3 * q[2 * a] + a];
            g -= w3[3 * q[2 * a + 1] + a];
        }
    } else {
        for (int a = 0; a < 3; ++a) {
            const uint32_t im = q[2 * a], ip = q[2 * a + 1];
            g += im == j ? -w3[3 * j + a] : w3[3 * im + a];
            g -= ip == j ? -w3[3 * j + a] : w3[3 * ip + a];
        }
    }
    return g;
}

/// lap_h x at S from t = H_S x (the faces' dropped rows are zero in t).
inline double lapOf(const double *t, size_t i) { return t[6 * i] + t[6 * i + 1] + t[6 * i + 2]; }

/// The curvature variation's passes after firstPass (docs/method.md,
/// "Curvature variation"): gv = f_a (P_n grad_h lap_h x)_a on S2 (grad_h
/// central, one-sided across a face with its factor f_a; P_n = I - n^k
/// n^kT; else 0, the padding slot too), then rv = G^T gv times 2h.
void variationPass(const System &s, Work &w) {
    const size_t n = s.n;
    w.gv.resize(3 * (n + 1));
    w.rv.resize(n + 1);
    w.gv[3 * n] = w.gv[3 * n + 1] = w.gv[3 * n + 2] = w.rv[n] = 0;
    const double i2h = 0.5 / s.h;
    const double *t = w.t.data();
    forBlocks(n, [&](size_t lo, size_t hi) {
        for (size_t i = lo; i < hi; ++i) {
            if (!(s.mask[i] & kInS2)) {
                w.gv[3 * i] = w.gv[3 * i + 1] = w.gv[3 * i + 2] = 0;
                continue;
            }
            const uint32_t *q = &s.nbp[6 * i];
            double g[3], f[3];
            for (int a = 0; a < 3; ++a) {
                f[a] = faceScale(s, i, a);
                g[a] = f[a] * (lapOf(t, q[2 * a + 1]) - lapOf(t, q[2 * a])) * i2h;
            }
            const float *m = &s.n3[3 * i];
            const double d = m[0] * g[0] + m[1] * g[1] + m[2] * g[2];
            for (int a = 0; a < 3; ++a) w.gv[3 * i + a] = f[a] * (g[a] - m[a] * d);
        }
    });
    forBlocks(n, [&](size_t lo, size_t hi) {
        for (size_t j = lo; j < hi; ++j) w.rv[j] = gradT(s, w.gv.data(), j) * i2h;
    });
}

/// (L_S^T r)_j h^2: the Laplacians (the trace of firstPass's second
/// differences) whose stencils hold j.
inline double lapT(const System &s, const double *r, uint32_t j) {
    const uint32_t *q = &s.nbp[6 * size_t(j)];
    double sum = 0;
    for (int a = 0; a < 3; ++a) {
        for (int side = 0; side < 2; ++side) {
            const uint32_t k = q[2 * a + side];
            if (k < s.n && s.inS[k] && !((s.face[k] >> a) & 1)) sum += r[k];
        }
        if (s.inS[j] && !((s.face[j] >> a) & 1)) sum -= 2 * r[j];
    }
    return sum;
}

/// The curvature variation's energy cV sum |P_n grad_h lap_h x|^2 after
/// variationPass.
double variationEnergy(const System &s, const Work &w) {
    return s.cV * reduce(s.n, [&](size_t i) {
               double e = 0;
               for (int a = 0; a < 3; ++a) {
                   const double v = w.gv[3 * i + a] / faceScale(s, i, a);
                   e += v * v;
               }
               return e;
           });
}

/// y = A x = cB H_S^T W H_S x + cMu x + cE G^T G x + sum_rows w a (a . x)
/// + cV L_S^T G^T P_n G L_S x (W: the thin plate's weights); returns
/// x . y. Pass 2 adds each unknown's row contributions in row order and
/// the blocks' partial sums of x . y.
double applyDot(const System &s, const std::vector<double> &x, Work &w, std::vector<double> &y) {
    const size_t n = s.n;
    firstPass(s, x, w);
    w.part.assign(s.blocks(), 0.0);
    const double ih2 = 1.0 / (s.h * s.h), i2h = 0.5 / s.h;
    w.v.resize(s.rows.size());
    for (size_t r = 0; r < s.rows.size(); ++r) w.v[r] = s.rows[r].w * s.rows[r].dot(x);
    edgeValues(s, x.data(), w.ve);
    const double *t = w.t.data(), *w3 = w.w3.data();
    const bool var = s.cV > 0;
    if (var) variationPass(s, w);
    const double *rv = w.rv.data();
    forBlocks(n, [&](size_t lo, size_t hi) {
        double dot = 0;
        for (size_t j = lo; j < hi; ++j) {
            double yj = s.cB * hessT(s, t, uint32_t(j)) * ih2 + s.cMu * x[j];
            if (var) yj += s.cV * lapT(s, rv, uint32_t(j)) * ih2;
            yj += s.cE * gradT(s, w3, j) * i2h;
            for (uint32_t e = s.rowStart[j]; e < s.rowStart[j + 1]; ++e)
                yj += w.v[s.rowEntry[e].row] * s.rowEntry[e].a;
            forEdgeRowsAt(s, uint32_t(j),
                          [&](uint32_t k, double c) { yj += w.ve[s.edgeOf[k]] * c; });
            y[j] = yj;
            dot += x[j] * yj;
        }
        w.part[lo / kBlock] = dot;
    });
    return sumParts(w.part);
}

/// The two-level preconditioner's coarse space (docs/method.md, "Two-level
/// preconditioner"): the trilinear hats of a grid M voxels apart, read at
/// each unknown's closest point on the zero set of phi^k. The coarse
/// functions are constant along the normals (the distance term's near-null
/// directions) and smooth along the surface: the slow modes of the step.
/// A_c = P^T A P exactly (Galerkin), factored by a banded Cholesky.
struct Coarse {
    size_t m = 0;  // coarse unknowns (the hats)
    size_t bw = 0; // A_c's half bandwidth
    // P: each unknown's closest point lies in one cell of the coarse grid;
    // its row of P is the trilinear weights of that cell's 8 corners.
    size_t cells = 0;                 // the cells that hold a closest point
    std::vector<uint32_t> cellOf;     // an unknown's cell
    std::vector<openvdb::Vec3f> frac; // its closest point in the cell, in [0, 1]^3
    std::vector<uint32_t> corner;     // 8 a cell: its corners' hats (m: left out)
    // The unknowns of cell C, byCell[cellStart[C] .. cellStart[C + 1]), in
    // order; hat J's corners 8 C + k, hatAt[hatStart[J] .. hatStart[J + 1]),
    // in order (P^T by rows).
    std::vector<uint32_t> cellStart, byCell, hatStart, hatAt;
    std::vector<double> chol; // the factor: row I, column J at I (bw + 1) + I - J
    bool ok = false;          // factored: use it
    /// P(i, :): the weights of the corners of i's cell, corner k at w[k].
    void weights(size_t i, double w[8]) const {
        const openvdb::Vec3f &f = frac[i];
        const double x[2] = {1.0 - f.x(), f.x()}, y[2] = {1.0 - f.y(), f.y()},
                     z[2] = {1.0 - f.z(), f.z()};
        for (int k = 0; k < 8; ++k) w[k] = x[k & 1] * y[(k >> 1) & 1] * z[(k >> 2) & 1];
    }
    /// u += c P(i, :)
    void addRow(Row &u, size_t i, double c) const {
        double w[8];
        weights(i, w);
        const uint32_t *J = &corner[8 * size_t(cellOf[i])];
        for (int k = 0; k < 8; ++k)
            if (J[k] < m) u.add(int(J[k]), c * w[k]);
    }
    double &at(size_t I, size_t J) { return chol[I * (bw + 1) + (I - J)]; }
    double at(size_t I, size_t J) const { return chol[I * (bw + 1) + (I - J)]; }
};

/// The fine unknowns that the terms owned by unknown i read (ownedTerms),
/// L[0 .. count): i, its 6 neighbours (nbp's, the padding slot n where
/// there is none), the far corners of its 3 mixed cells (n where the cell
/// is not in S); on S2 with the curvature variation, the other unknowns of
/// its rows (i + 2a, i +- a +- b: 25 in all). And those rows, P_n g with
/// g_b = f_b (lap_h(i + b) - lap_h(i - b)) / 2h: row a's coefficient on
/// L[pos[e]] is v[a][e], e < nv.
constexpr int kLocal = 28, kRing = 25;
struct Local {
    uint32_t L[kLocal];
    int count = 0;
    int nv = 0;
    int pos[kRing];
    double v[3][kRing];
};
inline void localUnknowns(const System &s, uint32_t i, Local &l) {
    uint32_t *L = l.L;
    L[0] = i;
    for (int d = 0; d < 6; ++d) L[1 + d] = s.nbp[6 * size_t(i) + d];
    for (int k = 0; k < 3; ++k) {
        L[7 + k] = uint32_t(s.n);
        if (!s.inS[i] || !((s.mask[i] >> k) & 1)) continue;
        uint32_t c[4];
        cellCorners(s, i, k, c);
        L[7 + k] = c[3];
    }
    l.count = 10;
    l.nv = 0;
    if (!(s.cV > 0) || !(s.mask[i] & kInS2)) return;
    // The rows' entries, one per unknown (a face's ghost is the voxel
    // itself: the same unknown by two ways).
    int ring[kLocal];
    for (int &r : ring) r = -1;
    double g[3][kRing] = {};
    auto entry = [&](uint32_t u) -> int {
        int p = 0;
        while (p < l.count && L[p] != u) ++p;
        if (p == l.count) L[l.count++] = u;
        if (ring[p] < 0) {
            ring[p] = l.nv;
            l.pos[l.nv++] = p;
        }
        return ring[p];
    };
    const double ih2 = 1.0 / (s.h * s.h), i2h = 0.5 / s.h;
    for (int b = 0; b < 3; ++b) {
        const double fb = faceScale(s, i, b) * i2h;
        for (int side = 0; side < 2; ++side) {
            const uint32_t k = s.nbp[6 * size_t(i) + 2 * b + side]; // in S: i is in S2
            const double sg = side ? fb : -fb;
            for (int c = 0; c < 3; ++c) {
                if ((s.face[k] >> c) & 1) continue; // a dropped row of lap_h
                g[b][entry(s.nbp[6 * size_t(k) + 2 * c])] += sg * ih2;
                g[b][entry(s.nbp[6 * size_t(k) + 2 * c + 1])] += sg * ih2;
                g[b][entry(k)] -= 2 * sg * ih2;
            }
        }
    }
    const float *m = &s.n3[3 * size_t(i)];
    for (int e = 0; e < l.nv; ++e) {
        const double d = m[0] * g[0][e] + m[1] * g[1][e] + m[2] * g[2][e];
        for (int a = 0; a < 3; ++a) l.v[a][e] = g[a][e] - m[a] * d;
    }
}

/// f(c, pos, a, count) for the terms c u u^T of A owned by unknown i, u =
/// sum_e a[e] e_{L[pos[e]]} over the unknowns L of localUnknowns: the
/// proximal term, on S the second differences, the mixed differences and
/// the distance term (as applyDot applies them), and i's band-edge row
/// (edge, or null), and the curvature variation's rows (Local).
template <typename F> void ownedTerms(const System &s, uint32_t i, const Local &l, const F &f) {
    const uint32_t *L = l.L;
    const double ih2 = 1.0 / (s.h * s.h), i2h = 0.5 / s.h;
    for (int a = 0; a < 3 && l.nv > 0; ++a) f(s.cV, l.pos, l.v[a], l.nv);
    {
        const int pos[1] = {0};
        const double a[1] = {1.0};
        f(s.cMu, pos, a, 1);
    }
    if (s.inS[i]) {
        for (int a = 0; a < 3; ++a) {
            if ((s.face[i] >> a) & 1) continue;
            const int pos[3] = {0, 1 + 2 * a, 2 + 2 * a};
            const double c[3] = {-2 * ih2, ih2, ih2};
            f(s.cB, pos, c, 3);
        }
        for (int k = 0; k < 3; ++k) {
            if (!((s.mask[i] >> k) & 1)) continue;
            // cellCorners: i, its +a and +b neighbours, the far corner.
            const int pos[4] = {0, 2 + 2 * kQuad[k][0], 2 + 2 * kQuad[k][1], 7 + k};
            const double c[4] = {ih2, -ih2, -ih2, ih2};
            f(2 * s.cB, pos, c, 4);
        }
        const float *mm = &s.n3[3 * size_t(i)];
        int pos[6];
        double c[6];
        for (int a = 0; a < 3; ++a) {
            const double g = mm[a] * faceScale(s, i, a) * i2h;
            pos[2 * a] = 2 + 2 * a;
            c[2 * a] = g;
            pos[2 * a + 1] = 1 + 2 * a;
            c[2 * a + 1] = -g;
        }
        f(s.cE, pos, c, 6);
    }
    if (s.edgeOf[i] != UINT32_MAX) {
        const System::EdgeRow &r = s.edge[s.edgeOf[i]];
        int pos[4] = {0};
        double c[4] = {r.c[0] + r.c[1] + r.c[2]};
        int cnt = 1;
        for (int a = 0; a < 3; ++a) {
            if (r.j[a] >= s.n) continue;
            int p = 1; // the row's neighbours are among L[1 .. 6]
            while (p < 7 && L[p] != r.j[a]) ++p;
            if (p == 7) continue;
            pos[cnt] = p;
            c[cnt++] = -r.c[a];
        }
        f(s.cEdge, pos, c, cnt);
    }
}

/// The terms of one owner pushed through P and summed in a small dense
/// matrix over its hats, then added to A_c's band.
struct OwnerAssembly {
    static constexpr int kMax = 8 * kLocal;
    Local l;
    uint32_t J[kMax];      // the owner's hats (coarse numbers)
    int slot[kLocal][8];   // each local unknown's hats' slots (-1: left out)
    double wgt[kLocal][8]; // and their weights
    bool mapped[kLocal];   // its slots are known
    double u[kMax];        // a term's vector over the slots
    double A[kMax * kMax]; // the owner's sum, A[a kMax + b] for slots a <= b
    int k = 0;

    void map(const Coarse &c, int p) {
        mapped[p] = true;
        c.weights(l.L[p], wgt[p]);
        const uint32_t cell = c.cellOf[l.L[p]];
        for (int q = 0; q < p; ++q) // a neighbour in the same cell: the same slots
            if (mapped[q] && c.cellOf[l.L[q]] == cell) {
                for (int e = 0; e < 8; ++e) slot[p][e] = slot[q][e];
                return;
            }
        const uint32_t *Jc = &c.corner[8 * size_t(cell)];
        for (int e = 0; e < 8; ++e) {
            slot[p][e] = -1;
            if (Jc[e] >= c.m) continue;
            int q = 0;
            while (q < k && J[q] != Jc[e]) ++q;
            if (q == k) J[k++] = Jc[e];
            slot[p][e] = q;
        }
    }
    /// The owner i's hats; and its terms' sum unless spanOnly.
    void add(const System &s, const Coarse &c, uint32_t i, bool spanOnly = false) {
        localUnknowns(s, i, l);
        k = 0;
        for (bool &b : mapped) b = false;
        ownedTerms(s, i, l, [&](double, const int *pos, const double *, int cnt) {
            for (int t = 0; t < cnt; ++t)
                if (!mapped[pos[t]]) map(c, pos[t]);
        });
        if (spanOnly) return;
        for (int a = 0; a < k; ++a)
            for (int b = a; b < k; ++b) A[a * kMax + b] = 0;
        double *__restrict uu = u;
        double *__restrict AA = A;
        ownedTerms(s, i, l, [&](double w, const int *pos, const double *coef, int cnt) {
            for (int a = 0; a < k; ++a) uu[a] = 0;
            for (int t = 0; t < cnt; ++t) {
                const int p = pos[t];
                for (int e = 0; e < 8; ++e)
                    if (slot[p][e] >= 0) uu[slot[p][e]] += coef[t] * wgt[p][e];
            }
            for (int a = 0; a < k; ++a) {
                if (uu[a] == 0) continue;
                const double wa = w * uu[a];
                double *row = AA + a * kMax;
                for (int b = a; b < k; ++b) row[b] += wa * uu[b];
            }
        });
    }
    /// The smallest and largest hat the owner's terms touch (k == 0: none).
    void span(uint32_t &lo, uint32_t &hi) const {
        lo = UINT32_MAX;
        hi = 0;
        for (int a = 0; a < k; ++a) {
            lo = std::min(lo, J[a]);
            hi = std::max(hi, J[a]);
        }
    }
    void flush(Coarse &c) const {
        for (int a = 0; a < k; ++a)
            for (int b = a; b < k; ++b) {
                const double v = A[a * kMax + b];
                if (v == 0) continue; // never in one term: maybe beyond the band
                c.at(std::max(J[a], J[b]), std::min(J[a], J[b])) += v;
            }
    }
};

/// A_c = P^T A P = sum c u u^T into c.chol (c.bw set, zeroed). Each
/// unknown's own terms (ownedTerms) are summed per owner and added to the
/// band; the owners are grouped in chunks of R = 2 (bw + 1) coarse rows by
/// the smallest hat they touch, so an owner writes its chunk's rows and the
/// next one's, and the even chunks, then the odd ones, run in parallel. The
/// data rows follow, serially. Every sum is in a fixed order: the result
/// does not depend on the thread count.
void assembleCoarse(const System &s, Coarse &c) {
    const size_t n = s.n, m = c.m, R = 2 * (c.bw + 1);
    const size_t chunks = (m + R - 1) / R;
    // Each owner's chunk (chunks: no hat; chunks + 1: wider than a chunk,
    // added serially after the others).
    std::vector<uint32_t> chunkOf(n);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, s.blocks()),
                      [&](const tbb::blocked_range<size_t> &r) {
                          auto as = std::make_unique<OwnerAssembly>();
                          for (size_t b = r.begin(); b != r.end(); ++b)
                              for (size_t i = b * kBlock; i < std::min(n, (b + 1) * kBlock); ++i) {
                                  as->add(s, c, uint32_t(i), true);
                                  uint32_t lo, hi;
                                  as->span(lo, hi);
                                  chunkOf[i] = as->k == 0     ? uint32_t(chunks)
                                               : hi - lo >= R ? uint32_t(chunks + 1)
                                                              : uint32_t(lo / R);
                              }
                      });
    std::vector<uint32_t> start, order;
    groupByKey(chunkOf, chunks + 2, start, order);
    auto chunk = [&](OwnerAssembly &as, size_t g) {
        for (uint32_t e = start[g]; e < start[g + 1]; ++e) {
            as.add(s, c, order[e]);
            as.flush(c);
        }
    };
    for (size_t parity = 0; parity < 2; ++parity)
        tbb::parallel_for(tbb::blocked_range<size_t>(0, (chunks + 1 - parity) / 2),
                          [&](const tbb::blocked_range<size_t> &r) {
                              auto as = std::make_unique<OwnerAssembly>();
                              for (size_t g = r.begin(); g != r.end(); ++g)
                                  chunk(*as, 2 * g + parity);
                          });
    auto as = std::make_unique<OwnerAssembly>();
    chunk(*as, chunks + 1);
    Row u;
    for (size_t r = 0; r < s.rows.size(); ++r) {
        u.clear();
        const Row &row = s.rows[r];
        for (size_t e = 0; e < row.idx.size(); ++e) c.addRow(u, size_t(row.idx[e]), row.a[e]);
        for (size_t e1 = 0; e1 < u.idx.size(); ++e1) {
            const double a = row.w * u.a[e1];
            for (size_t e2 = 0; e2 < u.idx.size(); ++e2)
                if (u.idx[e1] >= u.idx[e2])
                    c.at(size_t(u.idx[e1]), size_t(u.idx[e2])) += a * u.a[e2];
        }
    }
}

/// P for the hats M voxels apart (c's cells, corners and m); returns A_c's
/// half bandwidth.
size_t layoutCoarse(const System &s, int M, Coarse &c) {
    const size_t n = s.n;
    // Closest points on the zero set, in coarse grid units: their cells
    // and where in them.
    std::vector<Coord> base(n);
    c.frac.resize(n);
    forBlocks(n, [&](size_t lo, size_t hi) {
        for (size_t i = lo; i < hi; ++i) {
            const Coord q = s.ijk[i];
            const Vec3 p =
                (Vec3(q.x(), q.y(), q.z()) - (s.phi0[i] / s.h) * Vec3(s.nrm[i])) / double(M);
            base[i] = Coord(int(std::floor(p.x())), int(std::floor(p.y())), int(std::floor(p.z())));
            c.frac[i] = openvdb::Vec3f(p - Vec3(base[i].x(), base[i].y(), base[i].z()));
        }
    });
    // The cells and hats touched, on a dense grid over their box, numbered
    // with the closest points' longest extent outermost (a small bandwidth).
    Coord lo(INT32_MAX), hi(INT32_MIN);
    for (size_t i = 0; i < n; ++i) {
        lo.minComponent(base[i]);
        hi.maxComponent(base[i]);
    }
    const Coord ext = hi - lo + Coord(2);
    int ax[3] = {0, 1, 2};
    std::sort(ax, ax + 3,
              [&](int a, int b) { return ext[a] > ext[b] || (ext[a] == ext[b] && a < b); });
    const size_t e1 = size_t(ext[ax[1]]), e2 = size_t(ext[ax[2]]);
    auto dense = [&](const Coord &q) {
        return (size_t(q[ax[0]] - lo[ax[0]]) * e1 + size_t(q[ax[1]] - lo[ax[1]])) * e2 +
               size_t(q[ax[2]] - lo[ax[2]]);
    };
    const size_t D = size_t(ext[ax[0]]) * e1 * e2;
    std::vector<uint32_t> cellNum(D, 0), hatNum(D, 0);
    for (size_t i = 0; i < n; ++i) cellNum[dense(base[i])] = 1;
    std::vector<size_t> cellAt; // each cell's dense index
    for (size_t d = 0; d < D; ++d)
        if (cellNum[d]) {
            cellNum[d] = uint32_t(cellAt.size());
            cellAt.push_back(d);
        }
    c.cells = cellAt.size();
    c.cellOf.resize(n);
    forBlocks(n, [&](size_t lo, size_t hi) {
        for (size_t i = lo; i < hi; ++i) c.cellOf[i] = cellNum[dense(base[i])];
    });
    std::vector<Coord>().swap(base);
    // Corner k of the cell at dense index d (corners lie inside the box:
    // ext is the cells' extent + 1).
    size_t step[3];
    step[ax[0]] = e1 * e2;
    step[ax[1]] = e2;
    step[ax[2]] = 1;
    auto cornerAt = [&](size_t d, int k) {
        return d + ((k & 1) ? step[0] : 0) + ((k & 2) ? step[1] : 0) + ((k & 4) ? step[2] : 0);
    };
    for (size_t d : cellAt)
        for (int k = 0; k < 8; ++k) hatNum[cornerAt(d, k)] = 1;
    size_t touched = 0;
    for (uint32_t &J : hatNum)
        if (J) J = uint32_t(touched++);
    // The unknowns by cell, each cell's in order.
    groupByKey(c.cellOf, c.cells, c.cellStart, c.byCell);
    // Each hat's weight over the band, summed cell by cell in order.
    std::vector<double> cellMass(8 * c.cells, 0.0);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, c.cells),
                      [&](const tbb::blocked_range<size_t> &r) {
                          for (size_t C = r.begin(); C != r.end(); ++C)
                              for (uint32_t e = c.cellStart[C]; e < c.cellStart[C + 1]; ++e) {
                                  double w[8];
                                  c.weights(c.byCell[e], w);
                                  for (int k = 0; k < 8; ++k) cellMass[8 * C + k] += w[k];
                              }
                      });
    std::vector<double> mass(touched, 0.0);
    for (size_t C = 0; C < c.cells; ++C)
        for (int k = 0; k < 8; ++k) mass[hatNum[cornerAt(cellAt[C], k)]] += cellMass[8 * C + k];
    // Hats that barely touch the band (less than a voxel's worth) are left
    // out: their columns would make A_c near-singular.
    std::vector<uint32_t> renum(touched);
    size_t m = 0;
    for (size_t J = 0; J < touched; ++J) renum[J] = mass[J] >= 1.0 ? uint32_t(m++) : UINT32_MAX;
    c.m = m;
    c.corner.resize(8 * c.cells);
    for (size_t C = 0; C < c.cells; ++C)
        for (int k = 0; k < 8; ++k) {
            const uint32_t J = renum[hatNum[cornerAt(cellAt[C], k)]];
            c.corner[8 * C + k] = J == UINT32_MAX ? uint32_t(m) : J;
        }
    if (m == 0) return 0;
    // P^T by rows: each hat's (cell, corner) pairs, in order (the hats
    // left out under key m).
    groupByKey(c.corner, m + 1, c.hatStart, c.hatAt);
    // A_c's bandwidth: the spread of the hats of an unknown and its
    // neighbours (the rows of L_S and G), of each mixed cell's corners, of
    // the curvature variation's rows and of each row's unknowns. A cell's
    // hats span [cellLo, cellHi].
    std::vector<uint32_t> cellLo(c.cells, UINT32_MAX), cellHi(c.cells, 0);
    for (size_t C = 0; C < c.cells; ++C)
        for (int k = 0; k < 8; ++k)
            if (c.corner[8 * C + k] < m) {
                cellLo[C] = std::min(cellLo[C], c.corner[8 * C + k]);
                cellHi[C] = std::max(cellHi[C], c.corner[8 * C + k]);
            }
    auto spread = [&](const uint32_t *ids, size_t count) -> size_t {
        uint32_t a = UINT32_MAX, b = 0;
        for (size_t e = 0; e < count; ++e) {
            const uint32_t C = c.cellOf[ids[e]];
            a = std::min(a, cellLo[C]);
            b = std::max(b, cellHi[C]);
        }
        return a <= b ? size_t(b - a) : 0;
    };
    std::vector<size_t> part(s.blocks(), 0);
    forBlocks(n, [&](size_t lo, size_t hi) {
        size_t b = 0;
        Local l;
        for (size_t i = lo; i < hi; ++i) {
            if (s.cV > 0 && (s.mask[i] & kInS2)) { // the curvature variation's rows
                localUnknowns(s, uint32_t(i), l);
                uint32_t ids[kLocal];
                size_t count = 0;
                for (int e = 0; e < l.nv; ++e) ids[count++] = l.L[l.pos[e]];
                b = std::max(b, spread(ids, count));
            }
            uint32_t ids[7];
            size_t count = 0;
            ids[count++] = uint32_t(i);
            if (s.inS[i])
                for (int k = 0; k < 6; ++k) ids[count++] = s.nbp[6 * i + k]; // real: in S
            b = std::max(b, spread(ids, count));
            for (int k = 0; k < 3; ++k) {
                if (!((s.mask[i] >> k) & 1)) continue;
                uint32_t cc[4];
                cellCorners(s, uint32_t(i), k, cc);
                b = std::max(b, spread(cc, 4));
            }
        }
        part[lo / kBlock] = b;
    });
    size_t bw = *std::max_element(part.begin(), part.end());
    std::vector<uint32_t> ids;
    for (const Row &r : s.rows) {
        ids.assign(r.idx.begin(), r.idx.end());
        bw = std::max(bw, spread(ids.data(), ids.size()));
    }
    for (size_t i = 0; i < n; ++i) {
        if (s.edgeOf[i] == UINT32_MAX) continue;
        const System::EdgeRow &r = s.edge[s.edgeOf[i]];
        ids.assign({uint32_t(i)});
        for (uint32_t j : r.j)
            if (j < n) ids.push_back(j);
        bw = std::max(bw, spread(ids.data(), ids.size()));
    }
    return bw;
}

/// The coarse space of spacing M voxels on s, A_c assembled and factored;
/// c.ok false when M <= 0 or the factor breaks down (then the
/// preconditioner is Jacobi). Where the banded factor would hold more than
/// 8 numbers an unknown or cost more than 4000 flops an unknown (a large
/// surface: its bandwidth grows with the surface's cross-section), the
/// spacing is doubled until it does not.
void buildCoarse(const System &s, int M, Coarse &c) {
    c.ok = false;
    c.m = 0;
    const size_t n = s.n;
    if (M <= 0 || n == 0) return;
    size_t bw = 0;
    for (int Mi = M;; Mi *= 2) {
        bw = layoutCoarse(s, Mi, c);
        const double m = double(c.m), b = double(bw + 1);
        if (c.m == 0) return;
        if ((m * b <= 8.0 * double(n) && m * b * b <= 4000.0 * double(n)) || Mi >= 64) break;
    }
    const size_t m = c.m;
    c.bw = bw;
    c.chol.assign(m * (bw + 1), 0.0);
    assembleCoarse(s, c);
    // Banded Cholesky in place, right-looking: column K is final, then the
    // rows below it are updated, in parallel where that is worth it. Each
    // entry's updates come in K order, as in the row-by-row version (the
    // same numbers: the result does not depend on the threads).
    std::vector<double> d0(m), col(bw + 1);
    for (size_t I = 0; I < m; ++I) d0[I] = c.at(I, I);
    for (size_t K = 0; K < m; ++K) {
        const double sum = c.at(K, K);
        if (!(sum > 1e-12 * d0[K])) return; // not positive: Jacobi only
        const double lkk = std::sqrt(sum);
        c.at(K, K) = lkk;
        const size_t I1 = std::min(m - 1, K + bw);
        for (size_t I = K + 1; I <= I1; ++I) col[I - K] = (c.at(I, K) /= lkk);
        auto update = [&](size_t a, size_t b) {
            for (size_t I = a; I < b; ++I) {
                const double lik = col[I - K];
                double *row = &c.chol[I * (bw + 1)]; // row[I - J] = A(I, J)
                for (size_t J = K + 1; J <= I; ++J) row[I - J] -= lik * col[J - K];
            }
        };
        const size_t rows = I1 - K;
        if (rows < 128) {
            update(K + 1, I1 + 1);
        } else {
            tbb::parallel_for(
                tbb::blocked_range<size_t>(K + 1, I1 + 1, 32),
                [&](const tbb::blocked_range<size_t> &r) { update(r.begin(), r.end()); });
        }
    }
    c.ok = true;
}

/// y = A_c^-1 y with the banded factor.
void coarseSolve(const Coarse &c, std::vector<double> &y) {
    const size_t m = c.m, bw = c.bw;
    for (size_t I = 0; I < m; ++I) {
        double sum = y[I];
        for (size_t K = I > bw ? I - bw : 0; K < I; ++K) sum -= c.at(I, K) * y[K];
        y[I] = sum / c.at(I, I);
    }
    for (size_t I = m; I-- > 0;) {
        double sum = y[I];
        for (size_t K = I + 1; K <= std::min(m - 1, I + bw); ++K) sum -= c.at(K, I) * y[K];
        y[I] = sum / c.at(I, I);
    }
}

/// z = D^-1 r + P A_c^-1 P^T r (Jacobi alone without a coarse space);
/// returns r . z, per-block partial sums in block order. P^T r is summed
/// cell by cell (cs: each cell's 8 corners), then hat by hat.
double precondition(const System &s, const Coarse *c, const std::vector<double> &r,
                    std::vector<double> &z, std::vector<double> &rc, std::vector<double> &cs,
                    std::vector<double> &part) {
    const bool two = c && c->ok;
    if (two) {
        cs.resize(8 * c->cells);
        tbb::parallel_for(tbb::blocked_range<size_t>(0, c->cells),
                          [&](const tbb::blocked_range<size_t> &R) {
                              for (size_t C = R.begin(); C != R.end(); ++C) {
                                  double sum[8] = {0, 0, 0, 0, 0, 0, 0, 0}, w[8];
                                  for (uint32_t e = c->cellStart[C]; e < c->cellStart[C + 1]; ++e) {
                                      const uint32_t i = c->byCell[e];
                                      c->weights(i, w);
                                      for (int k = 0; k < 8; ++k) sum[k] += w[k] * r[i];
                                  }
                                  for (int k = 0; k < 8; ++k) cs[8 * C + k] = sum[k];
                              }
                          });
        rc.assign(c->m + 1, 0.0); // slot m: the hats left out
        tbb::parallel_for(tbb::blocked_range<size_t>(0, c->m),
                          [&](const tbb::blocked_range<size_t> &R) {
                              for (size_t J = R.begin(); J != R.end(); ++J) {
                                  double sum = 0;
                                  for (uint32_t e = c->hatStart[J]; e < c->hatStart[J + 1]; ++e)
                                      sum += cs[c->hatAt[e]];
                                  rc[J] = sum;
                              }
                          });
        coarseSolve(*c, rc);
    }
    forBlocks(s.n, [&](size_t lo, size_t hi) {
        double sum = 0, w[8];
        for (size_t i = lo; i < hi; ++i) {
            double zi = r[i] / s.diag[i];
            if (two) {
                c->weights(i, w);
                const uint32_t *J = &c->corner[8 * size_t(c->cellOf[i])];
                for (int k = 0; k < 8; ++k) zi += w[k] * rc[J[k]];
            }
            z[i] = zi;
            sum += r[i] * zi;
        }
        part[lo / kBlock] = sum;
    });
    return sumParts(part);
}

/// Conjugate gradients on s with the two-level preconditioner (Jacobi alone
/// without a coarse space), one iteration at a time (solveCG; BendingCG
/// times them). Reductions are per-block partial sums
/// added in block order.
struct CG {
    const System &s;
    const Coarse *coarse; // null or not factored: Jacobi alone
    std::vector<double> r, z, p, Ap, part, rc, cs;
    Work &w; // the operator's scratch, shared with the caller's (one copy)
    double rz = 0;
    CG(const System &sys, const Coarse *c, Work &work)
        : s(sys), coarse(c), r(s.n), z(s.n), p(s.n), Ap(s.n), part(sys.blocks()), w(work) {}
    /// The warm start x: r = b - A x, z = M^-1 r, p = z.
    void start(const std::vector<double> &b, const std::vector<double> &x) {
        applyDot(s, x, w, Ap);
        forBlocks(s.n, [&](size_t lo, size_t hi) {
            for (size_t i = lo; i < hi; ++i) r[i] = b[i] - Ap[i];
        });
        rz = precondition(s, coarse, r, z, rc, cs, part);
        p = z;
    }
    /// One iteration on x: A p, the vector updates, the preconditioner;
    /// false (x unchanged) when p^T A p is not positive.
    bool step(std::vector<double> &x) {
        const double pAp = applyDot(s, p, w, Ap);
        if (!(pAp > 0)) return false;
        const double a = rz / pAp;
        forBlocks(s.n, [&](size_t lo, size_t hi) {
            for (size_t i = lo; i < hi; ++i) {
                x[i] += a * p[i];
                r[i] -= a * Ap[i];
            }
        });
        const double rz1 = precondition(s, coarse, r, z, rc, cs, part);
        const double beta = rz1 / rz;
        rz = rz1;
        forBlocks(s.n, [&](size_t lo, size_t hi) {
            for (size_t i = lo; i < hi; ++i) p[i] = z[i] + beta * p[i];
        });
        return true;
    }
};

/// Preconditioned conjugate gradients from x (warm start); w: the
/// operator's scratch.
int solveCG(const System &s, const Coarse *c, const std::vector<double> &b, std::vector<double> &x,
            int maxIt, double tol, Work &w) {
    CG cg(s, c, w);
    cg.start(b, x);
    // Relative to the warm start's residual: b holds cMu phi^k, whose
    // scale says nothing of the step's.
    const double stop = tol * tol * cg.rz;
    int it = 0;
    for (; it < maxIt && cg.rz > stop; ++it)
        if (!cg.step(x)) break;
    return it;
}

/// The right-hand side of the step on phi^k: cMu phi^k, the rows' w b a,
/// and the distance term's c_E G^T G phi^k (w: scratch).
void rightHandSide(const System &s, std::vector<double> &b, Work &w) {
    const size_t n = s.n;
    b.assign(n, 0.0);
    forBlocks(n, [&](size_t lo, size_t hi) {
        for (size_t i = lo; i < hi; ++i) b[i] = s.cMu * s.phi0[i];
    });
    for (const Row &r : s.rows)
        for (size_t k = 0; k < r.idx.size(); ++k) b[r.idx[k]] += r.w * r.b * r.a[k];
    // The edge rows hold the change constant: b = their value on phi^k.
    edgeValues(s, s.phi0.data(), w.ve);
    forBlocks(n, [&](size_t lo, size_t hi) {
        for (size_t j = lo; j < hi; ++j)
            forEdgeRowsAt(s, uint32_t(j),
                          [&](uint32_t k, double c) { b[j] += w.ve[s.edgeOf[k]] * c; });
    });
    firstPass(s, s.phi0, w);
    const double i2h = 0.5 / s.h;
    forBlocks(n, [&](size_t lo, size_t hi) {
        for (size_t j = lo; j < hi; ++j) b[j] += s.cE * gradT(s, w.w3.data(), j) * i2h;
    });
}

/// One outer step's linear system on phi at step length rho: A, its
/// right-hand side b and its coarse space (w: scratch).
void buildStep(const FloatGrid &phi, const BendingParams &P, double rho,
               const std::vector<Vec3> &points, const std::vector<BendingRay> &rays, System &s,
               std::vector<double> &b, Coarse &coarse, Work &w) {
    buildSystem(phi, P, rho, points, rays, s);
    rightHandSide(s, b, w);
    buildCoarse(s, P.coarseSpacing, coarse);
    releaseBuildScratch(s);
}

void writeBack(FloatGrid &phi, const CoordBBox &interior, const std::vector<double> &x) {
    size_t i = 0;
    for (auto leaf = phi.tree().beginLeaf(); leaf; ++leaf)
        for (auto v = leaf->beginValueOn(); v; ++v)
            if (interior.isInside(v.getCoord())) v.setValue(float(x[i++]));
}

} // namespace

RebuildOptions bendingRebuild(const RebuildOptions &base, const CoordBBox &interior, bool atFaces) {
    RebuildOptions o = base;
    o.sweepFromPins = true;
    if (atFaces) {
        o.keepValuesOutside = interior;
        o.keepValuesOutside.expand(-base.halfWidth);
    }
    return o;
}

namespace {

/// The ghost layer's depth beyond the interior (P.rebuild.box's).
int ghostDepth(const BendingParams &P) { return P.interior.min().x() - P.rebuild.box.min().x(); }

/// The band rebuilt from the solve's values at the zero crossings, swept
/// from them (docs/method.md, "Band rebuild from the pins"). Where the band
/// reaches the domain's faces (atFaces), the voxels within the band's
/// half-width of a face keep the solve's values (free faces: a sweep would
/// measure their distance to the surface cut at the face, not to its
/// continuation) and the ghost layer is the linear continuation again.
/// Returns whether the rebuilt band reaches a face.
bool rebuildBand(FloatGrid &phi, const BendingParams &P, bool atFaces) {
    rebuildBandInPlace(phi, bendingRebuild(P.rebuild, P.interior, atFaces));
    const bool reached = applyLinearFaces(phi, P.interior, ghostDepth(P));
#ifdef __GLIBC__
    malloc_trim(0);
#endif
    return reached;
}

} // namespace

bool SettledRule::add(double rho, double energy, double motionMean) {
    if (rho < kLongStep) {
        atLong_.clear();
        return false;
    }
    atLong_.emplace_back(energy, motionMean);
    if (atLong_.size() < 2 * kWindow) return false;
    double eA = 0, eB = 0, mA = 0;
    const size_t n = atLong_.size();
    for (size_t k = n - 2 * kWindow; k < n - kWindow; ++k) eB += atLong_[k].first;
    for (size_t k = n - kWindow; k < n; ++k) {
        eA += atLong_[k].first;
        mA += atLong_[k].second;
    }
    return eA >= (1 - 1e-3) * eB && mA < double(kWindow) * 10 * tol_;
}

BendingStats bendingFlow(FloatGrid &phi, const BendingParams &P, const std::vector<Vec3> &points,
                         const std::vector<BendingRay> &rays,
                         const std::function<bool(const BendingProgress &)> &report) {
    BendingStats st;
    // Free faces (docs/method.md): the ghost layer continues the band linearly.
    bool atFaces = applyLinearFaces(phi, P.interior, ghostDepth(P)), reachedFaces = atFaces;
    const double rhoMin = 1, rhoMax = P.rhoMax;
    double rho = 4;
    double rhoGradual = rhoMax; // where a rejected jump to rhoMax goes back to
    Coarse coarse;
    SettledRule settled(P.tolVoxels);
    double prevMean = -1, prevMax = -1; // the last step's mean and largest motion
    int calm = 0;
    System s;
    std::vector<double> b, x;
    Work w;
    for (int it = 0; it < P.maxIterations; ++it) {
        buildStep(phi, P, rho, points, rays, s, b, coarse, w);
        const size_t n = s.n;
        if (n == 0) {
            st.fault = "the surface vanished (the band is empty)";
            st.faultKind = BendingFault::Vanished;
            break;
        }
        x = s.phi0;
        // Inexact steps while the zero set moves (docs/method.md, "Solve").
        // The first step, with no motion measured yet, is solved to cgTol.
        const double loosen = P.cgTolMotion > 0 && prevMax >= 0
                                  ? std::min(100.0, std::max(1.0, prevMax / P.cgTolMotion))
                                  : 1.0;
        const int cg = solveCG(s, &coarse, b, x, P.cgMaxIterations, P.cgTol * loosen, w);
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
        // taken: phi stays phi^k and the next step is shorter (after a jump
        // to the longest step, the step the gradual rule would have taken).
        if (mMax > 0.5 * P.rebuild.halfWidth && rho > rhoMin) {
            rho = std::max(rhoMin, std::min(rho / 4, rhoGradual));
            calm = 0;
            continue;
        }
        BendingProgress pr;
        pr.iteration = it;
        pr.motionMax = mMax;
        pr.rho = rho;
        pr.cgIterations = cg;
        pr.raysHit = s.raysHit;
        firstPass(s, x, w);
        pr.eBend = s.cB * reduce(n, [&](size_t i) { return hessSquared(&w.t[6 * i]); });
        if (s.cV > 0) {
            variationPass(s, w);
            pr.eBend += variationEnergy(s, w);
        }
        for (size_t k = 0; k < s.rows.size(); ++k) {
            const double e = s.rows[k].w * std::pow(s.rows[k].dot(x) - s.rows[k].b, 2);
            (k < s.nPointRows ? pr.ePoint : pr.eNormal) += e;
        }
        std::vector<std::pair<Coord, float>> near;
        {
            for (auto v = phi.tree().cbeginValueOn(); v; ++v)
                if (std::fabs(*v) < P.h && P.interior.isInside(v.getCoord()))
                    near.emplace_back(v.getCoord(), *v);
        }
        writeBack(phi, P.interior, x);
        atFaces = rebuildBand(phi, P, atFaces);
        reachedFaces = reachedFaces || atFaces;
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
        prevMax = pr.motionMax;
        st.iterations = it + 1;
        st.last = pr;
        if (report && !report(pr)) {
            st.cancelled = true;
            break;
        }
        // Tested only at full step length, on two estimates in a row. There
        // a step is (nearly) the whole linearised step to the rest state, so
        // its own mean motion is also a measure of what is left; half the
        // tolerance on it stops the flicker the band rebuild keeps up
        // (0.002-0.008 voxel measured: docs/method.md).
        calm = rho >= rhoMax && (pr.left < P.tolVoxels || pr.motionMean < 0.5 * P.tolVoxels)
                   ? calm + 1
                   : 0;
        if (calm >= 2) {
            st.converged = true;
            break;
        }
        if (settled.add(rho, pr.eBend + pr.ePoint + pr.eNormal, pr.motionMean)) {
            st.settled = true;
            break;
        }
        // Step length: longer while the zero set moves little, shorter when
        // the motion nears the band's half-width; under a tenth of a voxel
        // it jumps to the longest, where near rest a step is the whole
        // linearised way (docs/method.md, "Outer loop": the thresholds as
        // measured, 3-4 fewer steps a level than growing 64x a step).
        rhoGradual = rhoMax;
        if (pr.motionMax < 0.1) {
            rhoGradual = std::min(rhoMax, rho * 64);
            rho = rhoMax;
        } else if (pr.motionMax < 0.25)
            rho = std::min(rhoMax, rho * 8);
        else if (pr.motionMax < 1.0)
            rho = std::min(rhoMax, rho * 2);
        else if (pr.motionMax > 1.5)
            rho = std::max(rhoMin, rho / 2);
    }
    if (reachedFaces) applyNeumann(phi, P.interior);
    return st;
}

struct BendingCG::Impl {
    System s;
    Coarse coarse;
    std::vector<double> b, x;
    Work w;
    std::unique_ptr<CG> cg;
};

BendingCG::BendingCG(const FloatGrid &phi, const BendingParams &P, double rho,
                     const std::vector<Vec3> &points, const std::vector<BendingRay> &rays)
    : impl_(new Impl) {
    buildStep(phi, P, rho, points, rays, impl_->s, impl_->b, impl_->coarse, impl_->w);
    impl_->cg.reset(new CG(impl_->s, &impl_->coarse, impl_->w));
    restart();
}

BendingCG::~BendingCG() = default;

size_t BendingCG::unknowns() const { return impl_->s.n; }

void BendingCG::restart() {
    impl_->x = impl_->s.phi0;
    impl_->cg->start(impl_->b, impl_->x);
}

bool BendingCG::iterate() { return impl_->cg->step(impl_->x); }

} // namespace nb
} // namespace vsi
