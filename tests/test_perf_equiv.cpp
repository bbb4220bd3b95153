// The optimised kernels against their unoptimised form: the band rebuild
// (narrowband/reinit.cpp, fast sweeping leaf by leaf on dense copies) must
// give the grid that the tools::sdfToSdf path it replaced gives, bit for bit
// (values, active set, inactive signs, tree shape), whatever the thread
// count; and, unlike sdfToSdf, the same grid in any unit of length. The
// flow step's dense leaf copy with its halo (narrowband/flow.cpp) must read
// what a getValue per voxel reads.
#include "core/internal.hpp"
#include "bench/reference_rebuild.hpp"
#include "narrowband/narrowband.hpp"

#include <openvdb/tools/ChangeBackground.h>

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <cstring>
#include <random>
#include <vector>

using namespace vsi;
using namespace vsi::nb;
using vsi::bench::referenceRebuild;

namespace {

struct Env : ::testing::Environment {
    void SetUp() override { openvdb::initialize(); }
};
const auto *env = ::testing::AddGlobalTestEnvironment(new Env);

// ---- helpers ------------------------------------------------------------------
FloatGrid::Ptr sphere(const Vec3 &c, double R, double h, int W, const CoordBBox &box) {
    return sampleFunction([c, R](const Vec3 &x) { return sphereSdf(x, c, R); }, h, W, box);
}

struct Diff {
    size_t values = 0, active = 0; // voxels whose bits or active state differ
    double maxAbs = 0;
};

// Every voxel of the union of both active boxes (grown by a leaf): value
// bits, active state; plus the tree shape and background.
Diff compare(const FloatGrid &a, const FloatGrid &b) {
    Diff d;
    CoordBBox box = a.evalActiveVoxelBoundingBox();
    box.expand(b.evalActiveVoxelBoundingBox());
    box.expand(8);
    auto aa = a.getConstAccessor();
    auto ba = b.getConstAccessor();
    for (int i = box.min().x(); i <= box.max().x(); ++i)
        for (int j = box.min().y(); j <= box.max().y(); ++j)
            for (int k = box.min().z(); k <= box.max().z(); ++k) {
                const Coord p(i, j, k);
                const float u = aa.getValue(p), v = ba.getValue(p);
                if (std::memcmp(&u, &v, sizeof u) != 0) {
                    ++d.values;
                    d.maxAbs = std::max(d.maxAbs, double(std::fabs(u - v)));
                }
                if (aa.isValueOn(p) != ba.isValueOn(p)) ++d.active;
            }
    return d;
}

void expectIdentical(const FloatGrid &a, const FloatGrid &b, const char *what) {
    const Diff d = compare(a, b);
    EXPECT_EQ(d.values, 0u) << what << ": max |difference| " << d.maxAbs;
    EXPECT_EQ(d.active, 0u) << what;
    EXPECT_EQ(a.activeVoxelCount(), b.activeVoxelCount()) << what;
    EXPECT_EQ(a.tree().leafCount(), b.tree().leafCount()) << what;
    EXPECT_EQ(a.background(), b.background()) << what;
}

// A band whose front has moved: phi + s (the zero set moves inwards by s),
// and some flow steps (not a signed distance any more).
FloatGrid::Ptr moved(const FloatGrid &g, float s, int steps) {
    FloatGrid::Ptr m = g.deepCopy();
    for (auto it = m->tree().beginValueOn(); it; ++it) it.setValue(*it + s);
    const double h = g.voxelSize()[0];
    StepParams sp;
    sp.alpha = 1;
    sp.dt = stableDt(h, 1.0, 0.0, 0.8);
    Workspace ws;
    for (int i = 0; i < steps; ++i) flowStep(*m, sp, {}, {}, nullptr, ws);
    return m;
}

struct Case {
    const char *name;
    FloatGrid::Ptr grid;
    RebuildOptions opt;
};

std::vector<Case> cases() {
    std::vector<Case> cs;
    const double h = 0.05;
    RebuildOptions o;
    o.halfWidth = 4;
    o.box = CoordBBox(Coord(-45), Coord(45));
    FloatGrid::Ptr s = sphere(Vec3(0.0), 1.5, h, 4, CoordBBox(Coord(-40), Coord(40)));
    cs.push_back({"sphere R = 30 voxels", s, o});
    cs.push_back({"front moved 0.7 voxel, 25 curvature steps", moved(*s, float(0.7 * h), 25), o});
    // Keep balls and a wider band.
    RebuildOptions k = o;
    std::mt19937 rng(7);
    std::normal_distribution<double> N;
    for (int i = 0; i < 6; ++i) {
        Vec3 d(N(rng), N(rng), N(rng));
        d.normalize();
        k.keep.emplace_back(d * (1.5 / h + (i - 3)), 3.0 + 0.5 * i);
    }
    k.extraDilation = 2;
    k.halfWidth = 5;
    cs.push_back({"keep balls, extra dilation 2, half-width 5", moved(*s, float(-0.4 * h), 10), k});
    // An open sheet clipped by a tight box (voxels beyond it are dropped).
    RebuildOptions b;
    b.halfWidth = 4;
    b.box = CoordBBox(Coord(-20, -17, -12), Coord(21, 19, 13));
    const Vec3 n = Vec3(0.3, -0.2, 1.0).unit();
    FloatGrid::Ptr plane = sampleFunction([n](const Vec3 &x) { return n.dot(x) - 0.013; }, h, 4,
                                          CoordBBox(Coord(-18, -15, -10), Coord(19, 17, 11)));
    cs.push_back({"tilted plane clipped by the box", moved(*plane, float(0.3 * h), 5), b});
    // Two spheres close together and a tiny one (thin gaps, kinks).
    FloatGrid::Ptr two = sampleFunction(
        [](const Vec3 &x) {
            return std::min(sphereSdf(x, Vec3(-0.42, 0, 0), 0.4),
                            sphereSdf(x, Vec3(0.43, 0.02, 0), 0.4));
        },
        h, 4, CoordBBox(Coord(-30), Coord(30)));
    cs.push_back({"two spheres 1 voxel apart", moved(*two, 0.0f, 15), o});
    cs.push_back({"sphere of radius 2 voxels",
                  sphere(Vec3(0.01, 0.02, 0.03), 0.1, h, 4, CoordBBox(Coord(-10), Coord(10))), o});
    return cs;
}

} // namespace

// The leaf-local fast sweeping gives the sdfToSdf path's grid, bit for bit,
// as a new grid and in place.
TEST(PerfEquiv, RebuildMatchesTheSdfToSdfPath) {
    for (const Case &c : cases()) {
        FloatGrid::Ptr ref = referenceRebuild(*c.grid, c.opt);
        FloatGrid::Ptr fast = rebuildBand(*c.grid, c.opt);
        expectIdentical(*ref, *fast, c.name);
        FloatGrid::Ptr inPlace = c.grid->deepCopy();
        rebuildBandInPlace(*inPlace, c.opt);
        expectIdentical(*ref, *inPlace, c.name);
        // And again from the rebuilt band (the solver's steady state).
        expectIdentical(*referenceRebuild(*ref, c.opt), *rebuildBand(*fast, c.opt), c.name);
    }
}

// 1 and 2 threads: the same grid.
TEST(PerfEquiv, RebuildThreadCountIndependent) {
    for (const Case &c : cases()) {
        FloatGrid::Ptr one, two;
        {
            tbb::global_control gc(tbb::global_control::max_allowed_parallelism, 1);
            one = rebuildBand(*c.grid, c.opt);
        }
        {
            tbb::global_control gc(tbb::global_control::max_allowed_parallelism, 2);
            two = rebuildBand(*c.grid, c.opt);
        }
        expectIdentical(*one, *two, c.name);
    }
}

// The rebuild commutes with a change of units: a scene 2^14 times larger
// (band values up to 3300 world units) gives the same grid times 2^14
// (exact in binary floating point). sdfToSdf does not: it ignores
// neighbours above 1000 world units.
TEST(PerfEquiv, RebuildInvariantUnderAChangeOfUnits) {
    const double h = 0.05, S = 16384.0;
    const CoordBBox box(Coord(-30), Coord(30));
    RebuildOptions o;
    o.halfWidth = 4;
    o.box = CoordBBox(Coord(-35), Coord(35));
    FloatGrid::Ptr small = moved(*sphere(Vec3(0.0), 1.0, h, 4, box), float(0.3 * h), 5);
    FloatGrid::Ptr large = small->deepCopy();
    large->setTransform(openvdb::math::Transform::createLinearTransform(h * S));
    for (auto it = large->tree().beginValueAll(); it; ++it) it.setValue(float(*it * S));
    openvdb::tools::changeLevelSetBackground(large->tree(), float(small->background() * S));
    FloatGrid::Ptr a = rebuildBand(*small, o), b = rebuildBand(*large, o);
    for (auto it = a->tree().beginValueAll(); it; ++it) it.setValue(float(*it * S));
    openvdb::tools::changeLevelSetBackground(a->tree(), float(a->background() * S));
    expectIdentical(*a, *b, "scaled by 2^14");
    // The old path does not: voxels whose neighbours all lie above 1000
    // are never reached and take the band's extreme value.
    FloatGrid::Ptr r = referenceRebuild(*large, o);
    const Diff d = compare(*r, *a);
    EXPECT_GT(d.values, 1000u);
    EXPECT_GT(d.maxAbs, 0.5 * h * S);
}

// The flow step's dense copy of a leaf and its halo, taken from the
// neighbouring leaves' buffers and the tiles, against a getValue per voxel:
// a sphere's band (inside and outside tiles, leaves with missing
// neighbours), with values set on inactive voxels too (the halo reads them).
TEST(PerfEquiv, LeafHaloMatchesPerVoxelReads) {
    const double h = 0.03;
    FloatGrid::Ptr g = sphere(Vec3(0.013, -0.02, 0.007), 0.61, h, 3, CoordBBox(Coord(-30), Coord(30)));
    std::mt19937 rng(3);
    std::uniform_real_distribution<float> U(-0.1f, 0.1f);
    for (auto it = g->tree().beginLeaf(); it; ++it)
        for (auto v = it->beginValueOff(); v; ++v) v.setValue(U(rng));
    auto acc = g->getConstAccessor();
    size_t leaves = 0, tiles = 0, differ = 0;
    for (auto it = g->tree().cbeginLeaf(); it; ++it, ++leaves) {
        float B[10][10][10];
        denseWithHalo(g->tree(), *it, B);
        const Coord o = it->origin();
        for (int i = -1; i <= 8; ++i)
            for (int j = -1; j <= 8; ++j)
                for (int k = -1; k <= 8; ++k) {
                    const Coord p = o.offsetBy(i, j, k);
                    const float v = acc.getValue(p);
                    if (std::memcmp(&v, &B[i + 1][j + 1][k + 1], sizeof v) != 0) ++differ;
                    if (!acc.probeConstLeaf(p)) ++tiles;
                }
    }
    EXPECT_GT(leaves, 100u);
    EXPECT_GT(tiles, 1000u); // the halo did reach tiles and the background
    EXPECT_EQ(differ, 0u);
}
