// Band rebuild: grow, fast-sweep, keep the zero set, trim.
//
// The Eikonal solve is Zhao's fast sweeping (Zhao 2005: Godunov's upwind
// update, 2^3 alternating sweeps) with exactly the numbers of
// openvdb::tools::sdfToSdf(grid, 0, 1), computed leaf by leaf on the leaf
// buffers; why the order may change and the result not, and the one
// deliberate difference (units above 1000): docs/method.md, Band rebuild.
#include "narrowband.hpp"

#include <openvdb/tools/Prune.h>
#include <openvdb/tree/LeafManager.h>
#include <openvdb/tree/NodeManager.h>

#include <tbb/parallel_for.h>
#include <tbb/parallel_for_each.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

namespace vsi {
namespace nb {

using TreeT = FloatGrid::TreeType;
using LeafT = TreeT::LeafNodeType;
using MaskT = LeafT::NodeMaskType;

namespace {

constexpr float kFar = std::numeric_limits<float>::max(); // "not reached yet" (sdfToSdf's marker)

inline int localOffset(int x, int y, int z) { return (x << 6) | (y << 3) | z; }

// A leaf's values and its one-voxel halo (all 26 neighbours): v[x+1][y+1][z+1]
// for local x, y, z in [-1, 8], read from `acc` (leaf buffers, or the tile
// value where there is no leaf).
struct Block {
    float v[10][10][10];
};

template <typename AccT> void loadBlock(AccT &acc, const Coord &o, Block &B) {
    for (int dx = -1; dx <= 1; ++dx)
        for (int dy = -1; dy <= 1; ++dy)
            for (int dz = -1; dz <= 1; ++dz) {
                const Coord q = o.offsetBy(8 * dx, 8 * dy, 8 * dz);
                // The part of neighbour block (dx,dy,dz) inside the halo.
                const int x0 = dx < 0 ? 7 : 0, x1 = dx > 0 ? 0 : 7;
                const int y0 = dy < 0 ? 7 : 0, y1 = dy > 0 ? 0 : 7;
                const int z0 = dz < 0 ? 7 : 0, z1 = dz > 0 ? 0 : 7;
                const LeafT *leaf = acc.probeConstLeaf(q);
                if (leaf) {
                    const float *d = leaf->buffer().data();
                    for (int x = x0; x <= x1; ++x)
                        for (int y = y0; y <= y1; ++y)
                            for (int z = z0; z <= z1; ++z)
                                B.v[x + 1 + 8 * dx][y + 1 + 8 * dy][z + 1 + 8 * dz] =
                                    d[localOffset(x, y, z)];
                } else {
                    const float t = acc.getValue(q);
                    for (int x = x0; x <= x1; ++x)
                        for (int y = y0; y <= y1; ++y)
                            for (int z = z0; z <= z1; ++z)
                                B.v[x + 1 + 8 * dx][y + 1 + 8 * dy][z + 1 + 8 * dz] = t;
                }
            }
}

// The pinned value of voxel (x,y,z) of block B (local coordinates), or false
// when it is not next to the zero set. A voxel with one of its 26 neighbours
// across the zero set is a corner of a cell that the zero set crosses; all
// such corners keep v/|grad v| (central differences), the identity on a
// signed distance function up to O(h^2 kappa^2), so that trilinear phi keeps
// its zero set where it was however often the band is rebuilt. sdfToSdf's
// own estimate (per-axis crossings) shrinks a sphere of radius 30 voxels by
// 0.09 voxel in 100 rebuilds; this moves it by 0.016 (tests/test_engine.cpp).
// A kink (|grad| far from 1) keeps its value.
inline bool pinnedValue(const Block &B, int x, int y, int z, double h, float &out) {
    const float v = B.v[x + 1][y + 1][z + 1];
    bool cross = false;
    for (int i = 0; i <= 2 && !cross; ++i)
        for (int j = 0; j <= 2 && !cross; ++j)
            for (int k = 0; k <= 2; ++k)
                if ((B.v[x + i][y + j][z + k] < 0) != (v < 0)) {
                    cross = true;
                    break;
                }
    if (!cross) return false;
    const double gx = B.v[x + 2][y + 1][z + 1] - B.v[x][y + 1][z + 1];
    const double gy = B.v[x + 1][y + 2][z + 1] - B.v[x + 1][y][z + 1];
    const double gz = B.v[x + 1][y + 1][z + 2] - B.v[x + 1][y + 1][z];
    const double gl = std::sqrt(gx * gx + gy * gy + gz * gz) / (2 * h);
    out = (gl > 0.2 && gl < 5) ? float(v / gl) : v;
    return true;
}

// sdfToSdf's initial value of an active voxel (FastSweeping::InitSdf): the
// distance to the zero set estimated from the per-axis crossings for a voxel
// with a face neighbour across it ("boundary", not swept), else +-kFar.
inline float initialValue(const Block &B, int x, int y, int z, float h, bool &boundary) {
    const float value = B.v[x + 1][y + 1][z + 1];
    const float n[6] = {B.v[x][y + 1][z + 1], B.v[x + 2][y + 1][z + 1],
                        B.v[x + 1][y][z + 1], B.v[x + 1][y + 2][z + 1],
                        B.v[x + 1][y + 1][z], B.v[x + 1][y + 1][z + 2]};
    const bool less = value < 0;
    const bool above = value > 0;
    bool m[6];
    boundary = false;
    for (int i = 0; i < 6; ++i) {
        m[i] = less != (n[i] < 0);
        boundary = boundary || m[i];
    }
    if (!boundary) return above ? kFar : -kFar;
    const float tol = 1e-8f; // math::isApproxZero for float
    if (!(value > tol) && !(value < -tol)) return 0.0f;
    float sum = 0;
    for (int a = 0; a < 3; ++a) {
        float d = kFar;
        if (m[2 * a]) d = std::fabs(value / (value - n[2 * a]));
        if (m[2 * a + 1]) {
            const float d2 = std::fabs(value / (value - n[2 * a + 1]));
            if (d2 < d) d = d2;
        }
        if (d < kFar) sum += 1 / (d * d);
    }
    return above ? h / std::sqrt(sum) : -h / std::sqrt(sum);
}

// Godunov's update of |grad u| = 1 at a voxel from its face neighbours: the
// numbers of FastSweeping::SweepingKernel (float arithmetic in the same
// order, the same case analysis). True when it lowered |value|.
inline bool godunov(float &value, float a0, float a1, float b0, float b1, float c0, float c1,
                    float h, float sqrt2h) {
    float d1 = std::min(std::fabs(a0), std::fabs(a1));
    float d2 = std::min(std::fabs(b0), std::fabs(b1));
    float d3 = std::min(std::fabs(c0), std::fabs(c1));
    // Nothing reached yet around: the update below would give kFar + h =
    // kFar, which never lowers a value.
    if (d1 == kFar && d2 == kFar && d3 == kFar) return false;
    const float absV = std::fabs(value);
    if (d2 < d1) std::swap(d1, d2);
    if (d3 < d2) std::swap(d2, d3);
    if (d2 < d1) std::swap(d1, d2);
    float update;
    if (d1 + h <= d2) {
        update = d1 + h; // one neighbour: (x - d1)^2 = h^2
    } else {
        bool two = false;
        if (d2 <= sqrt2h + d1) { // two: (x - d1)^2 + (x - d2)^2 = h^2
            const float D = 2.0f * h * h - (d1 - d2) * (d1 - d2);
            update = 0.5f * (d1 + d2 + std::sqrt(D));
            two = update > d2 && update <= d3;
        }
        if (!two) { // three: 3x^2 - 2(d1 + d2 + d3)x + d1^2 + d2^2 + d3^2 - h^2 = 0
            const float d123 = d1 + d2 + d3;
            const float D = d123 * d123 - 3.0f * (d1 * d1 + d2 * d2 + d3 * d3 - h * h);
            if (!(D >= 0.0f)) return false;
            update = float(1.0 / 3.0) * (d123 + std::sqrt(D));
        }
    }
    if (!(update < absV)) return false;
    value = (value >= 0.0f ? 1.0f : -1.0f) * update;
    return true;
}

// One directional sweep over one leaf, in place on its buffer d (upwind
// neighbours already swept, the others not), voxels in lexicographic order
// along (SX, SY, SZ); nb: the six face neighbours' buffers (-x, +x, -y, +y,
// -z, +z; farLeaf() where there is none). Only "dirty" voxels are
// evaluated: those with a face neighbour that changed since their last
// evaluation (all, at the start). A skipped evaluation would recompute the
// candidate it computed before from the same neighbours, which did not lower
// the value then and cannot now, so skipping it changes nothing. A change
// marks the six neighbours dirty: in the leaf in D (words as in MaskT),
// across a face in F[face][word] (the neighbour leaf's layout), which the
// caller ORs into the neighbour.
template <int SX, int SY, int SZ>
bool sweepLeaf(float *d, const float *const *nb, const uint64_t *S, uint64_t *D,
               uint64_t (&F)[6][8], float h, float sqrt2h) {
    bool changed = false;
    for (int ix = 0; ix < 8; ++ix) {
        const int x = SX > 0 ? ix : 7 - ix;
        const float *xm = x > 0 ? d + (x - 1) * 64 : nb[0] + 7 * 64;
        const float *xp = x < 7 ? d + (x + 1) * 64 : nb[1];
        float *slab = d + x * 64;
        for (int iy = 0; iy < 8; ++iy) {
            const int y = SY > 0 ? iy : 7 - iy;
            if (((S[x] & D[x]) >> (8 * y) & 0xFF) == 0) continue;
            const float *ym = y > 0 ? slab + (y - 1) * 8 : nb[2] + x * 64 + 7 * 8;
            const float *yp = y < 7 ? slab + (y + 1) * 8 : nb[3] + x * 64;
            float *row = slab + y * 8;
            const float zlo = nb[4][x * 64 + y * 8 + 7], zhi = nb[5][x * 64 + y * 8];
            for (int iz = 0; iz < 8; ++iz) {
                const int z = SZ > 0 ? iz : 7 - iz;
                const int b = 8 * y + z;
                const uint64_t bit = uint64_t(1) << b;
                if (!(S[x] & D[x] & bit)) continue;
                D[x] &= ~bit;
                if (!godunov(row[z], xm[b], xp[b], ym[z], yp[z], z > 0 ? row[z - 1] : zlo,
                             z < 7 ? row[z + 1] : zhi, h, sqrt2h))
                    continue;
                changed = true;
                // clang-format off
                if (x > 0) D[x - 1] |= bit; else F[0][7] |= bit;
                if (x < 7) D[x + 1] |= bit; else F[1][0] |= bit;
                if (y > 0) D[x] |= bit >> 8; else F[2][x] |= uint64_t(1) << (56 + z);
                if (y < 7) D[x] |= bit << 8; else F[3][x] |= uint64_t(1) << z;
                if (z > 0) D[x] |= bit >> 1; else F[4][x] |= uint64_t(1) << (8 * y + 7);
                if (z < 7) D[x] |= bit << 1; else F[5][x] |= uint64_t(1) << (8 * y);
                // clang-format on
            }
        }
    }
    return changed;
}

using SweepFn = bool (*)(float *, const float *const *, const uint64_t *, uint64_t *,
                         uint64_t (&)[6][8], float, float);
SweepFn sweepFn(int sx, int sy, int sz) {
    static const SweepFn fns[8] = {
        sweepLeaf<-1, -1, -1>, sweepLeaf<-1, -1, 1>, sweepLeaf<-1, 1, -1>, sweepLeaf<-1, 1, 1>,
        sweepLeaf<1, -1, -1>,  sweepLeaf<1, -1, 1>,  sweepLeaf<1, 1, -1>,  sweepLeaf<1, 1, 1>};
    return fns[(sx > 0) * 4 + (sy > 0) * 2 + (sz > 0)];
}

// A leaf's worth of "not reached": the face halo where there is no leaf.
const float *farLeaf() {
    static const std::vector<float> far(LeafT::SIZE, kFar);
    return far.data();
}

// ---- Dilation of the active set by its 18 face and edge neighbours ----------
// (tools::dilateActiveValues(NN_FACE_EDGE)'s result, on the leaves' 64-bit
// mask words directly instead of a mask tree. Word x of a leaf mask holds
// bit y*8+z.)
constexpr uint64_t kZ0 = 0x0101010101010101ull, kZ7 = 0x8080808080808080ull;
constexpr uint64_t kY0 = 0x00000000000000FFull, kY7 = 0xFF00000000000000ull;
// bit (y,z) of the result = A(y, z-1) (below: the block at z-1), A(y, z+1),
// A(y-1, z), A(y+1, z).
inline uint64_t zUp(uint64_t a, uint64_t below) { return ((a << 1) & ~kZ0) | ((below >> 7) & kZ0); }
inline uint64_t zDown(uint64_t a, uint64_t above) {
    return ((a >> 1) & ~kZ7) | ((above << 7) & kZ7);
}
inline uint64_t yUp(uint64_t a, uint64_t below) { return (a << 8) | (below >> 56); }
inline uint64_t yDown(uint64_t a, uint64_t above) { return (a >> 8) | (above << 56); }

void dilateFaceEdge(TreeT &tree) {
    openvdb::tree::LeafManager<TreeT> lm(tree);
    const size_t n = lm.leafCount();
    // Candidate leaves: the existing ones and the neighbours their border
    // voxels reach (the 18 face and edge directions).
    std::vector<Coord> cand;
    cand.reserve(4 * n);
    for (size_t i = 0; i < n; ++i) {
        const LeafT &leaf = lm.leaf(i);
        const MaskT &m = leaf.getValueMask();
        const Coord o = leaf.origin();
        cand.push_back(o);
        uint64_t all = 0;
        for (int x = 0; x < 8; ++x) all |= m.getWord<uint64_t>(x);
        if (all == 0) continue;
        for (int dx = -1; dx <= 1; ++dx)
            for (int dy = -1; dy <= 1; ++dy)
                for (int dz = -1; dz <= 1; ++dz) {
                    const int nz = (dx != 0) + (dy != 0) + (dz != 0);
                    if (nz == 0 || nz == 3) continue;
                    const uint64_t w = dx < 0   ? m.getWord<uint64_t>(0)
                                       : dx > 0 ? m.getWord<uint64_t>(7)
                                                : all;
                    const uint64_t ym = dy < 0 ? kY0 : dy > 0 ? kY7 : ~0ull;
                    const uint64_t zm = dz < 0 ? kZ0 : dz > 0 ? kZ7 : ~0ull;
                    if (w & ym & zm) cand.push_back(o.offsetBy(8 * dx, 8 * dy, 8 * dz));
                }
    }
    std::sort(cand.begin(), cand.end());
    cand.erase(std::unique(cand.begin(), cand.end()), cand.end());
    std::vector<MaskT> out(cand.size());
    tbb::parallel_for(
        tbb::blocked_range<size_t>(0, cand.size(), 16), [&](const tbb::blocked_range<size_t> &r) {
            auto acc = openvdb::tree::ValueAccessor<const TreeT>(tree);
            for (size_t c = r.begin(); c != r.end(); ++c) {
                const MaskT *M[3][3][3];
                for (int bx = 0; bx < 3; ++bx)
                    for (int by = 0; by < 3; ++by)
                        for (int bz = 0; bz < 3; ++bz) {
                            const LeafT *l = acc.probeConstLeaf(
                                cand[c].offsetBy(8 * (bx - 1), 8 * (by - 1), 8 * (bz - 1)));
                            M[bx][by][bz] = l ? &l->getValueMask() : nullptr;
                        }
                // word(bx, by, bz, row): row `row` of block (bx, by, bz) in -1..1.
                auto word = [&](int bx, int by, int bz, int row) -> uint64_t {
                    const MaskT *m = M[bx + 1][by + 1][bz + 1];
                    return m ? m->getWord<uint64_t>(row) : 0;
                };
                // The 5-point cross in (y,z) of source row x' (-1..8), and the
                // 3x3 box of row x (0..7): the 18-neighbourhood is
                // box(x) | cross(x-1) | cross(x+1).
                auto cross = [&](int xp) {
                    const int bx = xp < 0 ? -1 : xp > 7 ? 1 : 0, row = (xp + 8) & 7;
                    const uint64_t a = word(bx, 0, 0, row);
                    return a | zUp(a, word(bx, 0, -1, row)) | zDown(a, word(bx, 0, 1, row)) |
                           yUp(a, word(bx, -1, 0, row)) | yDown(a, word(bx, 1, 0, row));
                };
                auto dz = [&](int by, int x) {
                    const uint64_t a = word(0, by, 0, x);
                    return a | zUp(a, word(0, by, -1, x)) | zDown(a, word(0, by, 1, x));
                };
                MaskT &R = out[c];
                for (int x = 0; x < 8; ++x) {
                    const uint64_t d0 = dz(0, x);
                    R.getWord<uint64_t>(x) =
                        d0 | yUp(d0, dz(-1, x)) | yDown(d0, dz(1, x)) | cross(x - 1) | cross(x + 1);
                }
            }
        });
    // New leaves take the tile value they replace (values are untouched).
    auto acc = openvdb::tree::ValueAccessor<TreeT>(tree);
    for (size_t c = 0; c < cand.size(); ++c) {
        LeafT *leaf = acc.probeLeaf(cand[c]);
        if (!leaf) {
            if (out[c].isOff()) continue;
            leaf = acc.touchLeaf(cand[c]);
        }
        leaf->setValueMask(out[c]);
    }
}

// Inactive tiles to +-bg by sign (sdfToSdf's rule: above zero is outside).
struct TileOp {
    float bg;
    void operator()(TreeT::RootNodeType &root) const {
        for (auto it = root.beginValueOff(); it; ++it) it.setValue(*it > 0 ? bg : -bg);
        root.setBackground(bg, false);
    }
    // Internal nodes: the tiles (child mask off; the value mask is also off
    // where a child is, so beginValueOff() would visit children too).
    template <typename NodeT> void operator()(NodeT &node) const {
        for (typename NodeT::ValueOffIter it(node.getChildMask().beginOff(), &node); it; ++it)
            it.setValue(*it > 0 ? bg : -bg);
    }
    void operator()(LeafT &) const {}
};

// Per leaf (sorted by origin): the mask of pinned voxels and their values
// in offset order.
struct Pins {
    MaskT mask;
    std::vector<float> v;
};
using LeafPins = std::vector<std::pair<Coord, Pins>>;

// Phase 1. The pins, from phi as given (its active voxels inside the box):
// the zero crossings' voxels keep their values through the rebuild.
LeafPins collectPins(TreeT &tree, const CoordBBox &box, const CoordBBox &keepOutside, double h) {
    LeafPins pins;
    openvdb::tree::LeafManager<TreeT> lm0(tree);
    pins.resize(lm0.leafCount());
    lm0.foreach ([&](const LeafT &leaf, size_t n) {
        const Coord o = leaf.origin();
        pins[n].first = o;
        if (leaf.isEmpty()) return;
        auto acc = openvdb::tree::ValueAccessor<const TreeT>(tree);
        Block B;
        loadBlock(acc, o, B);
        const bool inBox = box.isInside(leaf.getNodeBoundingBox());
        const bool keepAll =
            !keepOutside.empty() && !keepOutside.isInside(leaf.getNodeBoundingBox());
        Pins &P = pins[n].second;
        for (auto it = leaf.cbeginValueOn(); it; ++it) {
            const openvdb::Index off = it.pos();
            const int x = int(off >> 6), y = int((off >> 3) & 7), z = int(off & 7);
            float pin;
            const Coord c = o.offsetBy(x, y, z);
            if (keepAll && box.isInside(c) && !keepOutside.isInside(c)) {
                P.mask.setOn(off);
                P.v.push_back(*it);
            } else if ((inBox || box.isInside(c)) && pinnedValue(B, x, y, z, h, pin)) {
                P.mask.setOn(off);
                P.v.push_back(pin);
            }
        }
    });
    std::sort(pins.begin(), pins.end(),
              [](const std::pair<Coord, Pins> &a, const std::pair<Coord, Pins> &b) {
                  return a.first < b.first;
              });
    return pins;
}

// Phase 2. Grow the band: a front that moved up to a voxel or two, or a
// larger requested half-width, must find active voxels to land on. Values
// are untouched (new leaves take the tile value they replace), only the
// active set grows: dilation, then the keep balls.
void growBand(FloatGrid &phi, const RebuildOptions &opt) {
    auto &tree = phi.tree();
    const CoordBBox box = opt.box;
    const int grow = 1 + opt.extraDilation;
    for (int i = 0; i < grow; ++i) dilateFaceEdge(tree);
    {
        auto acc = phi.getAccessor();
        for (const auto &kb : opt.keep) {
            const int r = int(std::ceil(kb.second));
            const Coord c(int(std::lround(kb.first.x())), int(std::lround(kb.first.y())),
                          int(std::lround(kb.first.z())));
            for (int i = -r; i <= r; ++i)
                for (int j = -r; j <= r; ++j)
                    for (int k = -r; k <= r; ++k) {
                        const Coord p = c.offsetBy(i, j, k);
                        if (!box.isInside(p)) continue;
                        if ((Vec3(p.x(), p.y(), p.z()) - kb.first).length() <= kb.second)
                            acc.setActiveState(p, true);
                    }
        }
    }
}

// Keeps the active set inside the box.
void clipToBox(openvdb::tree::LeafManager<TreeT> &lm, const CoordBBox &box) {
    lm.foreach ([box](LeafT &leaf, size_t) {
        if (box.isInside(leaf.getNodeBoundingBox())) return;
        for (auto it = leaf.beginValueOn(); it; ++it)
            if (!box.isInside(it.getCoord())) it.setValueOff();
    });
}

/// The pins of the leaf at o (nullptr: none).
const Pins *findPins(const LeafPins &pins, const Coord &o) {
    auto pit = std::lower_bound(
        pins.begin(), pins.end(), o,
        [](const std::pair<Coord, Pins> &a, const Coord &c) { return a.first < c; });
    return pit != pins.end() && pit->first == o ? &pit->second : nullptr;
}

// Phase 3. Initial values (sdfToSdf's InitSdf): the voxels with a face
// neighbour across the zero set get their per-axis distance estimate and
// are not swept (swept: the others); the other active voxels and all
// inactive ones start at +-kFar by sign. Computed first for all leaves
// (reading neighbours), then written (each leaf its own). Whether there is
// anything to sweep (FastSweeping::isValid). fromPins: the pinned voxels
// are the sources instead, with their pinned values (sweepFromPins).
bool initialValues(openvdb::tree::LeafManager<TreeT> &lm, const TreeT &tree, float hf,
                   std::vector<MaskT> &swept, const LeafPins *fromPins) {
    const size_t nLeaves = lm.leafCount();
    std::vector<std::vector<float>> initial(nLeaves);
    std::vector<size_t> nSwept(nLeaves, 0), nBoundary(nLeaves, 0);
    lm.foreach ([&](const LeafT &leaf, size_t n) {
        std::vector<float> &iv = initial[n];
        if (fromPins) {
            const Pins *P = findPins(*fromPins, leaf.origin());
            size_t k = 0;
            for (openvdb::Index off = 0; off < LeafT::SIZE; ++off) {
                const bool pinned = P && P->mask.isOn(off);
                if (pinned) {
                    const float v = P->v[k++];
                    if (leaf.isValueOn(off)) iv.push_back(v);
                } else if (leaf.isValueOn(off)) {
                    swept[n].setOn(off);
                }
            }
        } else {
            auto acc = openvdb::tree::ValueAccessor<const TreeT>(tree);
            Block B;
            loadBlock(acc, leaf.origin(), B);
            for (auto it = leaf.cbeginValueOn(); it; ++it) {
                const openvdb::Index off = it.pos();
                bool boundary;
                const float v =
                    initialValue(B, int(off >> 6), int((off >> 3) & 7), int(off & 7), hf, boundary);
                if (boundary)
                    iv.push_back(v);
                else
                    swept[n].setOn(off);
            }
        }
        nBoundary[n] = iv.size();
        nSwept[n] = swept[n].countOn();
    });
    lm.foreach ([&](LeafT &leaf, size_t n) {
        float *d = leaf.buffer().data();
        const MaskT &act = leaf.getValueMask();
        size_t k = 0;
        for (openvdb::Index off = 0; off < LeafT::SIZE; ++off) {
            if (act.isOn(off) && !swept[n].isOn(off))
                d[off] = initial[n][k++];
            else
                d[off] = d[off] > 0 ? kFar : -kFar;
        }
        std::vector<float>().swap(initial[n]);
    });
    size_t totalSwept = 0, totalBoundary = 0;
    for (size_t n = 0; n < nLeaves; ++n) {
        totalSwept += nSwept[n];
        totalBoundary += nBoundary[n];
    }
    return totalSwept > 0 && totalBoundary > 0; // FastSweeping::isValid
}

// Phase 4. The 2^3 sweeps, in sdfToSdf's order: directions (+,+,+),
// (-,-,-), (+,+,-), (-,-,+), (+,-,+), (-,+,-), (+,-,-), (-,+,+) (its
// diagonals i+j+k, i+j-k, i-j+k, i-j-k, each forwards then backwards). A
// leaf is swept once its upwind face neighbours are (a dependency count, no
// barrier between wavefronts). mn, mx: the extreme values reached.
void sweepAll(openvdb::tree::LeafManager<TreeT> &lm, const std::vector<MaskT> &swept, float hf,
              float sqrt2h, float &mn, float &mx) {
    const size_t nLeaves = lm.leafCount();
    // Face neighbours (leaf index, -1 = none) and the dirty masks.
    std::vector<std::pair<Coord, size_t>> byOrigin(nLeaves);
    for (size_t n = 0; n < nLeaves; ++n) byOrigin[n] = {lm.leaf(n).origin(), n};
    std::sort(byOrigin.begin(), byOrigin.end());
    std::vector<std::array<int64_t, 6>> nbrIdx(nLeaves);
    std::vector<std::array<uint64_t, 8>> dirty(nLeaves);
    tbb::parallel_for(
        tbb::blocked_range<size_t>(0, nLeaves, 64), [&](const tbb::blocked_range<size_t> &r) {
            static const Coord kFace[6] = {Coord(-8, 0, 0), Coord(8, 0, 0),  Coord(0, -8, 0),
                                           Coord(0, 8, 0),  Coord(0, 0, -8), Coord(0, 0, 8)};
            for (size_t n = r.begin(); n != r.end(); ++n) {
                for (int f = 0; f < 6; ++f) {
                    const Coord q = lm.leaf(n).origin() + kFace[f];
                    auto it = std::lower_bound(byOrigin.begin(), byOrigin.end(),
                                               std::make_pair(q, size_t(0)));
                    nbrIdx[n][f] =
                        it != byOrigin.end() && it->first == q ? int64_t(it->second) : -1;
                }
                for (int x = 0; x < 8; ++x) dirty[n][x] = swept[n].getWord<uint64_t>(x);
            }
        });
    std::vector<int> pending(nLeaves);
    std::vector<size_t> roots;
    roots.reserve(nLeaves);
    static const int kDir[8][3] = {{1, 1, 1},  {-1, -1, -1}, {1, 1, -1},  {-1, -1, 1},
                                   {1, -1, 1}, {-1, 1, -1},  {1, -1, -1}, {-1, 1, 1}};
    for (const auto &dir : kDir) {
        // Face k = 2*axis + (0: -, 1: +); upwind along s is face - for s > 0.
        int up[3], down[3];
        for (int a = 0; a < 3; ++a) {
            up[a] = 2 * a + (dir[a] > 0 ? 0 : 1);
            down[a] = 2 * a + (dir[a] > 0 ? 1 : 0);
        }
        roots.clear();
        for (size_t n = 0; n < nLeaves; ++n) {
            int c = 0;
            for (int a = 0; a < 3; ++a) c += nbrIdx[n][up[a]] >= 0;
            pending[n] = c;
            if (c == 0) roots.push_back(n);
        }
        const SweepFn fn = sweepFn(dir[0], dir[1], dir[2]);
        tbb::parallel_for_each(
            roots.begin(), roots.end(), [&](size_t n, tbb::feeder<size_t> &feeder) {
                uint64_t D[8], S[8], any = 0;
                for (int x = 0; x < 8; ++x) {
                    S[x] = swept[n].getWord<uint64_t>(x);
                    D[x] = dirty[n][x];
                    any |= S[x] & D[x];
                }
                if (any) {
                    // Face neighbours' current values: upwind ones swept,
                    // downwind ones not yet; no leaf = nothing reached there.
                    const float *nb[6];
                    for (int k = 0; k < 6; ++k)
                        nb[k] = nbrIdx[n][k] >= 0 ? lm.leaf(size_t(nbrIdx[n][k])).buffer().data()
                                                  : farLeaf();
                    uint64_t F[6][8] = {};
                    const bool changed = fn(lm.leaf(n).buffer().data(), nb, S, D, F, hf, sqrt2h);
                    for (int x = 0; x < 8; ++x) dirty[n][x] = D[x];
                    // Marks for the neighbours: leaves running concurrently
                    // may mark the same one, so OR atomically (OR commutes:
                    // the result does not depend on the order).
                    if (changed)
                        for (int k = 0; k < 6; ++k) {
                            const int64_t m = nbrIdx[n][k];
                            if (m < 0) continue;
                            for (int x = 0; x < 8; ++x)
                                if (F[k][x])
                                    __atomic_fetch_or(&dirty[size_t(m)][x], F[k][x],
                                                      __ATOMIC_RELAXED);
                        }
                }
                for (int a = 0; a < 3; ++a) {
                    const int64_t m = nbrIdx[n][down[a]];
                    if (m >= 0 && __atomic_sub_fetch(&pending[size_t(m)], 1, __ATOMIC_ACQ_REL) == 0)
                        feeder.add(size_t(m));
                }
            });
    }
    // Voxels the sweep did not reach take the extreme reached values
    // (sdfToSdf's finalisation); min/max do not depend on the order.
    std::vector<float> lmn(nLeaves, kFar), lmx(nLeaves, -kFar);
    lm.foreach ([&](const LeafT &leaf, size_t n) {
        float a = kFar, b = -kFar;
        for (auto it = leaf.cbeginValueOn(); it; ++it) {
            const float v = *it;
            if (v < a && v != -kFar) a = v;
            if (v > b && v != kFar) b = v;
        }
        lmn[n] = a;
        lmx[n] = b;
    });
    for (size_t n = 0; n < nLeaves; ++n) {
        mn = std::min(mn, lmn[n]);
        mx = std::max(mx, lmx[n]);
    }
}

// Phase 5. Pin the zero crossings, trim beyond the half-width except the
// keep balls, and set every inactive value to +-bg by sign; values the
// sweep could not reach (disconnected bits) are treated as far (valid:
// there was a sweep, mn and mx its extremes).
void pinAndTrim(openvdb::tree::LeafManager<TreeT> &lm, const LeafPins &pins,
                const RebuildOptions &opt, float bg, bool valid, float mn, float mx) {
    lm.foreach ([&](LeafT &leaf, size_t) {
        const Coord o = leaf.origin();
        const Pins *P = findPins(pins, o);
        size_t k = 0;
        // Keep balls that can reach this leaf.
        std::vector<std::pair<Vec3, double>> keep;
        const CoordBBox lb = leaf.getNodeBoundingBox();
        for (const auto &kb : opt.keep) {
            double d2 = 0;
            for (int a = 0; a < 3; ++a) {
                const double c = kb.first[a];
                const double e = c < lb.min()[a]   ? lb.min()[a] - c
                                 : c > lb.max()[a] ? c - lb.max()[a]
                                                   : 0.0;
                d2 += e * e;
            }
            if (std::sqrt(d2) <= kb.second + 1e-6 * (1.0 + kb.second)) keep.push_back(kb);
        }
        float *d = leaf.buffer().data();
        for (openvdb::Index off = 0; off < LeafT::SIZE; ++off) {
            float v = d[off];
            if (!leaf.isValueOn(off)) {
                d[off] = v < 0 ? -bg : bg;
                continue;
            }
            if (valid) {
                if (v == -kFar)
                    v = mn;
                else if (v == kFar)
                    v = mx;
            }
            if (P && P->mask.isOn(off)) v = P->v[k++];
            if (std::fabs(v) > bg) {
                bool kept = false;
                if (std::fabs(v) < 1e30f) {
                    const Vec3 q(o.x() + int(off >> 6), o.y() + int((off >> 3) & 7),
                                 o.z() + int(off & 7));
                    for (const auto &kb : keep)
                        if ((q - kb.first).length() <= kb.second) {
                            kept = true;
                            break;
                        }
                }
                if (!kept) {
                    leaf.setValueOff(off, v < 0 ? -bg : bg);
                    continue;
                }
            }
            d[off] = v;
        }
    });
}

} // namespace

FloatGrid::Ptr rebuildBand(const FloatGrid &phi, const RebuildOptions &opt) {
    FloatGrid::Ptr g = phi.deepCopy();
    rebuildBandInPlace(*g, opt);
    return g;
}

void rebuildBandInPlace(FloatGrid &phi, const RebuildOptions &opt) {
    const double h = phi.voxelSize()[0];
    const float hf = float(h), sqrt2h = std::sqrt(2.0f) * hf;
    const float bg = float(opt.halfWidth * h);
    auto &tree = phi.tree();
    const LeafPins pins = collectPins(tree, opt.box, opt.keepValuesOutside, h); // from phi as given
    growBand(phi, opt); // the active set only
    openvdb::tree::LeafManager<TreeT> lm(tree);
    clipToBox(lm, opt.box);
    std::vector<MaskT> swept(lm.leafCount());
    const bool valid = initialValues(lm, tree, hf, swept, opt.sweepFromPins ? &pins : nullptr);
    float mn = kFar, mx = -kFar;
    if (valid) sweepAll(lm, swept, hf, sqrt2h, mn, mx); // leaves: distances
    pinAndTrim(lm, pins, opt, bg, valid, mn, mx);
    // Tiles: +-bg by sign (sdfToSdf's rule: above zero is outside).
    openvdb::tree::NodeManager<TreeT> nm(tree);
    nm.foreachTopDown(TileOp{bg});
    // Nodes of one value become tiles. Not tools::pruneLevelSet: it gives an
    // inactive node of both signs the sign of its first value, and a node
    // that holds a corner of the box the surface cuts (inside there, outside
    // beyond the box) is such a node: a wall at the node's faces
    // (docs/method.md, "Signs where the box cuts the surface").
    openvdb::tools::prune(tree);
    phi.setGridClass(openvdb::GRID_LEVEL_SET);
}

void applyNeumann(FloatGrid &phi, const CoordBBox &interior) {
    openvdb::tree::LeafManager<TreeT> lm(phi.tree());
    applyNeumann(phi, interior, lm);
}

void applyNeumann(FloatGrid &phi, const CoordBBox &interior,
                  openvdb::tree::LeafManager<TreeT> &lm) {
    // In place and in parallel: a ghost voxel (outside the interior) is
    // written from the nearest interior voxel, and interior voxels are
    // never written, so no voxel is both read and written.
    lm.foreach ([&](LeafT &leaf, size_t) {
        if (interior.isInside(leaf.getNodeBoundingBox())) return;
        ConstAccessor acc(phi.tree());
        for (auto it = leaf.beginValueOn(); it; ++it) {
            const Coord p = it.getCoord();
            if (interior.isInside(p)) continue;
            it.setValue(acc.getValue(clampToBox(p, interior)));
        }
    });
}

namespace {

/// The active voxels on the interior's boundary, in the tree's order.
std::vector<Coord> rimVoxels(const TreeT &tree, const CoordBBox &interior) {
    std::vector<Coord> rim;
    CoordBBox inner = interior;
    inner.expand(-1);
    for (auto leaf = tree.cbeginLeaf(); leaf; ++leaf) {
        if (inner.isInside(leaf->getNodeBoundingBox())) continue;
        for (auto it = leaf->cbeginValueOn(); it; ++it) {
            const Coord c = it.getCoord();
            if (interior.isInside(c) && !inner.isInside(c)) rim.push_back(c);
        }
    }
    return rim;
}

} // namespace

bool reachesFaces(const FloatGrid &phi, const CoordBBox &interior) {
    return !rimVoxels(phi.tree(), interior).empty();
}

bool applyLinearFaces(FloatGrid &phi, const CoordBBox &interior, int depth) {
    TreeT &tree = phi.tree();
    const float bg = tree.background();
    const Coord lo = interior.min(), hi = interior.max();
    const std::vector<Coord> rim = rimVoxels(tree, interior);
    if (rim.empty()) return false;
    // Every ghost voxel already there off, at the sign of its column inside.
    {
        ConstAccessor src(tree);
        std::vector<std::pair<Coord, float>> off;
        for (auto leaf = tree.cbeginLeaf(); leaf; ++leaf) {
            if (interior.isInside(leaf->getNodeBoundingBox())) continue;
            for (auto it = leaf->cbeginValueAll(); it; ++it) {
                const Coord c = it.getCoord();
                if (interior.isInside(c)) continue;
                off.emplace_back(c, src.getValue(clampToBox(c, interior)) < 0 ? -bg : bg);
            }
        }
        auto acc = phi.getAccessor();
        for (const auto &o : off) acc.setValueOff(o.first, o.second);
    }
    // The continuation of each rim voxel's column (corner and edge ghosts
    // from the rim's corners and edges: each ghost voxel has one nearest
    // voxel inside, so no voxel is written twice).
    std::vector<std::pair<Coord, float>> put;
    {
        ConstAccessor src(tree);
        for (const Coord &q : rim) {
            int out[3], n[3];
            const float v = src.getValue(q);
            float slope[3];
            for (int a = 0; a < 3; ++a) {
                out[a] = q[a] == lo[a] ? -1 : q[a] == hi[a] ? 1 : 0;
                n[a] = out[a] ? depth : 0;
                Coord in = q;
                in[a] -= out[a];
                slope[a] = out[a] ? v - src.getValue(in) : 0.f;
            }
            for (int i = 0; i <= n[0]; ++i)
                for (int j = 0; j <= n[1]; ++j)
                    for (int k = 0; k <= n[2]; ++k) {
                        if (i == 0 && j == 0 && k == 0) continue;
                        const float w =
                            v + float(i) * slope[0] + float(j) * slope[1] + float(k) * slope[2];
                        put.emplace_back(q.offsetBy(i * out[0], j * out[1], k * out[2]), w);
                    }
        }
    }
    auto acc = phi.getAccessor();
    for (const auto &p : put) {
        if (std::fabs(p.second) < bg)
            acc.setValueOn(p.first, p.second);
        else
            acc.setValueOff(p.first, p.second < 0 ? -bg : bg);
    }
    return true;
}

} // namespace nb
} // namespace vsi
