// Narrow-band kernels on an OpenVDB level set: the terms of the flow (14)
// and (15), band rebuild with fast sweeping, ray marching, initial surfaces.
// They know nothing of files or of the C API.
//
// Conventions: phi < 0 inside, world units; index (i,j,k) sits at world
// (i,j,k)*h (OpenVDB's vertex-centred transform, no half-voxel offset).
// kappa is the SUM of the principal curvatures (2/R on a sphere).
#pragma once

#include <algorithm>

#include <openvdb/openvdb.h>
#include <openvdb/tree/LeafManager.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <memory>

#include <functional>
#include <limits>
#include <vector>

namespace vsi {
namespace nb {

/// A resizable array in pages of its own (mmap), not on the heap: the band
/// buffers the flow keeps between rebuilds (the step's second buffer, the
/// rebuild test's snapshot), whose pages go back to the system at once
/// (why: docs/method.md, Memory).
template <typename T> class PageArray {
public:
    PageArray() = default;
    PageArray(const PageArray &) = delete;
    PageArray &operator=(const PageArray &) = delete;
    ~PageArray() { release(); }
    /// n elements, contents unspecified; keeps the pages if they suffice.
    void resize(size_t n);
    void release();
    T *data() { return p_; }
    const T *data() const { return p_; }
    size_t size() const { return n_; }

private:
    T *p_ = nullptr;
    size_t n_ = 0, cap_ = 0;
};

using openvdb::Coord;
using openvdb::CoordBBox;
using openvdb::FloatGrid;
using Vec3 = openvdb::Vec3d;
/// A read accessor the tree does not register: made per leaf (or per call)
/// in parallel loops, where a registered one costs a hash-map insert and
/// erase each time. Valid while the tree's topology does not change.
using ConstAccessor = openvdb::tree::ValueAccessor<const FloatGrid::TreeType, false>;

// ---- Sampling and rays (rays.cpp) -------------------------------------------
/// phi at a world position, trilinear.
double sample(const FloatGrid &phi, const Vec3 &world);
/// grad phi at a world position: trilinear blend of central differences.
Vec3 gradient(const FloatGrid &phi, const Vec3 &world);

struct RayHit {
    bool hit = false;
    double t = 0; // distance from the origin (unit direction)
    Vec3 position{0.0};
    Vec3 normal{0.0}; // unit surface normal grad phi/|grad phi| at the hit
    double phi = 0;   // phi at position (0 at a crossing)
};
/// The angle (radians) between a hit's surface normal and the unit normal
/// N: the residual the report shows and the bending model weighs.
inline double angleTo(const RayHit &hit, const Vec3 &N) {
    return std::acos(std::clamp(hit.normal.dot(N), -1.0, 1.0));
}
/// First zero crossing of phi along o + t r (r unit, t > 0) inside the world
/// box `box` (the domain). Marches by |phi| (a signed distance bounds the
/// step), samples at most every half voxel near the band, then refines the
/// crossing by bisection on trilinear phi.
RayHit firstCrossing(const FloatGrid &phi, const Vec3 &o, const Vec3 &r, const openvdb::BBoxd &box);
/// The middle of the ray's first chord inside the surface (where a contour
/// ray that cuts it should touch it: docs/method.md, "Contour rays"), phi
/// there (<= 0) in RayHit::phi. hit is false if the ray does not enter the
/// surface inside `box`, or does not leave it again. *entry (if given): the
/// ray's first crossing, as firstCrossing finds it.
RayHit chordMiddle(const FloatGrid &phi, const Vec3 &o, const Vec3 &r, const openvdb::BBoxd &box,
                   RayHit *entry = nullptr);

// ---- Band rebuild (reinit.cpp) ---------------------------------------------
struct RebuildOptions {
    int halfWidth = 4; // voxels kept on each side of the zero set
    CoordBBox box;     // active voxels are kept inside this index box
    /// balls (index-space centre, radius in voxels) kept active whatever
    /// their distance to the zero set: the supports of the point Gaussians
    std::vector<std::pair<Vec3, double>> keep;
    int extraDilation = 0; // grow the band by this much before sweeping
    /// Sweep from the pinned values, so that the swept layers continue the
    /// zero crossings' voxels (false: from sdfToSdf's per-axis crossing
    /// estimates, the pins written over the result; the bending model sets
    /// it: docs/method.md, "Band rebuild from the pins").
    bool sweepFromPins = false;
    /// Active voxels of the box outside this one keep their values (they
    /// are pins, the sweep's sources with the zero crossings'); empty: none
    /// (the bending model's free faces: docs/method.md, "Free faces").
    CoordBBox keepValuesOutside;
};
/// Restores |grad phi| = 1 on a rebuilt band: grows the active set, solves
/// the Eikonal equation by fast sweeping (tools::sdfToSdf's numbers, computed leaf by leaf:
/// reinit.cpp), keeps the zero crossings where they were, trims beyond the half-width (except
/// the keep balls) and resets the background to halfWidth*h.
FloatGrid::Ptr rebuildBand(const FloatGrid &phi, const RebuildOptions &opt);
/// The same rebuild in place: phi becomes the rebuilt band (bit for bit
/// rebuildBand's result), without a second copy of the grid (peak memory
/// about 1.3 x the band instead of 2.2 x).
void rebuildBandInPlace(FloatGrid &phi, const RebuildOptions &opt);

/// c's nearest voxel in box (c itself inside it).
inline Coord clampToBox(const Coord &c, const CoordBBox &box) {
    return Coord(std::min(std::max(c.x(), box.min().x()), box.max().x()),
                 std::min(std::max(c.y(), box.min().y()), box.max().y()),
                 std::min(std::max(c.z(), box.min().z()), box.max().z()));
}

/// Zero-flux (Neumann) condition at the faces of `interior`: active voxels
/// outside it take the value of the nearest voxel inside. A surface that
/// reaches the domain boundary meets it at a right angle.
void applyNeumann(FloatGrid &phi, const CoordBBox &interior);
/// The same over a leaf manager of phi's tree the caller keeps (the flow
/// step's: no allocation).
void applyNeumann(FloatGrid &phi, const CoordBBox &interior,
                  openvdb::tree::LeafManager<FloatGrid::TreeType> &lm);

/// Free faces: phi continued linearly across the faces of `interior`,
/// `depth` voxels out: a voxel outside takes phi(q) + sum_a k_a (phi(q) -
/// phi(q - o_a)), q its nearest voxel inside, k_a its distance out along
/// axis a, o_a the outward unit step there. The ghost voxels within the
/// background of the zero set are active, the others inactive at +-bg by
/// the continuation's sign (the signs of the columns of voxels inside that
/// are not in the band: theirs). A surface that reaches the boundary goes
/// on along its tangent plane there. Returns false, phi untouched, when no
/// active voxel lies on the interior's boundary.
bool applyLinearFaces(FloatGrid &phi, const CoordBBox &interior, int depth);
/// Whether an active voxel lies on the boundary of `interior` (the band
/// reaches the domain's faces).
bool reachesFaces(const FloatGrid &phi, const CoordBBox &interior);

/// A level-set grid from a signed distance function sampled on the band of
/// width halfWidth around its zero set, within `box` (index space).
template <typename Fn>
FloatGrid::Ptr sampleLevelSet(Fn &&fn, double h, int halfWidth, const CoordBBox &box);

// ---- Initial surfaces (init.cpp) ---------------------------------------------
using SdfFn = std::function<double(const Vec3 &)>;
/// sampleLevelSet for a type-erased function (one instantiation for all).
FloatGrid::Ptr sampleFunction(const SdfFn &fn, double h, int halfWidth, const CoordBBox &box);
double sphereSdf(const Vec3 &x, const Vec3 &centre, double radius);
double boxSdf(const Vec3 &x, const Vec3 &mn, const Vec3 &mx);
/// max_i (n_i . x - d_i): a convex polytope, exact inside and near faces,
/// a lower bound of the distance near edges (1-Lipschitz, enough for a start).
double halfSpacesSdf(const Vec3 &x, const std::vector<std::pair<Vec3, double>> &planes);
/// A caller's level set resampled (trilinear, world space) onto voxel size h.
FloatGrid::Ptr resample(const FloatGrid &src, double h, int halfWidth, const CoordBBox &box);
/// Passive convection (16): phi <- phi + c d |grad phi| on the active voxels.
void convect(FloatGrid &phi, const struct DistanceField &d, double c);

// ---- The flow (flow.cpp) -----------------------------------------------------
struct Ball {
    Vec3 center{0.0};  // world
    Vec3 N{0.0};       // target unit normal
    double radius = 0; // world
};

/// Distance potential d to the point set and grad d on the band (for Zhao's
/// flow (15) and the distance term (8)), held as the index of the nearest
/// point per band voxel: d = |x - y| and grad d = (x - y)/d follow from it
/// exactly, in one int per voxel instead of four floats.
struct DistanceField {
    openvdb::Int32Grid::Ptr nearest;
    std::vector<Vec3> points;
    double maxInterfaceD = 0; // max d over voxels with |phi| < h
};
DistanceField distanceField(const FloatGrid &phi, const std::vector<Vec3> &points);

/// One point Gaussian delta_eps(x - y), truncated at 3 eps, on voxels.
struct PointKernel {
    Vec3 y{0.0};
    std::vector<Coord> ijk;
    std::vector<float> w; // delta_eps(x - y), normalised so sum(w) h^3 = 1
    double c = 0;         // sum(w^2) h^3
    // Trilinear read of phi(y): the 8 cell corners, their weights, and
    // g = sum tri_i w(corner_i) (the Gaussian's value seen through them).
    Coord corner[8];
    double tri[8] = {0, 0, 0, 0, 0, 0, 0, 0};
    double g = 0;
};
PointKernel pointKernel(const Vec3 &y, double sigma, double h);

/// The point term's variants (values of vsi.h's vsi_point_term); each is a
/// type in terms.hpp, registered in terms::withPointTerm.
enum PointTerm { POINT_KERNEL = 0, POINT_PAPER = 1, POINT_ZHAO = 2, POINT_SAMPLE = 3 };
/// The smoothing models (values of vsi.h's vsi_smoothing, AUTO resolved);
/// each is a type in terms.hpp, registered in terms::withSmoothing.
enum SmoothingModel { SMOOTH_AREA = 1, SMOOTH_VOLUME = 2 };

struct StepParams {
    double dt = 0;
    double alpha = 0;            // smoothing weight
    int smoothing = SMOOTH_AREA; // SmoothingModel: SMOOTH_VOLUME is alpha*(kappa - kappaBar)
    double kappaBar = 0;         // surface mean of kappa (lagged one step)
    double wNormal = 0;          // weight of the normal term
    /// The normal term is applied around the bulk step in this many
    /// sub-steps of dt/normalSubsteps each (setTimeStep() gives the number
    /// its own stability needs).
    int normalSubsteps = 1;
    /// Preconditioned (the stage path, docs/method.md): every term in
    /// every stage, unsplit (the point term as the linearisation of its
    /// exact update), and the speed at each voxel scaled by its mobility
    /// bulkStiffness / (bulkStiffness + 12 wN/h^2 on the balls' voxels +
    /// pointStiffness on the point supports), so that a stage's stable
    /// step is the bulk term's everywhere. The fixed points are the flow's;
    /// only the way there changes. Not set: the explicit step (one stage,
    /// the normal term split, the point term's exact update after it).
    bool precondition = false;
    /// Stages of a preconditioned step: one RKL1 super-step of length dt,
    /// stable up to (S^2+S)/2 bulk steps (ignored when not preconditioned).
    int stages = 1;
    /// The point term's largest decay rate (1/time: its mobility).
    double pointStiffness = 0;
    double bulkStiffness = 0; // 12 b/h^2, b the bulk's diffusive coefficient (setTimeStep)
    double wZhao = 0;         // weight of (grad d . n + d kappa)|grad phi|
    int pointTerm = POINT_KERNEL;
    double wPoint = 0; // weight of E_P (already scaled by the domain size)
    /// KERNEL term: a point whose |phi_eps(y)| exceeds this (world units)
    /// is out of reach and left alone; pulling on a zero set farther than
    /// the Gaussian's support would grow a bubble around the point instead
    /// of moving the surface (measured: docs/method.md).
    double pointCapture = std::numeric_limits<double>::max();
    /// The domain without its ghost layer. When set (not empty), voxels
    /// outside it are not stepped and take, after each step, the value of
    /// the nearest voxel inside (applyNeumann): the zero-flux condition
    /// holds at every step, not only at band rebuilds.
    CoordBBox interior;
    /// Measure the step's change of phi at the interface (StepStats
    /// maxChange, meanChange): one pass comparing the leaf buffers.
    bool measureChange = false;
};

struct StepStats {
    double area = 0;          // integral of delta(phi)|grad phi| (smeared, width 1.5h)
    double kappaArea = 0;     // integral of kappa delta(phi)|grad phi|
    double eNormal = 0;       // E_N over the balls
    double ePoint = 0;        // E_P before the step's point update
    double maxKernelMove = 0; // voxels: largest |dphi| at the interface, flow kernel only,
                              // outside the point supports
    bool finite = true;       // no NaN / inf produced
    /// With measureChange: how far the zero set moved in the step (all
    /// terms), in voxels, largest and mean over the grid edges it crosses
    /// before and after the step (edges inside a leaf, in the interior).
    double maxChange = 0, meanChange = 0;
};

/// Coord -> int, open addressing with linear probing: the ball stencil's
/// index of a few thousand voxels, rebuilt every step and kept in the
/// workspace (no allocation a voxel, no scratch grid: docs/method.md, Memory).
class CoordIndex {
public:
    /// Empties it, with room for about n entries (keeps its storage).
    void reset(size_t n) { init(n); }
    /// p's index, inserting next if absent (then inserted = true).
    int insert(const Coord &p, int next, bool &inserted) {
        size_t i = slot(p);
        inserted = val_[i] < 0;
        if (!inserted) return val_[i];
        key_[i] = p;
        val_[i] = next;
        if (++count_ * 2 > key_.size()) grow();
        return next;
    }

private:
    void init(size_t n) {
        size_t c = 64;
        while (c < 2 * n) c <<= 1;
        key_.resize(c);
        val_.assign(c, -1);
        mask_ = c - 1;
        count_ = 0;
    }
    size_t slot(const Coord &p) const {
        uint64_t h = uint64_t(uint32_t(p.x())) * 0x9E3779B97F4A7C15ull ^
                     uint64_t(uint32_t(p.y())) * 0xC2B2AE3D27D4EB4Full ^
                     uint64_t(uint32_t(p.z())) * 0x165667B19E3779F9ull;
        size_t i = size_t(h ^ (h >> 31)) & mask_;
        while (val_[i] >= 0 && key_[i] != p) i = (i + 1) & mask_;
        return i;
    }
    void grow() {
        std::vector<Coord> k;
        std::vector<int> v;
        k.swap(key_);
        v.swap(val_);
        init(k.size());
        for (size_t i = 0; i < k.size(); ++i)
            if (v[i] >= 0) {
                const size_t j = slot(k[i]);
                key_[j] = k[i];
                val_[j] = v[i];
                ++count_;
            }
    }
    std::vector<Coord> key_;
    std::vector<int> val_;
    size_t mask_ = 0, count_ = 0;
};

/// The voxels of the point kernels' supports: per leaf origin (sorted), the
/// 512-bit mask of its voxels in the supports.
struct PointMask {
    std::vector<std::pair<Coord, std::array<uint64_t, 8>>> leaves;
    const uint64_t *find(const Coord &leafOrigin) const; // nullptr: none in it
};
/// The band's values near the zero set (|phi| < reach voxels, reach at
/// most kMaxReach), quantised to 1/scale voxel in two bytes, packed leaf by
/// leaf (LeafManager order) behind a per-leaf mask: how far the zero set
/// has moved since (the band rebuild's trigger, at 1/32 voxel, and the
/// motion of a multi-stage step, at 1/4096), in a tenth of a grid or less.
struct FrontSnapshot {
    static constexpr double kMaxReach = 7.99;
    double scale = 32;         // steps a voxel (32 or 4096: snapshotFront)
    PageArray<uint64_t> mask;  // 8 words a leaf: the voxels kept
    PageArray<uint32_t> start; // per leaf: its first value in q
    PageArray<int16_t> q;      // the kept values, in offset order
    size_t leaves = 0;
    /// Leaf n's kept values into out (world units; the others untouched).
    void unpack(size_t n, float *out, float h) const;
    void release() {
        mask.release();
        start.release();
        q.release();
        leaves = 0;
    }
};
/// Reused across steps (no allocation in the loop): the leaf manager of the
/// current phi tree, the second buffer, the snapshot of a multi-stage
/// step's start, the mask of the point supports and the ball stencil's
/// indices. Call invalidate() whenever phi is replaced or its topology
/// changes (a band rebuild).
struct Workspace {
    std::unique_ptr<openvdb::tree::LeafManager<FloatGrid::TreeType>> lm;
    PointMask pointMask; // supports of the point kernels (fixed points)
    bool pointMaskMade = false;
    struct StencilScratch {
        CoordIndex own, index; // the normal term's ball stencil
    } stencil;
    /// The state before the last step, leaf by leaf in the leaf manager's
    /// order (512 values a leaf).
    PageArray<float> old;
    void swapOld(); // leaf buffers <-> old
    /// Before the grid's topology changes (a rebuild): the leaf manager and
    /// the buffers go.
    /// With measureChange and more than one stage: the zero set before the step.
    FrontSnapshot y0;
    void invalidate() {
        lm.reset();
        old.release();
        y0.release();
    }
};
PointMask pointMask(const std::vector<PointKernel> &points);
/// The mask of a set of voxels (any order, repeats allowed).
PointMask voxelMask(std::vector<Coord> voxels);
/// Whether the voxel p is in the mask.
bool maskHas(const PointMask &m, const Coord &p);

/// The leaf's values and its one-voxel halo into B (B[i+1][j+1][k+1] is
/// voxel (i,j,k) of the leaf, i in [-1, 8]): the halo from the 26
/// neighbouring leaves' buffers, or the tile (background) value where there
/// is no leaf; the same values as a getValue per voxel (test_perf_equiv).
/// Read only: an unregistered accessor.
void denseWithHalo(const FloatGrid::TreeType &tree, const FloatGrid::TreeType::LeafNodeType &leaf,
                   float (&B)[10][10][10]);

/// One step of (14) (or (15) with wZhao > 0) on every active voxel: leaf by
/// leaf on a dense 10^3 copy of each leaf and its halo, new values in the
/// workspace's second buffer, then swapped (p.stages times when
/// preconditioned). The normal term acts only on the balls and their
/// one-voxel halo; the point term is integrated exactly after the explicit
/// part (preconditioned: in every stage). Partial sums are per leaf and
/// added in leaf order, so the result does not depend on the thread count.
StepStats flowStep(FloatGrid &phi, const StepParams &p, const std::vector<Ball> &balls,
                   const std::vector<PointKernel> &points, const DistanceField *dist,
                   Workspace &ws);

/// The smoothing model's advective speed (setTimeStep's a): alpha|kappaBar|
/// at fixed volume, 0 for area.
double smoothingAdvection(const StepParams &p);
/// The point term's largest decay rate over the points (StepParams::
/// pointStiffness, the stage path's mobility): wP times each term's rate.
double pointStiffness(const StepParams &p, const std::vector<PointKernel> &points);

/// Takes back the last flowStep on this workspace's grid (its second buffer
/// still holds the state before it): phi is again bit for bit what it was
/// after the normal term's first half (preconditioned: before the last
/// stage). Valid only right after the step, before any rebuild.
void undoStep(Workspace &ws);

void snapshotFront(const FloatGrid &phi, FrontSnapshot &into,
                   double reach = FrontSnapshot::kMaxReach, double scale = 32);
/// The largest motion of the zero set since the snapshot, in voxels, over
/// the voxels now within a voxel of it: |phi now - phi then|, and a large
/// value (1e3) where such a voxel was not kept (it was reach voxels or
/// more away) or when the topology changed. Voxels in skip (the point
/// supports) are left out: there the pull makes a new zero crossing, which
/// a rebuild would erase before it is complete.
double maxInterfaceChange(const FloatGrid &now, const FrontSnapshot &then,
                          const PointMask *skip = nullptr);

/// Energies of (13) without stepping: the sums of flowStep with dt = 0.
StepStats evaluateEnergies(FloatGrid &phi, const StepParams &p, const std::vector<Ball> &balls,
                           const std::vector<PointKernel> &points, const DistanceField *dist);

/// Enclosed volume (tools::levelSetVolume).
double volume(const FloatGrid &phi);

/// Explicit stability limit of the diffusive (kappa) terms with total
/// coefficient b and an advective speed a: cfl * min(h^2/(6b), h/a).
double stableDt(double h, double b, double a, double cfl);

/// The flow's time step (docs/method.md), for the bulk's diffusive
/// coefficient b (alpha, plus Zhao's term) and advective speed a. Explicit:
/// cfl * min(h^2/(6b), h/a), with the normal term of weight p.wNormal,
/// when there are balls, split off and sub-cycled at its own stable step
/// in at most kMaxNormalSubsteps sub-steps (below alpha = wN/16 the bulk
/// step shrinks instead); sets p.normalSubsteps. Preconditioned with up to
/// p.stages = S stages: (S^2+S)/2 bulk steps, the advective limit h/a
/// still binding, and p.stages lowered to the fewest stages stable over
/// the step that limit leaves. Sets p.dt, p.stages, p.bulkStiffness.
constexpr double kMaxNormalSubsteps = 16;
void setTimeStep(StepParams &p, double h, double b, double a, bool balls, double cfl);

} // namespace nb
} // namespace vsi

#include "sample_levelset.inl"
