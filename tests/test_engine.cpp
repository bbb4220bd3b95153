// Engine tests against analytic ground truth: conventions, kernels, the
// reinitialisation, and the paper's claims on synthetic spheres.
// Thresholds come from measured values (docs/method.md) with a margin.
#include "core/internal.hpp"
#include "narrowband/narrowband.hpp"
#include "vsi.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <set>
#include <tuple>
#include <vector>

using namespace vsi;
using namespace vsi::nb;

namespace {

struct Env : ::testing::Environment {
    void SetUp() override { openvdb::initialize(); }
};
const auto *env = ::testing::AddGlobalTestEnvironment(new Env);

std::vector<Vec3> spherePoints(int n, double R, unsigned seed) {
    std::mt19937 g(seed);
    std::normal_distribution<double> N;
    std::vector<Vec3> pts;
    for (int i = 0; i < n; ++i) {
        Vec3 d(N(g), N(g), N(g));
        d.normalize();
        pts.push_back(R * d);
    }
    return pts;
}

// RMS and max distance (voxels) of the zero set to the sphere |x| = R,
// sampled by rays from outside towards the centre on a Fibonacci sphere.
void sphereError(const FloatGrid &phi, double R, double &rms, double &mx) {
    const double h = phi.voxelSize()[0];
    openvdb::BBoxd box(Vec3(-4 * R), Vec3(4 * R));
    double s2 = 0;
    int n = 0;
    mx = 0;
    for (int i = 0; i < 400; ++i) {
        const double t = i * 2.39996322973, z = -1 + 2 * (i + 0.5) / 400.0;
        const Vec3 d(std::sqrt(1 - z * z) * std::cos(t), std::sqrt(1 - z * z) * std::sin(t), z);
        RayHit hit = firstCrossing(phi, 3 * R * d, -d, box);
        ASSERT_TRUE(hit.hit);
        const double e = std::fabs(hit.position.length() - R) / h;
        s2 += e * e;
        mx = std::max(mx, e);
        ++n;
    }
    rms = std::sqrt(s2 / n);
}

FloatGrid::Ptr sphereGrid(double R, double h, int W) {
    const int n = int(std::ceil(R / h)) + W + 4;
    return sampleFunction([R](const Vec3 &x) { return sphereSdf(x, Vec3(0.0), R); }, h, W,
                          CoordBBox(Coord(-n), Coord(n)));
}

} // namespace

// kappa = div(grad phi/|grad phi|) = 2/R on a sphere (the SUM of the
// principal curvatures; OpenVDB's meanCurvature() is half of it).
TEST(Conventions, CurvatureIsTwoOverR) {
    const double h = 0.05, R = 1.0;
    const int W = 4;
    FloatGrid::Ptr phi = sphereGrid(R, h, W);
    FloatGrid::Ptr before = phi->deepCopy();
    StepParams sp;
    sp.alpha = 1;
    sp.dt = 1e-4 * h * h;
    Workspace ws;
    StepStats st = flowStep(*phi, sp, {}, {}, nullptr, ws);
    EXPECT_NEAR(st.kappaArea / st.area, 2.0 / R, 0.01 * 2.0 / R);
    EXPECT_NEAR(st.area, 4 * M_PI * R * R, 0.005 * 4 * M_PI * R * R);
    auto acc = before->getConstAccessor();
    double worst = 0;
    int n = 0;
    for (auto it = phi->tree().cbeginValueOn(); it; ++it) {
        const Coord p = it.getCoord();
        const double v0 = acc.getValue(p);
        if (std::fabs(v0) > (W - 2) * h) continue; // stencil inside the band
        const double r = (Vec3(p.x(), p.y(), p.z()) * h).length();
        const double kappa = (*it - v0) / sp.dt; // alpha*kappa*|grad| with |grad| = 1
        worst = std::max(worst, std::fabs(kappa * r / 2.0 - 1.0));
        ++n;
    }
    EXPECT_GT(n, 1000);
    EXPECT_LT(worst, 0.02) << "max relative error of kappa on the band";
}

// 100 rebuilds of a sphere of radius 30 voxels move it < 0.05 voxel
// (measured: 0.016; sdfToSdf alone shrinks it by 0.088).
TEST(Reinit, HundredRebuildsDoNotMoveASphere) {
    const double h = 0.05, R = 1.5;
    FloatGrid::Ptr g = sphereGrid(R, h, 4);
    double rms0, mx0;
    sphereError(*g, R, rms0, mx0);
    RebuildOptions o;
    o.halfWidth = 4;
    o.box = CoordBBox(Coord(-45), Coord(45));
    auto meanRadius = [&](const FloatGrid &gg) {
        openvdb::BBoxd box(Vec3(-3), Vec3(3));
        double s = 0;
        for (int i = 0; i < 200; ++i) {
            const double t = i * 2.39996322973, z = -1 + 2 * (i + 0.5) / 200.0;
            const Vec3 d(std::sqrt(1 - z * z) * std::cos(t), std::sqrt(1 - z * z) * std::sin(t), z);
            s += firstCrossing(gg, 2.9 * d, -d, box).position.length();
        }
        return s / 200;
    };
    const double r0 = meanRadius(*g);
    for (int i = 0; i < 100; ++i) g = rebuildBand(*g, o);
    const double drift = (meanRadius(*g) - r0) / h;
    EXPECT_LT(std::fabs(drift), 0.05) << "drift in voxels";
}

namespace {

// Every voxel of `fine` at least H from the unit sphere has its sign, as
// resampled and after a rebuild.
void resampledSigns(FloatGrid &fine, const CoordBBox &fineBox, double H, int lo) {
    for (int rebuilt = 0; rebuilt < 2; ++rebuilt) {
        if (rebuilt) {
            RebuildOptions o;
            o.box = fineBox;
            rebuildBandInPlace(fine, o);
        }
        ConstAccessor fa(fine.tree());
        long wrong = 0, inside = 0;
        for (auto it = fineBox.begin(); it; ++it) {
            const double c = sphereSdf(fine.indexToWorld(*it), Vec3(0.0), 1.0);
            if (std::fabs(c) < H) continue;
            inside += c < 0;
            wrong += (fa.getValue(*it) < 0) != (c < 0);
        }
        EXPECT_GT(inside, 100000);
        EXPECT_EQ(wrong, 0) << (rebuilt ? "rebuilt" : "resampled") << ", box from " << lo;
    }
}

} // namespace

// A coarse level's open sheet resampled onto a finer grid: the unit
// sphere's octant in a box that cuts it (examples/sphere_octant.txt's
// domain), the inside touching three of the box's faces. Every voxel of the
// fine box has the coarse field's sign: no sign change without band voxels
// (a wall that is not in the data). Before, the sampler's flood fill and
// pruning gave 22400 voxels the wrong sign, 23044 after a rebuild: the
// box's corner at the origin and blocks near the faces (docs/method.md,
// "Signs where the box cuts the surface"). With the box's faces inside a
// leaf (from -18), the leaves' own scanline fill gave 1526 inactive voxels
// next to the band the wrong sign, carried in from beyond the box.
TEST(Sampling, ResampledSheetCutByTheBoxKeepsItsSigns) {
    for (int lo : {-16, -18}) {
        const double H = 0.03, h = 0.015;
        const CoordBBox coarseBox(Coord(-9), Coord(39)), fineBox(Coord(lo), Coord(75));
        FloatGrid::Ptr coarse = sampleFunction(
            [](const Vec3 &x) { return sphereSdf(x, Vec3(0.0), 1.0); }, H, 4, coarseBox);
        FloatGrid::Ptr fine = resample(*coarse, h, 4, fineBox);
        resampledSigns(*fine, fineBox, H, lo);
    }
}

// Swept from the pins, the layers next to the zero crossings continue
// them: on an exact sphere the rebuilt band is closer to the distance
// function there than when swept from sdfToSdf's per-axis estimates.
TEST(Reinit, SweepFromPinsContinuesThePins) {
    const double h = 1.0 / 12, R = 1.0;
    double err[2];
    for (int f = 0; f < 2; ++f) {
        FloatGrid::Ptr phi = sampleFunction(
            [R](const Vec3 &x) { return sphereSdf(x, Vec3(0.0), R); }, h, 4,
            CoordBBox(Coord(-20), Coord(20)));
        RebuildOptions o;
        o.halfWidth = 4;
        o.box = CoordBBox(Coord(-20), Coord(20));
        o.sweepFromPins = f == 1;
        rebuildBandInPlace(*phi, o);
        err[f] = 0;
        for (auto v = phi->cbeginValueOn(); v; ++v)
            if (std::fabs(*v) < 3 * h)
                err[f] = std::max(err[f], std::fabs(*v - sphereSdf(phi->indexToWorld(v.getCoord()),
                                                                   Vec3(0.0), R)) / h);
    }
    RecordProperty("max_error_voxels_axis_estimates", std::to_string(err[0]));
    RecordProperty("max_error_voxels_from_pins", std::to_string(err[1]));
    // Measured 0.186 and 0.082 voxel.
    EXPECT_LT(err[1], 0.6 * err[0]);
    EXPECT_LT(err[1], 0.12);
}

TEST(Rays, FirstCrossingOfASphere) {
    FloatGrid::Ptr g = sphereGrid(1.0, 0.05, 4);
    openvdb::BBoxd box(Vec3(-2), Vec3(2));
    RayHit hit = firstCrossing(*g, Vec3(-3, 0.2, 0.1), Vec3(1, 0, 0), box);
    ASSERT_TRUE(hit.hit);
    const double x = -std::sqrt(1 - 0.04 - 0.01);
    EXPECT_NEAR(hit.position.x(), x, 0.002);
    EXPECT_NEAR(hit.normal.dot(hit.position.unit()), 1.0, 1e-3);
    // A ray that misses.
    EXPECT_FALSE(firstCrossing(*g, Vec3(-3, 1.5, 0), Vec3(1, 0, 0), box).hit);
}

// A contour ray that cuts a sphere: the middle of the chord, phi there its
// depth; one that passes outside: none.
TEST(Rays, ChordMiddleOfASphere) {
    const double h = 0.05;
    FloatGrid::Ptr g = sphereGrid(1.0, h, 4);
    openvdb::BBoxd box(Vec3(-2), Vec3(2));
    const Vec3 d = Vec3(1, 0.1, 0).unit();
    for (double off : {0.999, 0.97, 0.9}) {
        // The ray passes at distance off from the centre, nearest at c.
        const Vec3 c(0, 0, off), o = c - 3 * d;
        RayHit hit = chordMiddle(*g, o, d, box);
        ASSERT_TRUE(hit.hit) << off;
        EXPECT_NEAR((hit.position - c).length(), 0, 0.005) << off;
        EXPECT_NEAR(hit.phi, off - 1, 0.005) << off;
        EXPECT_NEAR(hit.normal.dot(Vec3(0, 0, 1)), 1.0, 2e-3) << off;
    }
    EXPECT_FALSE(chordMiddle(*g, Vec3(-3, 0, 1.01), Vec3(1, 0, 0), box).hit);
    // A chord that runs out of the box: none.
    EXPECT_FALSE(chordMiddle(*g, Vec3(-3, 0, 0.5), Vec3(1, 0, 0),
                             openvdb::BBoxd(Vec3(-2), Vec3(0, 2, 2)))
                     .hit);
}

namespace {

// The Flow tests' problems run the paper's explicit flow, area at fixed
// volume on these closed starts (the default until 2026-12-18; now
// bending: the Bending tests); a test may set another model.
vsi_problem *paperProblem() {
    vsi_problem *p = vsi_problem_new();
    vsi_set_param(p, VSI_PARAM_SMOOTHING, VSI_SMOOTH_VOLUME);
    return p;
}

vsi_problem *pointsProblem(const std::vector<Vec3> &pts) {
    vsi_problem *p = paperProblem();
    for (const Vec3 &q : pts) {
        const double x[3] = {q[0], q[1], q[2]};
        EXPECT_EQ(vsi_add_point(p, x, nullptr), VSI_OK);
    }
    return p;
}

double gR = 1.25;
double largerSphere(double x, double y, double z, void *) { return std::sqrt(x * x + y * y + z * z) - gR; }

struct Recorder {
    int cancelAt = -1;
    int calls = 0;
    int lastIteration = -1;
};
int record(const vsi_progress *pr, void *u) {
    Recorder *r = static_cast<Recorder *>(u);
    ++r->calls;
    if (pr->stage == VSI_STAGE_FLOW) r->lastIteration = pr->iteration;
    return (r->cancelAt >= 0 && pr->stage == VSI_STAGE_FLOW && pr->iteration >= r->cancelAt) ? 1 : 0;
}

} // namespace

// Dense points on a sphere, started from a larger sphere, area smoothing
// with alpha 0.5: the surface shrinks onto the points and holds them
// (measured at 64 across, 3000 iterations: RMS 0.94 voxel, max |phi(y)|
// 0.33 voxel).
TEST(Flow, DensePointsReachTheSphere) {
    vsi_problem *p = pointsProblem(spherePoints(200, 1.0, 7));
    gR = 1.25;
    ASSERT_EQ(vsi_set_init_function(p, largerSphere, nullptr), VSI_OK);
    vsi_set_param(p, VSI_PARAM_RESOLUTION, 64);
    vsi_set_param(p, VSI_PARAM_SMOOTHING, VSI_SMOOTH_AREA);
    // alpha 0.5: area flow is what brings the start down to the points here
    // (with the default 0.1 it is 5x slower: after 3000 iterations one point
    // is still 1.7 voxels off).
    vsi_set_param(p, VSI_PARAM_ALPHA, 0.5);
    vsi_set_param(p, VSI_PARAM_MAX_ITERATIONS, 3000);
    vsi_result *r = nullptr;
    ASSERT_EQ(vsi_solve(p, nullptr, nullptr, &r), VSI_OK) << vsi_last_error();
    vsi_summary s;
    vsi_result_summary(r, &s);
    double rms, mx;
    sphereError(*r->grid, 1.0, rms, mx);
    RecordProperty("rms_voxels", std::to_string(rms));
    EXPECT_LT(rms, 1.0);
    EXPECT_LT(s.max_point_residual_voxels, 0.5);
    // E_tot falls overall. (Between records it rises by up to ~10% while
    // points are being captured: docs/method.md.)
    ASSERT_GE(r->energies.size(), 3u);
    EXPECT_LT(r->energies.back().e_total, r->energies.front().e_total);
    vsi_result_free(r);
    vsi_problem_free(p);
}

// Sparse points (30), Zhao's start, area at fixed volume: the points hold;
// the surface error is measured (64 across: RMS 1.7 voxels) and bounded.
TEST(Flow, SparsePointsZhaoStart) {
    vsi_problem *p = pointsProblem(spherePoints(30, 1.0, 7));
    vsi_set_param(p, VSI_PARAM_RESOLUTION, 64);
    vsi_set_param(p, VSI_PARAM_MAX_ITERATIONS, 400);
    vsi_result *r = nullptr;
    ASSERT_EQ(vsi_solve(p, nullptr, nullptr, &r), VSI_OK) << vsi_last_error();
    vsi_summary s;
    vsi_result_summary(r, &s);
    EXPECT_EQ(s.init_used, VSI_INIT_ZHAO);
    EXPECT_EQ(s.smoothing_used, VSI_SMOOTH_VOLUME);
    EXPECT_GT(s.init_iterations, 0);
    double rms, mx;
    sphereError(*r->grid, 1.0, rms, mx);
    RecordProperty("rms_voxels", std::to_string(rms));
    EXPECT_LT(rms, 2.5);
    EXPECT_LT(s.max_point_residual_voxels, 0.5);
    // Measured: from Zhao's start E_tot does NOT fall here; it ends 3.3%
    // above its start (1.185 vs 1.147; docs/method.md): the volume the
    // point term adds is not an energy the fixed-volume flow descends.
    // Asserted as measured.
    ASSERT_GE(r->energies.size(), 3u);
    EXPECT_LT(r->energies.back().e_total, 1.05 * r->energies.front().e_total);
    vsi_result_free(r);
    vsi_problem_free(p);
}

// The same result, bit for bit, with 1 and 2 threads; cancel stops within
// one iteration and returns a usable result.
TEST(Flow, ThreadCountIndependentAndCancellable) {
    std::vector<float> out[2];
    int imin[3], imax[3];
    for (int t = 0; t < 2; ++t) {
        vsi_problem *p = pointsProblem(spherePoints(20, 1.0, 3));
        const double o[3] = {3, 0.1, 0.2}, d[3] = {-1, 0, 0}, n[3] = {1, 0, 0};
        vsi_add_normal(p, o, d, n, nullptr);
        vsi_set_param(p, VSI_PARAM_RESOLUTION, 40);
        vsi_set_param(p, VSI_PARAM_MAX_ITERATIONS, 60);
        vsi_set_param(p, VSI_PARAM_THREADS, t + 1);
        vsi_result *r = nullptr;
        ASSERT_EQ(vsi_solve(p, nullptr, nullptr, &r), VSI_OK) << vsi_last_error();
        if (t == 0) vsi_result_index_bounds(r, imin, imax);
        size_t n3 = 1;
        for (int a = 0; a < 3; ++a) n3 *= size_t(imax[a] - imin[a] + 1);
        out[t].resize(n3);
        ASSERT_EQ(vsi_result_copy_dense(r, imin, imax, out[t].data()), VSI_OK);
        vsi_result_free(r);
        vsi_problem_free(p);
    }
    EXPECT_EQ(0, std::memcmp(out[0].data(), out[1].data(), out[0].size() * sizeof(float)));

    vsi_problem *p = pointsProblem(spherePoints(20, 1.0, 3));
    vsi_set_param(p, VSI_PARAM_RESOLUTION, 40);
    vsi_set_param(p, VSI_PARAM_MAX_ITERATIONS, 1000);
    Recorder rec;
    rec.cancelAt = 5;
    vsi_result *r = nullptr;
    ASSERT_EQ(vsi_solve(p, record, &rec, &r), VSI_OK);
    vsi_summary s;
    vsi_result_summary(r, &s);
    EXPECT_EQ(s.stop_reason, VSI_STOP_CANCELLED);
    EXPECT_FALSE(s.converged);
    EXPECT_EQ(s.iterations, 6); // iterations 0..5 ran, stopped at the boundary
    EXPECT_GT(s.active_voxels, 0u);
    EXPECT_LT(s.max_point_residual_voxels, 1.0);
    vsi_result_free(r);
    vsi_problem_free(p);
}


namespace {

// The ellipsoid x^2 + (y/0.7)^2 + (z/0.5)^2 = 1 with 22 points and 25
// camera-flash highlights (the paper's Fig. 2 analogue), seeded.
const double kA = 1, kB = 0.7, kC = 0.5;
double ellipsoidDistance(const Vec3 &x) {
    const double F = x[0] * x[0] / (kA * kA) + x[1] * x[1] / (kB * kB) + x[2] * x[2] / (kC * kC) - 1;
    const Vec3 g(2 * x[0] / (kA * kA), 2 * x[1] / (kB * kB), 2 * x[2] / (kC * kC));
    return F / g.length(); // first order: exact on the surface, fine within voxels of it
}

vsi_problem *ellipsoidProblem(int nNormals) {
    std::mt19937 g(5);
    std::uniform_real_distribution<double> U(0, 1);
    vsi_problem *p = paperProblem();
    for (int i = 0; i < 22; ++i) {
        const double u = 2 * M_PI * U(g), v = std::asin(-0.95 + 1.9 * U(g));
        const double x[3] = {kA * std::cos(u) * std::cos(v), kB * std::sin(u) * std::cos(v), kC * std::sin(v)};
        vsi_add_point(p, x, nullptr);
    }
    for (int i = 0; i < nNormals; ++i) {
        const double u = 2 * M_PI * U(g), v = std::asin(-0.9 + 1.8 * U(g));
        const Vec3 q(kA * std::cos(u) * std::cos(v), kB * std::sin(u) * std::cos(v), kC * std::sin(v));
        Vec3 n(q[0] / (kA * kA), q[1] / (kB * kB), q[2] / (kC * kC));
        n.normalize();
        const Vec3 O = q + 3 * n;
        const double o[3] = {O[0], O[1], O[2]}, d[3] = {-n[0], -n[1], -n[2]}, l[3] = {n[0], n[1], n[2]};
        vsi_add_specular(p, o, d, l, nullptr);
    }
    vsi_set_param(p, VSI_PARAM_RESOLUTION, 64);
    return p;
}

double ellipsoidRms(const FloatGrid &phi) {
    const double h = phi.voxelSize()[0];
    openvdb::BBoxd box(Vec3(-5), Vec3(5));
    double s2 = 0;
    int n = 0;
    for (int i = 0; i < 800; ++i) {
        const double t = i * 2.39996322973, z = -1 + 2 * (i + 0.5) / 800.0;
        const Vec3 d(std::sqrt(1 - z * z) * std::cos(t), std::sqrt(1 - z * z) * std::sin(t), z);
        RayHit hit = firstCrossing(phi, 3 * d, -d, box);
        if (!hit.hit) return 1e9;
        const double e = ellipsoidDistance(hit.position) / h;
        s2 += e * e;
        ++n;
    }
    return std::sqrt(s2 / n);
}

} // namespace

// The paper's claim: points and normals reconstruct better than the points
// alone, and the constraints hold. Measured at 64 across with the defaults
// (alpha 0.1, balls of 3 voxels; the 4000-iteration cap, still inflating):
// RMS 1.02 voxel with the normals against 1.23 without (ratio 0.83; asserted
// < 0.85, thin); normals: 25/25 rays hit, angle error mean 2.57, max 4.91
// (issue 2's bounds were 2 and 5: the mean no longer meets 2,
// docs/method.md says why).
TEST(Flow, NormalsImproveOnPointsAlone) {
    double rms[2];
    for (int withNormals = 0; withNormals < 2; ++withNormals) {
        vsi_problem *p = ellipsoidProblem(withNormals ? 25 : 0);
        vsi_result *r = nullptr;
        ASSERT_EQ(vsi_solve(p, nullptr, nullptr, &r), VSI_OK) << vsi_last_error();
        vsi_summary s;
        vsi_result_summary(r, &s);
        rms[withNormals] = ellipsoidRms(*r->grid);
        EXPECT_LT(s.max_point_residual_voxels, 0.5);
        if (withNormals) {
            RecordProperty("mean_angle", std::to_string(s.mean_angle_deg));
            RecordProperty("max_angle", std::to_string(s.max_angle_deg));
            RecordProperty("iterations", std::to_string(s.iterations));
            RecordProperty("stop", std::to_string(int(s.stop_reason)));
            EXPECT_EQ(s.rays_hit, 25);
            // 2.57 measured (1.99 when the step was 11 times shorter: the
            // same 4000 iterations then stopped at 1/11 of the flow time;
            // the fixed-volume flow keeps inflating the surface,
            // docs/method.md). Asserted as measured.
            EXPECT_LT(s.mean_angle_deg, 2.8);
            EXPECT_LT(s.max_angle_deg, 5.0);
        }
        vsi_result_free(r);
        vsi_problem_free(p);
    }
    RecordProperty("rms_points_only", std::to_string(rms[0]));
    RecordProperty("rms_points_normals", std::to_string(rms[1]));
    EXPECT_LT(rms[1], 0.85 * rms[0]);
}

namespace {
double unitSphere(double x, double y, double z, void *) { return std::sqrt(x * x + y * y + z * z) - 1.0; }

struct OctantResult {
    double meanAngle = 0, maxAngle = 0, rmsSurface = 0;
};

// 15 points on 1/8 of the unit sphere, 300 iterations of the flow from the
// sphere through them, with the given point term; angles between the
// surface normal at each point and the true normal, and the surface error
// over the octant, in voxels.
OctantResult octant(int pointTerm) {
    vsi_problem *p = paperProblem();
    std::vector<Vec3> pts;
    const int n = 4;
    for (int i = 0; i <= n; ++i)
        for (int j = 0; j <= n - i; ++j) {
            Vec3 q(i + 0.15, j + 0.15, n - i - j + 0.15);
            q.normalize();
            pts.push_back(q);
            const double x[3] = {q[0], q[1], q[2]};
            vsi_add_point(p, x, nullptr);
        }
    const double mn[3] = {-0.3, -0.3, -0.3}, mx[3] = {1.3, 1.3, 1.3};
    vsi_set_domain(p, mn, mx);
    vsi_set_init_function(p, unitSphere, nullptr);
    // The sphere runs out of this domain: an open surface, area alone (the
    // automatic choice until 2026-12-18).
    vsi_set_param(p, VSI_PARAM_SMOOTHING, VSI_SMOOTH_AREA);
    vsi_set_param(p, VSI_PARAM_RESOLUTION, 64);
    vsi_set_param(p, VSI_PARAM_MAX_ITERATIONS, 100000);
    vsi_set_param(p, VSI_PARAM_TOLERANCE, 0);
    vsi_set_param(p, VSI_PARAM_POINT_TERM, pointTerm);
    // Every variant flows for the same time T (their time steps differ):
    // T = 300 steps of 0.8 h^2 / (6 * 1.1), h = 1.6/64.
    double T = 300 * 0.8 * (1.6 / 64) * (1.6 / 64) / (6 * 1.1);
    auto untilT = [](const vsi_progress *pr, void *u) -> int {
        return pr->stage == VSI_STAGE_FLOW && pr->time >= *static_cast<double *>(u);
    };
    vsi_result *r = nullptr;
    OctantResult o;
    EXPECT_EQ(vsi_solve(p, untilT, &T, &r), VSI_OK) << vsi_last_error();
    if (!r) return o;
    const double h = r->grid->voxelSize()[0];
    for (const Vec3 &q : pts) {
        Vec3 g = gradient(*r->grid, q);
        g.normalize();
        const double a = std::acos(std::min(1.0, g.dot(q))) * 180 / M_PI;
        o.meanAngle += a / pts.size();
        o.maxAngle = std::max(o.maxAngle, a);
    }
    openvdb::BBoxd box(Vec3(-0.3), Vec3(1.3));
    double s2 = 0;
    int cnt = 0;
    for (int i = 0; i < 200; ++i) {
        const double u = (i % 20 + 0.5) / 20 * M_PI / 2, v = (i / 20 + 0.5) / 10 * M_PI / 2;
        const Vec3 d(std::cos(u) * std::sin(v), std::sin(u) * std::sin(v), std::cos(v));
        RayHit hit = firstCrossing(*r->grid, 1.29 * d, -d, box);
        if (!hit.hit) continue;
        const double e = (hit.position.length() - 1) / h;
        s2 += e * e;
        ++cnt;
    }
    o.rmsSurface = cnt ? std::sqrt(s2 / cnt) : 1e9;
    vsi_result_free(r);
    vsi_problem_free(p);
    return o;
}
} // namespace

// The paper's Fig. 3: Zhao's distance term (8) against the point term (10)
// on an octant, 300 iterations from the same start (the sphere through the
// points). Measured (64 across, alpha 0.1): normal deviation at the points,
// mean (deg), and surface RMS (voxels):
//   (8) Zhao  0.154 / 0.372   sample (default)  0.183 / 0.158   kernel 0.181 / 0.151
//   (11) as written  11.3
// (at equal flow time T. Until 2026-12-18 the band rebuild's pruning made
// the box's corner at the origin, inside the sphere, outside: a wall there
// that (8) felt most: 0.37, 0.21, 0.20 deg; docs/method.md, "Signs where
// the box cuts the surface".)
// The paper's claim, (10) tilts the normals less than (8), does not hold
// here: the normals at the points are as good with (8); (10)'s regularisations
// place the surface 2.4x closer; (11) as written is far worse than (8) (its
// pinning makes a kink at each point). Asserted as measured, with margins.
TEST(Flow, Fig3PointTermAgainstZhao) {
    const OctantResult zhao = octant(VSI_POINT_ZHAO), sample = octant(VSI_POINT_SAMPLE);
    const OctantResult kernel = octant(VSI_POINT_KERNEL), paper = octant(VSI_POINT_PAPER);
    RecordProperty("zhao_mean_angle", std::to_string(zhao.meanAngle));
    RecordProperty("sample_mean_angle", std::to_string(sample.meanAngle));
    RecordProperty("kernel_mean_angle", std::to_string(kernel.meanAngle));
    RecordProperty("paper_mean_angle", std::to_string(paper.meanAngle));
    RecordProperty("zhao_rms", std::to_string(zhao.rmsSurface));
    RecordProperty("sample_rms", std::to_string(sample.rmsSurface));
    RecordProperty("kernel_rms", std::to_string(kernel.rmsSurface));
    EXPECT_LT(sample.meanAngle, 0.3);
    EXPECT_LT(kernel.meanAngle, 0.3);
    EXPECT_LT(zhao.meanAngle, 0.3);
    EXPECT_LT(sample.rmsSurface, 0.6 * zhao.rmsSurface);
    EXPECT_LT(kernel.rmsSurface, 0.6 * zhao.rmsSurface);
    EXPECT_GT(paper.meanAngle, 3.0 * zhao.meanAngle);
}

// A deliberately unstable time step (cfl 60: sixty times the explicit
// limit) is caught within a few iterations and reported, and the last good
// state comes back, finite. (NaN alone would not show it: the band rebuild
// resets the growing checkerboard, so the run only jitters; the fault test
// is the front moving more than two voxels in one step.)
TEST(Flow, UnstableStepIsCaught) {
    vsi_problem *p = pointsProblem(spherePoints(20, 1.0, 3));
    vsi_set_param(p, VSI_PARAM_RESOLUTION, 40);
    vsi_set_param(p, VSI_PARAM_INIT, VSI_INIT_SPHERE);
    vsi_set_param(p, VSI_PARAM_CFL, 60);
    vsi_set_param(p, VSI_PARAM_MAX_ITERATIONS, 200);
    vsi_result *r = nullptr;
    EXPECT_EQ(vsi_solve(p, nullptr, nullptr, &r), VSI_ERR_NUMERICAL);
    EXPECT_NE(std::string(vsi_last_error()).find("unstable"), std::string::npos) << vsi_last_error();
    ASSERT_NE(r, nullptr);
    vsi_summary s;
    vsi_result_summary(r, &s);
    EXPECT_EQ(s.stop_reason, VSI_STOP_FAULT);
    EXPECT_LT(s.iterations, 10);
    EXPECT_NE(std::string(s.fault).find("unstable"), std::string::npos);
    EXPECT_GT(s.active_voxels, 0u);
    for (auto it = r->grid->tree().cbeginValueOn(); it; ++it) ASSERT_TRUE(std::isfinite(*it));
    vsi_result_free(r);
    vsi_problem_free(p);
}

namespace {
struct SparseRun {
    double rms = 0, maxP = 0, volume = 0;
};
SparseRun sparseRun(int smoothing, double convect) {
    vsi_problem *p = pointsProblem(spherePoints(30, 1.0, 7));
    vsi_set_param(p, VSI_PARAM_RESOLUTION, 64);
    vsi_set_param(p, VSI_PARAM_MAX_ITERATIONS, 400);
    vsi_set_param(p, VSI_PARAM_SMOOTHING, smoothing);
    vsi_set_param(p, VSI_PARAM_CONVECT, convect);
    vsi_result *r = nullptr;
    SparseRun o;
    EXPECT_EQ(vsi_solve(p, nullptr, nullptr, &r), VSI_OK) << vsi_last_error();
    if (!r) return o;
    double mx;
    sphereError(*r->grid, 1.0, o.rms, mx);
    o.maxP = r->summary.max_point_residual_voxels;
    o.volume = r->summary.volume;
    vsi_result_free(r);
    vsi_problem_free(p);
    return o;
}
} // namespace

// Area at fixed volume against area, on a closed shape (30 points on the
// sphere, Zhao's start, 400 iterations, 64 across). Measured RMS: 1.98
// voxels at fixed volume, 2.35 with area alone (it shrinks between the
// points). The passive convection (16), c = 0.2, moves the start inwards
// and keeps the points on it (measured: max |phi(y)| 0.10 voxel, RMS 3.40).
TEST(Flow, FixedVolumeAndConvection) {
    const SparseRun vol = sparseRun(VSI_SMOOTH_VOLUME, 0), area = sparseRun(VSI_SMOOTH_AREA, 0);
    const SparseRun conv = sparseRun(VSI_SMOOTH_VOLUME, 0.2);
    RecordProperty("rms_volume", std::to_string(vol.rms));
    RecordProperty("rms_area", std::to_string(area.rms));
    RecordProperty("rms_convected", std::to_string(conv.rms));
    EXPECT_LT(vol.rms, 0.95 * area.rms);
    EXPECT_LT(area.volume, vol.volume);
    EXPECT_LT(conv.maxP, 0.5);
    EXPECT_LT(conv.volume, 0.97 * vol.volume);
}

namespace {
// The distance between two zero sets around the origin, in voxels: along
// 400 rays from 3 units out (a Fibonacci sphere of directions), the first
// crossings' gap, mean and largest; 1e9 (and a failure) if a ray misses.
struct RayGap {
    double mean = 0, max = 0;
};
RayGap gapAlongRays(const FloatGrid &g0, const FloatGrid &g1) {
    const double h = g0.voxelSize()[0];
    openvdb::BBoxd box(Vec3(-4), Vec3(4));
    RayGap r;
    for (int i = 0; i < 400; ++i) {
        const double t = i * 2.39996322973, z = -1 + 2 * (i + 0.5) / 400.0;
        const Vec3 d(std::sqrt(1 - z * z) * std::cos(t), std::sqrt(1 - z * z) * std::sin(t), z);
        RayHit a = firstCrossing(g0, 3 * d, -d, box), b = firstCrossing(g1, 3 * d, -d, box);
        if (!(a.hit && b.hit)) {
            ADD_FAILURE() << "ray " << i << " misses a surface";
            return RayGap{1e9, 1e9};
        }
        const double e = std::fabs(a.t - b.t) / h;
        r.mean += e / 400;
        r.max = std::max(r.max, e);
    }
    return r;
}

// A fixed-length run of the flow (no coarse levels, no stop rule) with up
// to `stages` stages; the problem is freed. grid is null if the solve failed.
struct FixedRun {
    FloatGrid::Ptr grid;
    vsi_summary s{};
    double time = 0; // flow time reached
};
FixedRun runFixed(vsi_problem *p, int iterations, int stages) {
    vsi_set_param(p, VSI_PARAM_COARSE_RESOLUTION, 0);
    vsi_set_param(p, VSI_PARAM_TOLERANCE, 0);
    vsi_set_param(p, VSI_PARAM_MAX_ITERATIONS, iterations);
    vsi_set_param(p, VSI_PARAM_MAX_STAGES, stages);
    FixedRun out;
    vsi_result *r = nullptr;
    if (vsi_solve(p, nullptr, nullptr, &r) != VSI_OK) {
        ADD_FAILURE() << "stages " << stages << ": " << vsi_last_error();
    } else {
        vsi_result_summary(r, &out.s);
        out.grid = r->grid;
        out.time = r->energies.back().time;
    }
    vsi_result_free(r);
    vsi_problem_free(p);
    return out;
}
} // namespace

// Super-steps (VSI_PARAM_MAX_STAGES): the multi-stage iteration (RKL1, the
// preconditioned flow: the normal and point terms in every stage at their
// mobility) rests where the explicit flow rests. 30 points on the unit
// sphere, the sphere start, 40 across: the explicit flow for 5000
// iterations (flow time 36) against up to 8 stages for 150 iterations
// (flow time 37: with the point term's mobility a stage is as long as a
// bulk step; 9.1 when the term's decay rate limited the stages), both long
// past their transients; the zero sets compared along 400 rays. Measured:
// mean 0.049, max 0.22 voxel (0.017 and 0.067 before the preconditioning;
// the explicit rest carries the exact point update's splitting); points
// held.
TEST(Flow, SuperStepsRestWhereTheExplicitFlowRests) {
    FloatGrid::Ptr g[2];
    int iterations[2] = {5000, 150}, stages[2] = {1, 8};
    for (int k = 0; k < 2; ++k) {
        vsi_problem *p = pointsProblem(spherePoints(30, 1.0, 7));
        vsi_set_param(p, VSI_PARAM_RESOLUTION, 40);
        vsi_set_param(p, VSI_PARAM_INIT, VSI_INIT_SPHERE);
        const FixedRun run = runFixed(p, iterations[k], stages[k]);
        ASSERT_TRUE(run.grid);
        EXPECT_LT(run.s.max_point_residual_voxels, 0.5) << "stages " << stages[k];
        g[k] = run.grid;
        RecordProperty(k ? "time_stages" : "time_explicit", std::to_string(run.time));
    }
    const RayGap gap = gapAlongRays(*g[0], *g[1]);
    RecordProperty("mean_voxels", std::to_string(gap.mean));
    RecordProperty("max_voxels", std::to_string(gap.max));
    EXPECT_LT(gap.mean, 0.1);
    EXPECT_LT(gap.max, 0.3);
}

// Super-steps with normals (the preconditioned flow: the normal term in
// every stage at its mobility, so that a stage is as long as a bulk step):
// the ellipsoid's 22 points and 25 highlights, area smoothing (a closed
// surface held by its points has a rest, which the fixed-volume flow's
// inflation does not), Zhao's start, 40 across. The explicit flow for 6000
// iterations against up to 8 stages for 300: both at rest (12000 and 600
// iterations give the same grids), the super-steps over 1.77 times the
// explicit flow time. The rests differ by the explicit step's splitting
// (the normal term Strang-split, the point term's exact update after the
// bulk step, docs/method.md): measured 0.084 voxel mean, 0.47 max along
// 400 rays, and the unsplit rest meets the highlights better (angle error
// 5.75/12.4 deg mean/max against 7.19/14.7).
TEST(Flow, SuperStepsWithNormalsRestWhereTheExplicitFlowRests) {
    FloatGrid::Ptr g[2];
    double time[2], angle[2];
    int iterations[2] = {6000, 300}, stages[2] = {1, 8};
    for (int k = 0; k < 2; ++k) {
        vsi_problem *p = ellipsoidProblem(25);
        vsi_set_param(p, VSI_PARAM_RESOLUTION, 40);
        vsi_set_param(p, VSI_PARAM_SMOOTHING, VSI_SMOOTH_AREA);
        const FixedRun run = runFixed(p, iterations[k], stages[k]);
        ASSERT_TRUE(run.grid);
        EXPECT_EQ(run.s.rays_hit, 25) << "stages " << stages[k];
        EXPECT_LT(run.s.max_point_residual_voxels, 0.5) << "stages " << stages[k];
        RecordProperty(k ? "angle_stages" : "angle_explicit",
                       std::to_string(run.s.mean_angle_deg) + "/" + std::to_string(run.s.max_angle_deg));
        angle[k] = run.s.mean_angle_deg;
        g[k] = run.grid;
        time[k] = run.time;
    }
    const RayGap gap = gapAlongRays(*g[0], *g[1]);
    RecordProperty("mean_voxels", std::to_string(gap.mean));
    RecordProperty("max_voxels", std::to_string(gap.max));
    RecordProperty("time_ratio", std::to_string(time[1] / time[0]));
    EXPECT_GT(time[1], time[0]);
    EXPECT_LT(angle[1], angle[0]);
    EXPECT_LT(gap.mean, 0.15);
    EXPECT_LT(gap.max, 0.7);
}

// The point supports' mask: every voxel of every kernel is in it, and the
// voxels next to the supports are not (kernels straddling leaf boundaries,
// negative coordinates; a mask with a leaf listed twice once hid voxels
// from the flow's motion check).
TEST(Flow, PointMaskHoldsTheSupports) {
    std::vector<PointKernel> ks;
    const double h = 0.1;
    for (const Vec3 &y : {Vec3(0.0, 0.0, 0.0), Vec3(-0.75, 0.41, 0.8), Vec3(0.79, -0.8, -0.05)})
        ks.push_back(pointKernel(y, 1.5 * h, h));
    const PointMask m = pointMask(ks);
    std::set<std::tuple<int, int, int>> in;
    for (const PointKernel &k : ks)
        for (const Coord &c : k.ijk) in.insert({c.x(), c.y(), c.z()});
    auto has = [&](const Coord &c) {
        const uint64_t *w = m.find(Coord(c.x() & ~7, c.y() & ~7, c.z() & ~7));
        const unsigned off = unsigned(((c.x() & 7) << 6) | ((c.y() & 7) << 3) | (c.z() & 7));
        return w && (w[off >> 6] >> (off & 63) & 1);
    };
    size_t hits = 0, outside = 0;
    for (int i = -20; i <= 20; ++i)
        for (int j = -20; j <= 20; ++j)
            for (int k = -20; k <= 20; ++k) {
                const bool want = in.count({i, j, k}) > 0;
                EXPECT_EQ(has(Coord(i, j, k)), want) << i << " " << j << " " << k;
                (want ? hits : outside) += 1;
            }
    EXPECT_EQ(hits, in.size());
    EXPECT_GT(outside, 0u);
    for (size_t a = 1; a < m.leaves.size(); ++a) EXPECT_LT(m.leaves[a - 1].first, m.leaves[a].first);
}

// ---- The bending model (narrowband/bending.hpp; docs/method.md, "Bending model")
#include "narrowband/bending.hpp"
#include <tbb/global_control.h>

namespace {

BendingParams bendingParams(double h, double R) {
    BendingParams bp;
    bp.h = h;
    const int n = int(std::ceil(2 * R / h));
    bp.interior = CoordBBox(Coord(-n), Coord(n));
    bp.rebuild.halfWidth = 4;
    bp.rebuild.box = bp.interior.expandBy(2);
    bp.worldBox = openvdb::BBoxd(Vec3(-n * h), Vec3(n * h));
    bp.L = 2 * n * h;
    return bp;
}

FloatGrid::Ptr bendSphere(double R0, double h, int n) {
    return sampleFunction([R0](const Vec3 &x) { return sphereSdf(x, Vec3(0.0), R0); }, h, 4,
                          CoordBBox(Coord(-n - 2), Coord(n + 2)));
}

} // namespace

// A sphere is a rest state of the bending energy at every radius (its
// distance function is biharmonic): with no data it stays put.
TEST(Bending, SphereStaysPutAtTwoRadii) {
    for (double R : {0.6, 1.2}) {
        const double h = 0.05;
        BendingParams bp = bendingParams(h, R);
        bp.maxIterations = 12;
        // Steps as long as 1024 (the Jacobi CG's old cap): with no data the
        // radius is a null direction of the stationary problem, and at the
        // default 1e8 one long step moves it by 0.25 (R = 12 voxels) and 0.7
        // voxel (24) before the loop stops; the energy's rest is what this
        // measures (docs/method.md, "Two-level preconditioner").
        bp.rhoMax = 1024;
        FloatGrid::Ptr phi = bendSphere(R, h, bp.interior.max().x());
        nb::bendingFlow(*phi, bp, {}, {}, nullptr);
        double rms, mx;
        sphereError(*phi, R, rms, mx);
        RecordProperty(R < 1 ? "drift_small_rms" : "drift_large_rms", std::to_string(rms));
        // Measured 0.0085 (R = 12 voxels) and 0.0089 (24 voxels) after 12
        // steps with the thin-plate energy; 0.14 and 0.18 with the squared
        // Laplacian, whose band-edge terms drove the drift (docs/method.md,
        // "Thin-plate energy"). The issue asks 0.1.
        EXPECT_LT(rms, 0.1) << "R = " << R;
        // The radius itself stays (scale invariance): the mean of |x| - phi
        // near the zero set, measured +0.016 and +0.010 voxel (-0.10 and
        // -0.06 with the squared Laplacian).
        double sum = 0;
        int cnt = 0;
        for (auto v = phi->cbeginValueOn(); v; ++v)
            if (std::fabs(*v) < h) {
                sum += phi->indexToWorld(v.getCoord()).length() - *v - R;
                ++cnt;
            }
        ASSERT_GT(cnt, 0);
        RecordProperty(R < 1 ? "radius_small_mean" : "radius_large_mean", std::to_string(sum / cnt / h));
        EXPECT_LT(std::fabs(sum / cnt / h), 0.05) << "R = " << R;
    }
}

// Points on a sphere, from a larger sphere: the result is the sphere.
TEST(Bending, PointsOnASphereGiveTheSphere) {
    const double R = 1, h = 1.0 / 16;
    BendingParams bp = bendingParams(h, R);
    bp.maxIterations = 60;
    FloatGrid::Ptr phi = bendSphere(1.12, h, bp.interior.max().x());
    const std::vector<Vec3> pts = spherePoints(30, R, 7);
    BendingStats st = nb::bendingFlow(*phi, bp, pts, {}, nullptr);
    double rms, mx;
    sphereError(*phi, R, rms, mx);
    RecordProperty("rms_voxels", std::to_string(rms));
    RecordProperty("iterations", std::to_string(st.iterations));
    EXPECT_LT(rms, 0.1); // measured 0.0082 voxel after 19 steps
    EXPECT_TRUE(st.converged) << st.iterations << " steps";
    for (const Vec3 &y : pts) EXPECT_LT(std::fabs(sample(*phi, y)) / h, 0.25);
}

// A refused jump to the longest step costs one solve (docs/method.md,
// "Outer loop"): points held so weakly that the first step moves the zero
// set 0.024 voxel, a sphere 3 voxels outside them. The step jumps to
// 1e8, where the whole way to the points is too far for the band and is
// refused; the next step is the one the gradual rule would have taken
// (64x), not a cascade of quarters from 1e8 (about 7 refused solves).
TEST(Bending, RefusedJumpFallsBackToTheGradualStep) {
    const double R = 1, h = 1.0 / 16;
    BendingParams bp = bendingParams(h, R);
    bp.maxIterations = 30;
    bp.lambdaP = 1e-5;
    FloatGrid::Ptr phi = bendSphere(R + 3 * h, h, bp.interior.max().x());
    const std::vector<Vec3> pts = spherePoints(30, R, 7);
    std::vector<double> rho;
    const BendingStats st =
        nb::bendingFlow(*phi, bp, pts, {}, [&](const nb::BendingProgress &g) {
            rho.push_back(g.rho);
            return true;
        });
    const int refused = st.iterations - int(rho.size());
    RecordProperty("refused", std::to_string(refused));
    RecordProperty("iterations", std::to_string(st.iterations));
    ASSERT_GE(rho.size(), 2u);
    EXPECT_GE(refused, 1); // the jump was tried (measured: 1)
    EXPECT_LE(refused, 2);
    EXPECT_EQ(rho[1], 64 * rho[0]); // measured: 4, then 256
    EXPECT_TRUE(st.converged) << st.iterations << " steps";
    double rms, mx;
    sphereError(*phi, R, rms, mx);
    RecordProperty("rms_voxels", std::to_string(rms));
    EXPECT_LT(rms, 0.25);
}

// Inexact solves while the zero set moves (docs/method.md, "Solve"): the
// tolerance loosened with the last step's motion takes fewer CG iterations
// and comes to the same rest. Measured on this scene: 48% fewer (1363 ->
// 711 since the jump to the longest step; 45% before), the same sphere
// within 1e-4 voxel.
TEST(Bending, InexactStepsWhileMovingRestWhereExactOnesDo) {
    const double R = 1, h = 1.0 / 16;
    const std::vector<Vec3> pts = spherePoints(30, R, 7);
    long cg[2];
    double rms[2];
    for (int k = 0; k < 2; ++k) {
        BendingParams bp = bendingParams(h, R);
        bp.maxIterations = 60;
        if (k == 0) bp.cgTolMotion = 0; // every solve at cgTol
        FloatGrid::Ptr phi = bendSphere(1.12, h, bp.interior.max().x());
        BendingStats st = nb::bendingFlow(*phi, bp, pts, {}, nullptr);
        EXPECT_TRUE(st.converged) << k;
        double mx;
        sphereError(*phi, R, rms[k], mx);
        cg[k] = st.cgIterations;
    }
    RecordProperty("cg_exact", std::to_string(cg[0]));
    RecordProperty("cg_inexact", std::to_string(cg[1]));
    EXPECT_LT(cg[1], 0.8 * cg[0]);
    EXPECT_LT(std::fabs(rms[1] - rms[0]), 0.005);
}

// The two-level preconditioner (docs/method.md, "Two-level preconditioner"):
// a solve's CG iterations do not grow with the step length rho, and the
// long steps converge the loop. Jacobi alone needs several times more at
// the long steps (measured: 86 iterations a solve at rho = 1e8 against
// Jacobi's 253 at the longest step it reaches in 8 steps).
TEST(Bending, TwoLevelSolvesDoNotSlowWithTheStep) {
    const double R = 1, h = 1.0 / 16;
    const std::vector<Vec3> pts = spherePoints(30, R, 7);
    int atShort[2] = {0, 0}, atLong[2] = {0, 0};
    double rhoLong[2] = {0, 0};
    BendingStats st[2];
    for (int k = 0; k < 2; ++k) {
        BendingParams bp = bendingParams(h, R);
        bp.maxIterations = k == 0 ? 60 : 8;
        bp.coarseSpacing = k == 0 ? 4 : 0;
        bp.cgTolMotion = 0; // every solve to the same tolerance: counts comparable
        FloatGrid::Ptr phi = bendSphere(1.12, h, bp.interior.max().x());
        st[k] = nb::bendingFlow(*phi, bp, pts, {}, [&](const nb::BendingProgress &g) {
            if (g.iteration == 0) atShort[k] = g.cgIterations;
            if (g.rho >= rhoLong[k]) {
                rhoLong[k] = g.rho;
                atLong[k] = std::max(atLong[k], g.cgIterations);
            }
            return true;
        });
    }
    RecordProperty("two_level_short", std::to_string(atShort[0]));
    RecordProperty("two_level_long", std::to_string(atLong[0]));
    RecordProperty("jacobi_short", std::to_string(atShort[1]));
    RecordProperty("jacobi_long", std::to_string(atLong[1]));
    RecordProperty("jacobi_long_rho", std::to_string(rhoLong[1]));
    EXPECT_GE(rhoLong[0], 1e8);
    EXPECT_LE(atLong[0], 2 * atShort[0] + 20) << "two-level CG grew with rho";
    EXPECT_GT(atLong[1], 2 * atLong[0]) << "Jacobi at rho " << rhoLong[1];
    EXPECT_TRUE(st[0].converged) << st[0].iterations << " steps";
}

namespace {

// The same active voxels with the same values, bit for bit.
void expectSameGrid(const FloatGrid &a, const FloatGrid &b) {
    ASSERT_EQ(a.activeVoxelCount(), b.activeVoxelCount());
    auto acc = b.getConstAccessor();
    size_t diff = 0;
    for (auto it = a.cbeginValueOn(); it; ++it)
        if (*it != acc.getValue(it.getCoord())) ++diff;
    EXPECT_EQ(diff, 0u);
}

} // namespace

// 1 and 2 threads give the same grid, bit for bit.
TEST(Bending, ThreadCountIndependent) {
    const double R = 1, h = 1.0 / 12;
    FloatGrid::Ptr out[2];
    for (int t = 0; t < 2; ++t) {
        tbb::global_control gc(tbb::global_control::max_allowed_parallelism, size_t(t + 1));
        BendingParams bp = bendingParams(h, R);
        bp.maxIterations = 8;
        out[t] = bendSphere(1.1, h, bp.interior.max().x());
        nb::bendingFlow(*out[t], bp, spherePoints(20, R, 3), {}, nullptr);
    }
    expectSameGrid(*out[0], *out[1]);
}


namespace {

// |phi - sdf| (voxels) over the interior's voxels within a voxel of the
// zero set whose x and y lie within `xy` of the axis: RMS and max.
template <typename F>
void sheetError(const FloatGrid &phi, const CoordBBox &interior, F sdf, double xy, double &rms,
                double &mx) {
    const double h = phi.voxelSize()[0];
    double s2 = 0;
    int n = 0;
    mx = 0;
    for (auto v = phi.cbeginValueOn(); v; ++v) {
        if (!interior.isInside(v.getCoord()) || std::fabs(*v) >= h) continue;
        const Vec3 x = phi.indexToWorld(v.getCoord());
        if (std::fabs(x.x()) > xy || std::fabs(x.y()) > xy) continue;
        const double e = std::fabs(*v - sdf(x)) / h;
        s2 += e * e;
        mx = std::max(mx, e);
        ++n;
    }
    ASSERT_GT(n, 0);
    rms = std::sqrt(s2 / n);
}

// A box of 2n x 2n x 2m voxels (x, y within n h of the axis) with the
// other models' ghost layer, 2 voxels.
BendingParams sheetParams(double h, int n, int m) {
    BendingParams bp;
    bp.h = h;
    bp.interior = CoordBBox(Coord(-n, -n, -m), Coord(n, n, m));
    bp.rebuild.halfWidth = 4;
    bp.rebuild.box = bp.interior.expandBy(2);
    bp.worldBox = openvdb::BBoxd(Vec3(-n * h, -n * h, -m * h), Vec3(n * h, n * h, m * h));
    bp.L = 2 * n * h;
    return bp;
}

} // namespace

// The coarse space's assembly runs its chunks of rows in parallel
// (docs/method.md, "Two-level preconditioner"): on a sheet 80 voxels
// across its band holds four or five chunks, enough for both threads to add
// into A_c at once.
TEST(Bending, ThreadCountIndependentOnAWideSheet) {
    const double h = 1.0 / 16;
    const Vec3 N = Vec3(0.35, -0.25, 1).unit();
    std::vector<Vec3> pts;
    for (double x : {-2.0, 0.0, 2.0})
        for (double y : {-2.0, 0.0, 2.0})
            pts.emplace_back(x, y, (0.3 * std::sin(x + y) - N.x() * x - N.y() * y) / N.z());
    FloatGrid::Ptr out[2];
    for (int t = 0; t < 2; ++t) {
        tbb::global_control gc(tbb::global_control::max_allowed_parallelism, size_t(t + 1));
        BendingParams bp = sheetParams(h, 40, 16);
        bp.maxIterations = 3;
        out[t] = sampleFunction([N](const Vec3 &x) { return N.dot(x) - 0.03; }, h, 4,
                                bp.rebuild.box);
        nb::bendingFlow(*out[t], bp, pts, {}, nullptr);
    }
    expectSameGrid(*out[0], *out[1]);
}

// The domain's faces are free edges (docs/method.md, "Free faces"): a
// tilted plane through points, cut by four faces, is a rest state, at the
// faces too. With the zero-flux ghost of the other models it bent to meet
// the faces square (2.4 voxels there, still moving after 40 steps).
TEST(Bending, TiltedPlaneCutByTheFacesStaysPut) {
    const double h = 1.0 / 16;
    BendingParams bp = sheetParams(h, 12, 12);
    bp.maxIterations = 40;
    const Vec3 N = Vec3(0.35, -0.25, 1).unit();
    auto plane = [N](const Vec3 &x) { return N.dot(x) - 0.05; };
    std::vector<Vec3> pts;
    for (double x : {-0.5, 0.0, 0.5})
        for (double y : {-0.5, 0.0, 0.5})
            pts.emplace_back(x, y, (0.05 - N.x() * x - N.y() * y) / N.z());
    FloatGrid::Ptr phi = sampleFunction(plane, h, 4, bp.rebuild.box);
    const BendingStats st = nb::bendingFlow(*phi, bp, pts, {}, nullptr);
    double rms = 0, mx = 0;
    sheetError(*phi, bp.interior, plane, 1.0, rms, mx);
    RecordProperty("rms_voxels", std::to_string(rms));
    RecordProperty("max_voxels", std::to_string(mx));
    RecordProperty("iterations", std::to_string(st.iterations));
    EXPECT_LT(mx, 0.1); // measured 0 (an exact rest state); 1.71 with the zero-flux ghost
    EXPECT_TRUE(st.converged) << st.iterations << " steps";
}

// A curved sheet the faces cut obliquely (a cap of the sphere of radius
// 1.6 about (0, 0, -1.2), 20 points on it), from the sphere 0.8 voxel
// larger: it comes to rest on the cap, and stops.
TEST(Bending, CurvedSheetCutByTheFacesComesToRest) {
    const double h = 1.0 / 16, R = 1.6;
    const Vec3 c(0, 0, -1.2);
    BendingParams bp = sheetParams(h, 12, 12);
    bp.maxIterations = 60;
    auto cap = [c, R](const Vec3 &x) { return sphereSdf(x, c, R); };
    std::mt19937 g(5);
    std::uniform_real_distribution<double> U(-0.6, 0.6);
    std::vector<Vec3> pts;
    for (int i = 0; i < 20; ++i) {
        const double x = U(g), y = U(g);
        pts.emplace_back(x, y, c.z() + std::sqrt(R * R - x * x - y * y));
    }
    FloatGrid::Ptr phi = sampleFunction(
        [c, R](const Vec3 &x) { return sphereSdf(x, c, R + 0.05); }, h, 4, bp.rebuild.box);
    const BendingStats st = nb::bendingFlow(*phi, bp, pts, {}, nullptr);
    double rms = 0, mx = 0, rmsAll = 0, mxAll = 0;
    sheetError(*phi, bp.interior, cap, 0.6, rms, mx);
    sheetError(*phi, bp.interior, cap, 1.0, rmsAll, mxAll);
    RecordProperty("rms_voxels", std::to_string(rms));
    RecordProperty("max_voxels", std::to_string(mx));
    RecordProperty("rms_voxels_to_faces", std::to_string(rmsAll));
    RecordProperty("iterations", std::to_string(st.iterations));
    // Measured 0.093 voxel within the points' square and 0.38 out to the
    // faces (the free edges go on flatter than the sphere: no data there),
    // converged after 12 steps; with the zero-flux ghost 0.17 and 0.64.
    EXPECT_LT(rms, 0.13);
    EXPECT_LT(rmsAll, 0.5);
    EXPECT_TRUE(st.converged) << st.iterations << " steps";
}

// The same cap through the coarse-to-fine solve (levels 40 and 80 across):
// a level's start is rebuilt as the bending model's steps rebuild the band,
// the voxels near the faces keeping their values, so the finer level starts
// near its rest (docs/method.md, "A level's start at the free faces").
// Measured: 6 fine steps, RMS 0.32 voxel on the points' square; 13 (0.31)
// with the start rebuilt by the other models' sweep and the sampler's leaf
// fill, 7 with the sampler mended alone (the window example at the same
// levels: 4 against 11).
TEST(Bending, RefinedSheetCutByTheFacesStartsNearItsRest) {
    const double R = 1.6;
    const Vec3 c(0, 0, -1.2);
    vsi_problem *p = vsi_problem_new();
    std::mt19937 g(5);
    std::uniform_real_distribution<double> U(-0.6, 0.6);
    for (int i = 0; i < 20; ++i) {
        const double x = U(g), y = U(g);
        const double q[3] = {x, y, c.z() + std::sqrt(R * R - x * x - y * y)};
        vsi_add_point(p, q, nullptr);
    }
    const double lo[3] = {-1, -1, -0.7}, hi[3] = {1, 1, 0.7};
    vsi_set_domain(p, lo, hi);
    vsi_set_param(p, VSI_PARAM_RESOLUTION, 80);
    vsi_set_param(p, VSI_PARAM_COARSE_RESOLUTION, 40);
    vsi_set_param(p, VSI_PARAM_INIT, VSI_INIT_PLANE);
    vsi_result *r = nullptr;
    ASSERT_EQ(vsi_solve(p, nullptr, nullptr, &r), VSI_OK) << vsi_last_error();
    vsi_summary s;
    vsi_result_summary(r, &s);
    double e2 = 0;
    int m = 0;
    for (double x = -0.6; x <= 0.6; x += 0.1)
        for (double y = -0.6; y <= 0.6; y += 0.1) {
            const double q[3] = {x, y, c.z() + std::sqrt(R * R - x * x - y * y)};
            double v = 0;
            ASSERT_EQ(vsi_result_sample(r, q, &v), VSI_OK);
            e2 += (v / s.voxel_size) * (v / s.voxel_size);
            ++m;
        }
    const double rms = std::sqrt(e2 / m);
    RecordProperty("fine_iterations", std::to_string(s.iterations));
    RecordProperty("coarse_iterations", std::to_string(s.coarse_iterations));
    RecordProperty("rms_voxels", std::to_string(rms));
    EXPECT_EQ(s.coarse_levels, 1);
    EXPECT_EQ(s.stop_reason, VSI_STOP_CONVERGED);
    EXPECT_LE(s.iterations, 9);
    EXPECT_LT(rms, 0.45);
    vsi_result_free(r);
    vsi_problem_free(p);
}

// Data on the ellipsoid (kA, kB, kC): `points` random points, then `rays`
// normals seen along rays from 0.5 outside (both uniform in direction).
struct EllipsoidData {
    std::vector<Vec3> points;
    std::vector<nb::BendingRay> rays;
};
EllipsoidData ellipsoidData(unsigned seed, int points, int rays) {
    const Vec3 a(kA, kB, kC);
    std::mt19937 g(seed);
    std::normal_distribution<double> N;
    auto onSurface = [&]() {
        Vec3 u(N(g), N(g), N(g));
        u.normalize();
        return Vec3(a.x() * u.x(), a.y() * u.y(), a.z() * u.z());
    };
    EllipsoidData d;
    for (int i = 0; i < points; ++i) d.points.push_back(onSurface());
    for (int i = 0; i < rays; ++i) {
        const Vec3 x = onSurface();
        Vec3 n(x.x() / (a.x() * a.x()), x.y() / (a.y() * a.y()), x.z() / (a.z() * a.z()));
        n.normalize();
        nb::BendingRay r;
        r.origin = x + 0.5 * n;
        r.direction = -n;
        r.N = n;
        d.rays.push_back(r);
    }
    return d;
}

// The bending flow on d from the ellipsoid grown by 5% (its distance is
// 1.05 times the ellipsoid's at x / 1.05), h = 1/20, 60 steps at most:
// the result's RMS distance to the ellipsoid (voxels); `name` labels the
// recorded properties (and the run's statistics in *stats).
double ellipsoidFromData(const EllipsoidData &d, BendingParams bp, const std::string &name,
                         BendingStats *stats = nullptr) {
    bp.maxIterations = 60;
    FloatGrid::Ptr phi = sampleFunction(
        [](const Vec3 &x) { return 1.05 * ellipsoidDistance(x / 1.05); }, bp.h, 4, bp.rebuild.box);
    const BendingStats st = nb::bendingFlow(*phi, bp, d.points, d.rays, nullptr);
    if (stats) *stats = st;
    EXPECT_TRUE(st.converged) << name << ": " << st.iterations;
    const double rms = ellipsoidRms(*phi);
    ::testing::Test::RecordProperty(name + "rms_voxels", std::to_string(rms));
    ::testing::Test::RecordProperty(name + "iterations", std::to_string(st.iterations));
    return rms;
}

/// The ellipsoid from d with one parameter of the bending model at off,
/// its results recorded under offName, then at on: {RMS off, RMS on} (and
/// the two runs' statistics in stats[0], stats[1]).
std::pair<double, double> ellipsoidOffOn(const EllipsoidData &d, double BendingParams::*knob,
                                         double off, double on, const std::string &offName,
                                         BendingStats *stats = nullptr) {
    BendingParams bp = bendingParams(1.0 / 20, 1.0);
    bp.*knob = off;
    const double rmsOff = ellipsoidFromData(d, bp, offName, stats);
    bp.*knob = on;
    return {rmsOff, ellipsoidFromData(d, bp, "", stats ? stats + 1 : nullptr)};
}

// The curvature variation (docs/method.md, "Curvature variation"): the
// ellipsoid from 20 points and 20 normals seen along rays, started 5%
// outside it. The thin plate alone rounds it (the most curved ends pulled
// in, the flat caps pushed out: its energy charges curvature itself);
// with the curvature variation the surface keeps its curvature from datum
// to datum, as the triharmonic spline does.
TEST(Bending, CurvatureVariationKeepsAnEllipsoid) {
    const EllipsoidData d = ellipsoidData(11, 20, 20);
    const auto [thinPlate, rms] =
        ellipsoidOffOn(d, &BendingParams::curvatureVariation, 0, 0.005, "thin_plate_");
    // Measured 0.256 voxel with the thin plate alone, 0.141 with the
    // curvature variation (beta = 0.005, the default), both converged (12 and 10 steps).
    EXPECT_LT(rms, 0.2);
    EXPECT_LT(rms, 0.7 * thinPlate);
}

// The distance term's weight (docs/method.md, "The distance term's
// weight"): from a start near its rest, as a level started from a coarser
// level's, the stiffer weight of a refinement holds the band's normal
// profile, the solves' slowest modes, and comes to the same rest in fewer
// CG iterations. The ellipsoid from 20 points and 20 normals, started 5%
// outside it: measured 867 CG iterations at k_E = 4 and 528 at 16, RMS
// 0.141 and 0.143 voxel, both converged in 10 steps.
TEST(Bending, StifferDistanceTermSpeedsARefinement) {
    const EllipsoidData d = ellipsoidData(11, 20, 20);
    BendingStats st[2];
    const auto [rms0, rms1] =
        ellipsoidOffOn(d, &BendingParams::distanceWeight, nb::kDistanceWeightStart,
                       nb::kDistanceWeightRefine, "start_", st);
    RecordProperty("cg_start", std::to_string(st[0].cgIterations));
    RecordProperty("cg_refine", std::to_string(st[1].cgIterations));
    EXPECT_LT(double(st[1].cgIterations), 0.8 * double(st[0].cgIterations));
    EXPECT_LT(std::fabs(rms1 - rms0), 0.05) << rms0 << " " << rms1;
}

// The normals' robust scale (docs/method.md, "Robust normals"): the
// ellipsoid from 20 points and 24 normals seen along rays, 4 of them wrong
// by 60 degrees (a false highlight's). At full weight each wrong normal
// tilts the surface around its hit; with the Cauchy weight of
// BendingParams::normalScale it pulls little once the surface settles.
TEST(Bending, WrongNormalsPullLittle) {
    EllipsoidData d = ellipsoidData(3, 20, 24);
    for (size_t i = 0; i < d.rays.size(); i += 6) { // turned by 60 degrees about a tangent
        const Vec3 n = d.rays[i].N;
        const Vec3 t = n.cross(std::fabs(n.x()) < 0.9 ? Vec3(1, 0, 0) : Vec3(0, 1, 0)).unit();
        d.rays[i].N = (std::cos(60 * M_PI / 180) * n + std::sin(60 * M_PI / 180) * t).unit();
    }
    const auto [quadratic, rms] =
        ellipsoidOffOn(d, &BendingParams::normalScale, 0, 10, "quadratic_");
    // Measured 0.817 voxel at full weight (16 steps), 0.161 with the
    // default scale of 10 degrees (12 steps), gcc -O2; the sanitizers'
    // build (clang -O1) comes to other rests, 0.880 and 0.293 (a robust
    // loss is not convex; docs/method.md). 0.141 is what 20 right
    // normals give (CurvatureVariationKeepsAnEllipsoid).
    EXPECT_LT(rms, 0.35);
    EXPECT_LT(rms, 0.4 * quadratic);
}

// The settled rule (nb::SettledRule) on the limit cycle measured on a
// superellipsoid from 12 points and 40 highlights with the quadratic
// normals (--normal-scale 0, 96 across; docs/method.md, "Outer loop"): one
// ray hitting and missing by turns, period 8, the step between 2048 and
// 1e6, never the longest. The rule before waited for the longest step, and
// that run was still going after 699 fine steps (cancelled at 300 s).
TEST(Bending, SettledRuleStopsACycleBelowTheLongestStep) {
    const double rho[8] = {2048, 8192, 65536, 262144, 1048576, 262144, 16384, 4096};
    const double e[8] = {5.59, 5.87, 5.75, 5.73, 5.78, 5.83, 5.91, 6.05};
    const double m[8] = {0.16, 0.096, 0.033, 0.03, 0.019, 0.015, 0.011, 0.015};
    const double tol = 0.02; // voxels: the default tolerance's
    nb::SettledRule cycle(tol);
    int stopped = -1;
    for (int k = 0; k < 200 && stopped < 0; ++k)
        if (cycle.add(rho[k % 8], e[k % 8], m[k % 8])) stopped = k;
    EXPECT_EQ(stopped, 2 * int(nb::SettledRule::kWindow) - 1);
    // Not a descent at the same steps (1% a step), nor the cycle where
    // the step dips below kLongStep once a period (a fresh window each
    // time), nor one that moves over 10 x the tolerance a step.
    nb::SettledRule descent(tol), dips(tol), moving(tol);
    for (int k = 0; k < 200; ++k) {
        EXPECT_FALSE(descent.add(rho[k % 8], 10 * std::pow(0.99, k), m[k % 8])) << k;
        EXPECT_FALSE(dips.add(k % 8 == 0 ? 512 : rho[k % 8], e[k % 8], m[k % 8])) << k;
        EXPECT_FALSE(moving.add(rho[k % 8], e[k % 8], 10.5 * tol)) << k;
    }
}
