// Engine tests against analytic ground truth: conventions, kernels, the
// reinitialisation, and the paper's claims on synthetic spheres.
// Thresholds come from measured values (docs/method.md) with a margin.
#include "core/internal.hpp"
#include "narrowband/narrowband.hpp"
#include "vsi.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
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
    StepStats st = flowStep(*phi, sp, {}, {}, nullptr);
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

namespace {

vsi_problem *pointsProblem(const std::vector<Vec3> &pts) {
    vsi_problem *p = vsi_problem_new();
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

// Dense points on a sphere, started from a larger sphere, area smoothing:
// the surface shrinks onto the points and holds them (measured at 64 across,
// 3000 iterations: RMS 0.94 voxel, max |phi(y)| 0.33 voxel).
TEST(Flow, DensePointsReachTheSphere) {
    vsi_problem *p = pointsProblem(spherePoints(200, 1.0, 7));
    gR = 1.25;
    ASSERT_EQ(vsi_set_init_function(p, largerSphere, nullptr), VSI_OK);
    vsi_set_param(p, VSI_PARAM_RESOLUTION, 64);
    vsi_set_param(p, VSI_PARAM_SMOOTHING, VSI_SMOOTH_AREA);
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
    // Measured: from Zhao's start E_tot does NOT fall here; it ends 0.4%
    // above its start (5.745 vs 5.725; docs/method.md). Asserted as measured.
    ASSERT_GE(r->energies.size(), 3u);
    EXPECT_LT(r->energies.back().e_total, 1.01 * r->energies.front().e_total);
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

