// vsi_bench — the benchmark harness over grid sizes (issue 5).
//
// For each resolution (voxels across the domain's longest side) and a scene
// (a sphere with point and normal constraints, or any constraint file) it
// measures, in a child process of its own so that the peak RSS belongs to
// that size alone:
//   - a solve (vsi_solve, K iterations from the sphere start, no
//     coarse-to-fine): active voxels, grid bytes (memUsage), peak RSS, the
//     solver's milliseconds per iteration;
//   - on the solved grid, each stage through the kernel API: smoothing
//     (flowStep with alpha only), normal term and point term (flowStep with
//     them, less smoothing), ray re-intersection (firstCrossing for every
//     ray), band rebuild (rebuildBand + applyNeumann) amortised over the
//     rebuild interval of the solver's rule measured in a kernel loop;
//   - in the same process on the same grid, the anchors: OpenVDB's
//     LevelSetFilter::meanCurvature() (one step and its own tracking),
//     tools::sdfToSdf, and a plain 19-point stencil pass through a
//     ValueAccessor; and one CG iteration of the bending model's solve
//     (nb::BendingCG) on the system it builds on that grid;
// then time to solution of the sphere scene (default parameters) and of
// each shipped example, with the default smoothing and with the bending
// model (capped: iterations and seconds). Writes a CSV, docs/bench.md (tables, the machine,
// the targets met and not met) and a PNG of time and memory against size.
//
// Every figure comes from a run; medians of repeated timings (the machine
// is shared: the load average is recorded with the results).
#include "core/internal.hpp"
#include "core/step_settings.hpp"
#include "narrowband/bending.hpp"
#include "narrowband/narrowband.hpp"
#include "vsi.h"
#include "plot.hpp"
#include "reference_rebuild.hpp"

#include <openvdb/tools/FastSweeping.h>
#include <openvdb/tools/LevelSetFilter.h>
#include <openvdb/tree/LeafManager.h>
#include <tbb/global_control.h>
#include <tbb/info.h>
#include <tbb/version.h>

#include <malloc.h>
#include <sys/resource.h>
#include <sys/utsname.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <fstream>
#include <functional>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#ifndef VSI_SOURCE_DIR
#define VSI_SOURCE_DIR "."
#endif

using namespace vsi;
using openvdb::Coord;
using openvdb::CoordBBox;
using openvdb::FloatGrid;
using TreeT = FloatGrid::TreeType;
using LeafT = TreeT::LeafNodeType;

namespace {

// ---- options -------------------------------------------------------------------
struct Options {
    std::vector<int> sizes{64, 128, 256, 512, 1024};
    std::string scene = "sphere";
    int iterations = 40;     // solver and kernel-loop iterations per size
    double minSeconds = 0.4; // each stage timing repeats until this long (3..50 times)
    int threads = 0;         // 0: all cores
    std::string csv = "bench/results.csv", markdown = "docs/bench.md", plot = "docs/bench.png";
    std::string examplesCsv; // default: beside the CSV, examples.csv
    bool examples = true;
    std::string examplesDir = std::string(VSI_SOURCE_DIR) + "/examples";
    int exampleResolution = 128;
    int exampleStages = 16; // each example again with --stages N (1: not)
    int stages = 1;        // child: VSI_PARAM_MAX_STAGES
    std::vector<int> ttsSizes{64, 128, 256, 512};
    double ttsLimit = 300; // seconds: a solve still running is cancelled
    // The bending model's time to solution: its outer iterations a level
    // (VSI_PARAM_MAX_ITERATIONS; 0: not run) and its time limit.
    int bendingIterations = 20;
    double bendingLimit = 60;
    int smoothing = -1; // child: VSI_PARAM_SMOOTHING (-1: the default)
    std::string command;   // how we were invoked (for the report)
    // internal: one measurement in this process, written to rowOut
    std::string childKind; // "size", "tts", "example"
    std::string childArg;
    std::string rowOut;
};

const char *kHelp =
    "usage: vsi_bench [options]\n"
    "  --sizes LIST            resolutions, voxels across (default 64,128,256,512,1024;\n"
    "                          1024 takes ~2.2 GB with the bending system and ~2\n"
    "                          minutes on a quiet machine)\n"
    "  --scene sphere|FILE     scene: 30 points and 12 normals on the unit sphere, or a\n"
    "                          constraint file (default sphere)\n"
    "  --iterations N          iterations timed per size (default 40)\n"
    "  --min-seconds S         repeat each stage timing at least this long (default 0.4)\n"
    "  --threads N             worker threads, 0 = all cores (default 0)\n"
    "  --tts LIST|none         sphere time-to-solution sizes (default 64,128,256,512)\n"
    "  --tts-limit S           cancel a time-to-solution solve after S seconds (default 300)\n"
    "  --bending-iterations N  time to solution with --smoothing bending too (the sphere\n"
    "                          sizes and the examples), capped at N outer iterations a\n"
    "                          level; 0: not (default 20)\n"
    "  --bending-limit S       cancel a bending solve after S seconds (default 60)\n"
    "  --examples DIR          the shipped examples (default the source tree's)\n"
    "  --example-resolution N  resolution of the example solves (default 128)\n"
    "  --no-examples           skip the examples\n"
    "  --example-stages N      also solve each example with N super-step stages\n"
    "                          (VSI_PARAM_MAX_STAGES; 1: not; default 16)\n"
    "  --csv PATH              per-size results (default bench/results.csv)\n"
    "  --examples-csv PATH     example results (default: examples.csv beside --csv)\n"
    "  --markdown PATH         report (default docs/bench.md)\n"
    "  --plot PATH             PNG of time and memory against size (default docs/bench.png)\n";

std::vector<int> parseList(const std::string &s) {
    std::vector<int> v;
    if (s == "none") return v;
    std::stringstream ss(s);
    std::string tok;
    while (std::getline(ss, tok, ',')) {
        char *end = nullptr;
        const long n = std::strtol(tok.c_str(), &end, 10);
        if (tok.empty() || *end || n < 8 || n > 4096) {
            std::fprintf(stderr, "vsi_bench: bad size '%s' in '%s' (8..4096)\n", tok.c_str(),
                         s.c_str());
            std::exit(2);
        }
        v.push_back(int(n));
    }
    return v;
}

double number(const char *flag, const char *v, double lo, double hi) {
    char *end = nullptr;
    const double d = std::strtod(v, &end);
    if (!*v || *end || !(d >= lo && d <= hi)) {
        std::fprintf(stderr, "vsi_bench: %s needs a number in [%g, %g], got '%s'\n", flag, lo, hi,
                     v);
        std::exit(2);
    }
    return d;
}

Options parseArgs(int argc, char **argv) {
    Options o;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        auto val = [&]() -> const char * {
            if (i + 1 >= argc) {
                std::fprintf(stderr, "vsi_bench: %s needs a value\n", a.c_str());
                std::exit(2);
            }
            return argv[++i];
        };
        if (a == "--help" || a == "-h") {
            std::fputs(kHelp, stdout);
            std::exit(0);
        } else if (a == "--sizes")
            o.sizes = parseList(val());
        else if (a == "--scene")
            o.scene = val();
        else if (a == "--iterations")
            o.iterations = int(number("--iterations", val(), 1, 1e6));
        else if (a == "--min-seconds")
            o.minSeconds = number("--min-seconds", val(), 0, 1e4);
        else if (a == "--threads")
            o.threads = int(number("--threads", val(), 0, 1024));
        else if (a == "--tts")
            o.ttsSizes = parseList(val());
        else if (a == "--tts-limit")
            o.ttsLimit = number("--tts-limit", val(), 1, 1e6);
        else if (a == "--bending-iterations")
            o.bendingIterations = int(number("--bending-iterations", val(), 0, 1e6));
        else if (a == "--bending-limit")
            o.bendingLimit = number("--bending-limit", val(), 1, 1e6);
        else if (a == "--smoothing")
            o.smoothing = int(number("--smoothing", val(), -1, VSI_SMOOTH_COUNT_ - 1));
        else if (a == "--examples")
            o.examplesDir = val();
        else if (a == "--example-resolution")
            o.exampleResolution = int(number("--example-resolution", val(), 8, 4096));
        else if (a == "--no-examples")
            o.examples = false;
        else if (a == "--example-stages")
            o.exampleStages = int(number("--example-stages", val(), 1, 64));
        else if (a == "--stages")
            o.stages = int(number("--stages", val(), 1, 64));
        else if (a == "--csv")
            o.csv = val();
        else if (a == "--examples-csv")
            o.examplesCsv = val();
        else if (a == "--markdown")
            o.markdown = val();
        else if (a == "--plot")
            o.plot = val();
        else if (a == "--child") {
            o.childKind = val();
            o.childArg = val();
        } else if (a == "--row-out")
            o.rowOut = val();
        else {
            std::fprintf(stderr, "vsi_bench: unknown option '%s' (--help)\n", a.c_str());
            std::exit(2);
        }
    }
    if (o.examplesCsv.empty()) {
        const size_t s = o.csv.find_last_of('/');
        o.examplesCsv =
            (s == std::string::npos ? std::string() : o.csv.substr(0, s + 1)) + "examples.csv";
    }
    if (o.sizes.empty()) {
        std::fprintf(stderr, "vsi_bench: --sizes is empty\n");
        std::exit(2);
    }
    return o;
}

// ---- measurement helpers ------------------------------------------------------------
double now() {
    using namespace std::chrono;
    return duration<double>(steady_clock::now().time_since_epoch()).count();
}

double cpuNow() {
    timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

struct Timing {
    double wall, cpu; // milliseconds: medians of the runs, wall clock and CPU of all threads
};

// Median of repeated runs of f: at least 3 runs and minSeconds in all, at
// most 50.
Timing medianMs(double minSeconds, const std::function<void()> &f) {
    std::vector<double> w, c;
    double total = 0;
    while (w.size() < 3 || (total < minSeconds && w.size() < 50)) {
        const double t0 = now(), c0 = cpuNow();
        f();
        const double dt = now() - t0;
        w.push_back(dt * 1e3);
        c.push_back((cpuNow() - c0) * 1e3);
        total += dt;
    }
    std::sort(w.begin(), w.end());
    std::sort(c.begin(), c.end());
    return {w[w.size() / 2], c[c.size() / 2]};
}

// Times f into row["ms_KEY"] (wall) and row["cpu_ms_KEY"].
template <class Row>
void timeInto(Row &row, const std::string &key, double minSeconds, const std::function<void()> &f) {
    const Timing t = medianMs(minSeconds, f);
    row["ms_" + key] = t.wall;
    row["cpu_ms_" + key] = t.cpu;
}

// The cost of what `with` adds to `base` (milliseconds): the two alternate,
// so that both see the same load, and the median of the paired differences
// is taken (at least 5 pairs and 2 * minSeconds, at most 60); not below 0.
double pairedDiffMs(double minSeconds, const std::function<void()> &base,
                    const std::function<void()> &with) {
    std::vector<double> d;
    double total = 0;
    while (d.size() < 5 || (total < 2 * minSeconds && d.size() < 60)) {
        const double t0 = now();
        base();
        const double t1 = now();
        with();
        const double t2 = now();
        d.push_back(((t2 - t1) - (t1 - t0)) * 1e3);
        total += t2 - t0;
    }
    std::sort(d.begin(), d.end());
    return std::max(0.0, d[d.size() / 2]);
}

long statusKb(const char *key) {
    std::ifstream f("/proc/self/status");
    std::string line;
    const size_t n = std::strlen(key);
    while (std::getline(f, line))
        if (line.compare(0, n, key) == 0) return std::atol(line.c_str() + n + 1);
    return -1;
}
// Peak RSS since the last reset (VmHWM), bytes.
double peakRss() { return statusKb("VmHWM") * 1024.0; }
// Gives freed heap back to the system and restarts the peak from the current RSS.
void resetPeakRss() {
    malloc_trim(0);
    if (FILE *f = std::fopen("/proc/self/clear_refs", "w")) {
        std::fputs("5", f);
        std::fclose(f);
    }
}

using Row = std::map<std::string, double>;

// ---- scenes ------------------------------------------------------------------------
// 30 points on the unit sphere (Fibonacci) and 12 normal constraints: rays
// from 3 units out towards the centre, the outward normal where they meet it.
vsi_problem *sphereScene() {
    vsi_problem *p = vsi_problem_new();
    const int n = 30;
    for (int i = 0; i < n; ++i) {
        const double z = -1 + 2 * (i + 0.5) / n, t = i * 2.39996322972865332;
        const double r = std::sqrt(1 - z * z);
        const double x[3] = {r * std::cos(t), r * std::sin(t), z};
        vsi_add_point(p, x, nullptr);
    }
    const int m = 12;
    for (int i = 0; i < m; ++i) {
        const double z = -0.9 + 1.8 * (i + 0.5) / m, t = i * 2.39996322972865332 + 1.0;
        const double r = std::sqrt(1 - z * z);
        const double d[3] = {r * std::cos(t), r * std::sin(t), z};
        const double o[3] = {3 * d[0] + 0.01, 3 * d[1] - 0.02, 3 * d[2] + 0.015};
        const double dir[3] = {-d[0], -d[1], -d[2]};
        vsi_add_normal(p, o, dir, d, nullptr);
    }
    return p;
}

vsi_problem *loadScene(const std::string &scene) {
    if (scene == "sphere") return sphereScene();
    vsi_problem *p = vsi_problem_new();
    char err[512];
    if (vsi_parse_file(scene.c_str(), p, err, sizeof err) != VSI_OK) {
        std::fprintf(stderr, "vsi_bench: %s\n", err);
        std::exit(2);
    }
    return p;
}

void setParam(vsi_problem *p, vsi_param k, double v) {
    if (vsi_set_param(p, k, v) != VSI_OK) {
        std::fprintf(stderr, "vsi_bench: %s\n", vsi_last_error());
        std::exit(1);
    }
}

// ---- the solver's kernel set-up, on a solved grid -----------------------------------
struct Setup {
    double h = 0, L = 0;
    int W = 4;
    CoordBBox interior, box;
    openvdb::BBoxd worldBox;
    std::vector<Constraint> rays;
    std::vector<Vec3> points;
    std::vector<nb::PointKernel> kernels;
    nb::StepParams sp;
    double ballRadius = 0;
};

Setup makeSetup(const vsi_result &r, const FloatGrid &phi) {
    Setup s;
    const vsi_summary &sum = r.summary;
    const Params &P = r.params;
    s.h = sum.voxel_size;
    s.W = int(P[VSI_PARAM_BAND_HALF_WIDTH]);
    Coord lo, hi;
    for (int a = 0; a < 3; ++a) {
        lo[a] = int(std::lround(sum.domain_min[a] / s.h));
        hi[a] = int(std::lround(sum.domain_max[a] / s.h));
        s.L = std::max(s.L, sum.domain_max[a] - sum.domain_min[a]);
    }
    s.interior = CoordBBox(lo, hi);
    s.box = s.interior;
    s.box.expand(2);
    s.worldBox = openvdb::BBoxd(Vec3(sum.domain_min[0], sum.domain_min[1], sum.domain_min[2]),
                                Vec3(sum.domain_max[0], sum.domain_max[1], sum.domain_max[2]));
    for (const Constraint &c : r.constraints) {
        if (c.kind == VSI_POINT) s.points.push_back(c.position);
        else s.rays.push_back(c);
    }
    s.kernels = pointKernels(s.points, P, s.h);
    s.ballRadius = ballRadius(P, s.h);
    // The solver's step parameters (core/step_settings.hpp) and time step.
    s.sp = flowStepParams(P, s.L, s.h, sum.smoothing_used, s.interior);
    nb::StepParams &sp = s.sp;
    FloatGrid::Ptr tmp = phi.deepCopy();
    nb::StepStats e = nb::evaluateEnergies(*tmp, sp, {}, {}, nullptr);
    sp.kappaBar = e.area > 0 ? e.kappaArea / e.area : 0.0;
    nb::setTimeStep(sp, s.h, sp.alpha, nb::smoothingAdvection(sp),
                    !s.rays.empty(), P[VSI_PARAM_CFL]);
    return s;
}

std::vector<nb::Ball> findBalls(const FloatGrid &phi, const Setup &s) {
    std::vector<nb::Ball> balls;
    for (const Constraint &c : s.rays) {
        nb::RayHit hit = nb::firstCrossing(phi, c.position, c.direction, s.worldBox);
        if (hit.hit) balls.push_back(nb::Ball{hit.position, c.normal, s.ballRadius});
    }
    return balls;
}

nb::RebuildOptions rebuildOptions(const Setup &s) {
    nb::RebuildOptions o;
    o.halfWidth = s.W;
    o.box = s.box;
    return o;
}

// A plain 19-point stencil pass through a ValueAccessor: the curvature
// update of one explicit step, each value read through the accessor.
void stencil19(const FloatGrid &phi, openvdb::tree::LeafManager<TreeT> &lm, double dt) {
    const double h = phi.voxelSize()[0], invH2 = 1.0 / (h * h);
    lm.foreach([&](const LeafT &leaf, size_t n) {
        auto acc = phi.getConstAccessor();
        float *dst = lm.getBuffer(n, 1).data();
        for (auto it = leaf.cbeginValueOn(); it; ++it) {
            const Coord p = it.getCoord();
            auto v = [&](int i, int j, int k) { return double(acc.getValue(p.offsetBy(i, j, k))); };
            const double c = *it;
            const double Dx = 0.5 * (v(1, 0, 0) - v(-1, 0, 0)),
                         Dy = 0.5 * (v(0, 1, 0) - v(0, -1, 0)),
                         Dz = 0.5 * (v(0, 0, 1) - v(0, 0, -1));
            const double Dxx = v(1, 0, 0) - 2 * c + v(-1, 0, 0),
                         Dyy = v(0, 1, 0) - 2 * c + v(0, -1, 0),
                         Dzz = v(0, 0, 1) - 2 * c + v(0, 0, -1);
            const double Dxy = 0.25 * (v(1, 1, 0) - v(1, -1, 0) - v(-1, 1, 0) + v(-1, -1, 0));
            const double Dxz = 0.25 * (v(1, 0, 1) - v(1, 0, -1) - v(-1, 0, 1) + v(-1, 0, -1));
            const double Dyz = 0.25 * (v(0, 1, 1) - v(0, 1, -1) - v(0, -1, 1) + v(0, -1, -1));
            const double g2 = Dx * Dx + Dy * Dy + Dz * Dz;
            double k = 0;
            if (g2 > 1e-20) {
                k = (Dx * Dx * (Dyy + Dzz) + Dy * Dy * (Dxx + Dzz) + Dz * Dz * (Dxx + Dyy) -
                     2 * (Dx * Dy * Dxy + Dx * Dz * Dxz + Dy * Dz * Dyz)) /
                    g2 * invH2;
            }
            dst[it.pos()] = float(c + dt * k);
        }
    });
}

// ---- one size, in this process -----------------------------------------------------
// Wall and CPU clocks at the first and the last iteration of the main flow
// (progress callback): the solver's cost per iteration without its set-up.
struct FlowClock {
    int first = -1, last = -1;
    double w0 = 0, c0 = 0, w1 = 0, c1 = 0;
};
int flowClock(const vsi_progress *info, void *user) {
    if (info->stage != VSI_STAGE_FLOW) return 0;
    FlowClock *fc = static_cast<FlowClock *>(user);
    const double w = now(), c = cpuNow();
    if (fc->first < 0) {
        fc->first = info->iteration;
        fc->w0 = w;
        fc->c0 = c;
    }
    fc->last = info->iteration;
    fc->w1 = w;
    fc->c1 = c;
    return 0;
}

double loadAverage1() {
    std::ifstream f("/proc/loadavg");
    double a = -1;
    f >> a;
    return a;
}

Row measureSize(const Options &o, int N) {
    Row row;
    row["resolution"] = N;
    vsi_problem *p = loadScene(o.scene);
    setParam(p, VSI_PARAM_RESOLUTION, N);
    setParam(p, VSI_PARAM_INIT, VSI_INIT_SPHERE);
    setParam(p, VSI_PARAM_COARSE_RESOLUTION, 0);
    setParam(p, VSI_PARAM_MAX_ITERATIONS, o.iterations);
    // The explicit flow's kernels: the paper's model on this closed start
    // (the default until 2026-12-18; the default is now bending).
    setParam(p, VSI_PARAM_SMOOTHING, o.smoothing < 0 ? VSI_SMOOTH_VOLUME : o.smoothing);
    setParam(p, VSI_PARAM_TOLERANCE, 0); // run all the iterations
    setParam(p, VSI_PARAM_THREADS, o.threads);
    row["load_start"] = loadAverage1();
    resetPeakRss();
    const double rssBefore = statusKb("VmRSS") * 1024.0;
    vsi_result *r = nullptr;
    const double t0 = now();
    FlowClock fc;
    if (vsi_solve(p, flowClock, &fc, &r) != VSI_OK) {
        std::fprintf(stderr, "vsi_bench: solve at %d failed: %s\n", N, vsi_last_error());
        std::exit(1);
    }
    row["solve_seconds"] = now() - t0;
    row["rss_peak_bytes"] = peakRss();
    row["rss_base_bytes"] = rssBefore;
    const vsi_summary &sum = r->summary;
    const FloatGrid &grid = *r->grid;
    row["active_voxels"] = double(grid.activeVoxelCount());
    row["leaf_nodes"] = double(grid.tree().leafCount());
    row["grid_bytes"] = double(grid.memUsage());
    double dense = 4;
    for (int a = 0; a < 3; ++a)
        dense *= std::floor((sum.domain_max[a] - sum.domain_min[a]) / sum.voxel_size + 0.5) + 1;
    row["dense_bytes"] = dense;
    row["solver_iterations"] = sum.iterations;
    if (fc.last > fc.first) {
        row["ms_solver_iteration"] = 1e3 * (fc.w1 - fc.w0) / (fc.last - fc.first);
        row["cpu_ms_solver_iteration"] = 1e3 * (fc.c1 - fc.c0) / (fc.last - fc.first);
    } else {
        row["ms_solver_iteration"] =
            sum.iterations > 0 ? 1e3 * sum.seconds_flow / sum.iterations : 0;
    }

    std::unique_ptr<tbb::global_control> gc;
    if (o.threads > 0)
        gc.reset(new tbb::global_control(tbb::global_control::max_allowed_parallelism,
                                         size_t(o.threads)));
    const Setup s = makeSetup(*r, grid);
    const std::vector<nb::Ball> balls0 = findBalls(grid, s);
    row["rays"] = double(s.rays.size());
    row["rays_hit"] = double(balls0.size());
    row["points"] = double(s.kernels.size());

    // Stages, each on its own copy of the solved grid: smoothing alone, and
    // what the normal and the point terms add to it (paired differences).
    nb::StepParams smooth = s.sp;
    smooth.wNormal = 0;
    smooth.wPoint = 0;
    nb::StepParams normal = s.sp;
    normal.wPoint = 0;
    nb::StepParams point = s.sp;
    point.wNormal = 0;
    struct Stepper {
        FloatGrid::Ptr g;
        nb::Workspace ws;
    };
    auto stepper = [&]() {
        std::unique_ptr<Stepper> st(new Stepper);
        st->g = grid.deepCopy();
        return st;
    };
    auto base = stepper(), withN = stepper(), withP = stepper(), all = stepper();
    const std::vector<nb::Ball> none;
    const std::vector<nb::PointKernel> noPoints;
    auto stepSmooth = [&] { nb::flowStep(*base->g, smooth, none, noPoints, nullptr, base->ws); };
    timeInto(row, "smoothing", o.minSeconds, stepSmooth);
    row["ms_normal_term"] = pairedDiffMs(o.minSeconds, stepSmooth, [&] {
        nb::flowStep(*withN->g, normal, balls0, noPoints, nullptr, withN->ws);
    });
    row["ms_point_term"] = pairedDiffMs(o.minSeconds, stepSmooth, [&] {
        nb::flowStep(*withP->g, point, none, s.kernels, nullptr, withP->ws);
    });
    timeInto(row, "flow_step", o.minSeconds,
             [&] { nb::flowStep(*all->g, s.sp, balls0, s.kernels, nullptr, all->ws); });
    base.reset();
    withN.reset();
    withP.reset();
    all.reset();
    timeInto(row, "rays", o.minSeconds, [&] { findBalls(grid, s); });
    const nb::RebuildOptions ro = rebuildOptions(s);
    timeInto(row, "rebuild_before", o.minSeconds, [&] {
        FloatGrid::Ptr g = bench::referenceRebuild(grid, ro);
        nb::applyNeumann(*g, s.interior);
    });
    timeInto(row, "rebuild", o.minSeconds, [&] {
        FloatGrid::Ptr g = nb::rebuildBand(grid, ro);
        nb::applyNeumann(*g, s.interior);
    });

    // The solver's loop on kernels only: step, rays, and core/solver.cpp's
    // rebuild rule (the zero set moved max(1, W-3) voxels since the last
    // rebuild, measured against that state every 5 iterations, or 200
    // iterations), to count the rebuilds.
    {
        FloatGrid::Ptr phi = grid.deepCopy();
        nb::Workspace ws;
        nb::StepParams sp = s.sp;
        std::vector<nb::Ball> balls = balls0;
        double moved = 0;
        int since = 0, rebuilds = 0;
        const double at = std::max(1.0, s.W - 3.0);
        nb::FrontSnapshot atRebuild;
        nb::snapshotFront(*phi, atRebuild, at + 1);
        const double t1 = now();
        for (int it = 0; it < o.iterations; ++it) {
            nb::StepStats st = nb::flowStep(*phi, sp, balls, s.kernels, nullptr, ws);
            sp.kappaBar = st.area > 0 ? st.kappaArea / st.area : 0.0;
            if (++since % 5 == 0) moved = nb::maxInterfaceChange(*phi, atRebuild);
            if (moved >= at || since >= 200) {
                ws.invalidate();
                atRebuild.release();
                nb::rebuildBandInPlace(*phi, ro);
                nb::applyNeumann(*phi, s.interior);
                nb::snapshotFront(*phi, atRebuild, at + 1);
                moved = 0;
                since = 0;
                ++rebuilds;
            }
            balls = findBalls(*phi, s);
        }
        row["ms_kernel_loop_iteration"] = 1e3 * (now() - t1) / o.iterations;
        row["loop_rebuilds"] = rebuilds;
        // Iterations per rebuild, as measured; with no rebuild in the loop,
        // counted as one in it (a lower bound: the true interval is longer).
        row["rebuild_interval"] = double(o.iterations) / std::max(1, rebuilds);
    }
    row["ms_rebuild_amortised"] = row["ms_rebuild"] / row["rebuild_interval"];
    row["ms_iteration"] = row["ms_flow_step"] + row["ms_rays"] + row["ms_rebuild_amortised"];
    row["cpu_ms_iteration"] = row["cpu_ms_flow_step"] + row["cpu_ms_rays"] +
                              row["cpu_ms_rebuild"] / row["rebuild_interval"];

    // Anchors on the same grid.
    {
        FloatGrid::Ptr c = grid.deepCopy();
        openvdb::tools::LevelSetFilter<FloatGrid> filter(*c);
        timeInto(row, "meancurvature", o.minSeconds, [&] { filter.meanCurvature(); });
    }
    timeInto(row, "sdftosdf", o.minSeconds, [&] { openvdb::tools::sdfToSdf(grid); });
    {
        openvdb::tree::LeafManager<TreeT> lm(r->grid->tree(), 1);
        timeInto(row, "stencil19", o.minSeconds, [&] { stencil19(grid, lm, s.sp.dt); });
    }
    // The bending model's solver on the same grid: the system of one outer
    // step (at its first step length, rho = 4: an iteration's cost does not
    // depend on it), CG iterations in runs of 5 from the warm start.
    {
        const nb::BendingParams bp =
            bendingParams(r->params, s.L, s.h, ro, s.interior, s.worldBox);
        std::vector<nb::BendingRay> br;
        for (const Constraint &c : s.rays)
            br.push_back(nb::BendingRay{c.position, c.direction, c.normal});
        nb::BendingCG cg(grid, bp, 4.0, s.points, br);
        row["bending_unknowns"] = double(cg.unknowns());
        const int k = 5;
        int restarts = 0;
        const Timing t = medianMs(o.minSeconds, [&] {
            for (int i = 0; i < k; ++i)
                if (!cg.iterate()) {
                    cg.restart();
                    ++restarts;
                }
        });
        row["ms_bending_cg"] = t.wall / k;
        row["cpu_ms_bending_cg"] = t.cpu / k;
        row["bending_cg_restarts"] = restarts;
        row["mvox_s_bending_cg"] = row["bending_unknowns"] / 1e6 / (row["ms_bending_cg"] / 1e3);
    }
    const double mv = row["active_voxels"] / 1e6;
    for (const char *k : {"iteration", "solver_iteration", "kernel_loop_iteration", "flow_step",
                          "smoothing", "meancurvature", "sdftosdf", "stencil19", "rebuild"})
        row[std::string("mvox_s_") + k] = mv / (row[std::string("ms_") + k] / 1e3);
    // Throughput ratios: band voxels a second, the CG's unknowns against
    // the anchors' active voxels.
    row["ratio_bending_cg_vs_stencil19"] = row["mvox_s_bending_cg"] / row["mvox_s_stencil19"];
    row["ratio_bending_cg_vs_meancurvature"] =
        row["mvox_s_bending_cg"] / row["mvox_s_meancurvature"];
    row["ratio_iteration_vs_meancurvature"] = row["ms_meancurvature"] / row["ms_iteration"];
    row["ratio_solver_vs_meancurvature"] = row["ms_meancurvature"] / row["ms_solver_iteration"];
    row["cpu_ratio_iteration_vs_meancurvature"] =
        row["cpu_ms_meancurvature"] / row["cpu_ms_iteration"];
    row["load_end"] = loadAverage1();
    row["ratio_rebuild_vs_sdftosdf"] = row["ms_sdftosdf"] / row["ms_rebuild"];
    row["ratio_rebuild_speedup"] = row["ms_rebuild_before"] / row["ms_rebuild"];
    row["rebuild_before_in_flow_steps"] = row["ms_rebuild_before"] / row["ms_flow_step"];
    row["grid_copies_at_peak"] =
        (row["rss_peak_bytes"] - row["rss_base_bytes"]) / row["grid_bytes"];
    row["rebuild_in_flow_steps"] = row["ms_rebuild"] / row["ms_flow_step"];
    row["threads"] = o.threads > 0 ? o.threads : double(tbb::info::default_concurrency());
    vsi_result_free(r);
    vsi_problem_free(p);
    return row;
}

// Time to solution: the scene with default parameters (auto start,
// coarse-to-fine), until the flow settles, the iteration cap, or the limit.
struct Limit {
    double limit;
};
int limitProgress(const vsi_progress *info, void *user) {
    return info->elapsed_seconds > static_cast<Limit *>(user)->limit ? 1 : 0;
}

Row solveToEnd(vsi_problem *p, const Options &o) {
    Row row;
    setParam(p, VSI_PARAM_THREADS, o.threads);
    Limit lim{o.ttsLimit};
    vsi_result *r = nullptr;
    resetPeakRss();
    const double t0 = now();
    const vsi_status st = vsi_solve(p, limitProgress, &lim, &r);
    row["seconds"] = now() - t0;
    row["rss_peak_bytes"] = peakRss();
    row["status"] = st;
    if (r) {
        vsi_summary s;
        vsi_result_summary(r, &s);
        row["converged"] = s.converged;
        row["smoothing"] = s.smoothing_used;
        row["stop_reason"] = s.stop_reason;
        row["iterations"] = s.iterations;
        row["init_iterations"] = s.init_iterations;
        row["coarse_levels"] = s.coarse_levels;
        row["coarse_iterations"] = s.coarse_iterations;
        row["seconds_init"] = s.seconds_init;
        row["seconds_flow"] = s.seconds_flow;
        row["active_voxels"] = double(s.active_voxels);
        row["grid_bytes"] = double(s.grid_bytes);
        row["max_point_residual_voxels"] = s.max_point_residual_voxels;
        row["mean_angle_deg"] = s.mean_angle_deg;
        row["rays_hit"] = s.rays_hit;
        row["rays_total"] = s.rays_total;
        vsi_result_free(r);
    }
    return row;
}

// The smoothing model asked for (--smoothing), the bending model with its
// iteration cap.
void setSmoothing(vsi_problem *p, const Options &o) {
    if (o.smoothing < 0) return;
    setParam(p, VSI_PARAM_SMOOTHING, o.smoothing);
    if (o.smoothing == VSI_SMOOTH_BENDING)
        setParam(p, VSI_PARAM_MAX_ITERATIONS, o.bendingIterations);
}

// The options of a bending measurement: its model and its time limit.
Options bendingOptions(const Options &o) {
    Options b = o;
    b.smoothing = VSI_SMOOTH_BENDING;
    b.ttsLimit = o.bendingLimit;
    return b;
}

Row measureTts(const Options &o, int N) {
    vsi_problem *p = loadScene(o.scene);
    setParam(p, VSI_PARAM_RESOLUTION, N);
    setParam(p, VSI_PARAM_SMOOTHING, VSI_SMOOTH_VOLUME); // the paper's, unless asked
    setSmoothing(p, o);
    Row row = solveToEnd(p, o);
    row["resolution"] = N;
    vsi_problem_free(p);
    return row;
}

Row measureExample(const Options &o, const std::string &path) {
    vsi_problem *p = loadScene(path);
    setParam(p, VSI_PARAM_RESOLUTION, o.exampleResolution);
    setParam(p, VSI_PARAM_MAX_STAGES, o.stages);
    setSmoothing(p, o);
    Row row = solveToEnd(p, o);
    row["stages"] = o.stages;
    row["resolution"] = o.exampleResolution;
    vsi_problem_free(p);
    return row;
}

void writeRow(const Row &row, const std::string &path) {
    std::ofstream f(path);
    f.precision(17);
    for (const auto &kv : row) f << kv.first << ' ' << kv.second << '\n';
}

Row readRow(const std::string &path) {
    Row row;
    std::ifstream f(path);
    std::string k, v;
    // strtod, not operator>>: it reads the "nan" and "inf" writeRow writes.
    while (f >> k >> v) row[k] = std::strtod(v.c_str(), nullptr);
    return row;
}

// Runs this program again with --child KIND ARG: a fresh process per
// measurement, so that each peak RSS is that measurement's own.
bool runChild(const Options &o, const std::string &kind, const std::string &arg, Row &row,
              const char *self) {
    char tmpl[] = "/tmp/vsi_bench_row_XXXXXX";
    const int fd = mkstemp(tmpl);
    if (fd < 0) return false;
    close(fd);
    std::vector<std::string> args = {self,
                                     "--child",
                                     kind,
                                     arg,
                                     "--row-out",
                                     tmpl,
                                     "--scene",
                                     o.scene,
                                     "--iterations",
                                     std::to_string(o.iterations),
                                     "--min-seconds",
                                     std::to_string(o.minSeconds),
                                     "--threads",
                                     std::to_string(o.threads),
                                     "--tts-limit",
                                     std::to_string(o.ttsLimit),
                                     "--example-resolution",
                                     std::to_string(o.exampleResolution),
                                     "--stages",
                                     std::to_string(o.stages),
                                     "--smoothing",
                                     std::to_string(o.smoothing),
                                     "--bending-iterations",
                                     std::to_string(o.bendingIterations)};
    std::vector<char *> argv;
    for (std::string &a : args) argv.push_back(&a[0]);
    argv.push_back(nullptr);
    std::fflush(nullptr);
    const pid_t pid = fork();
    if (pid < 0) return false;
    if (pid == 0) {
        execv("/proc/self/exe", argv.data());
        execv(self, argv.data());
        _exit(127);
    }
    int status = 0;
    struct rusage ru;
    if (wait4(pid, &status, 0, &ru) < 0 || !WIFEXITED(status) || WEXITSTATUS(status) != 0) {
        std::fprintf(stderr, "vsi_bench: measurement %s %s failed (status %d)\n", kind.c_str(),
                     arg.c_str(), status);
        unlink(tmpl);
        return false;
    }
    row = readRow(tmpl);
    row["rss_process_peak_bytes"] = ru.ru_maxrss * 1024.0;
    unlink(tmpl);
    return true;
}

// ---- the machine -------------------------------------------------------------------
std::string firstLine(const char *path, const char *key) {
    std::ifstream f(path);
    std::string line;
    while (std::getline(f, line))
        if (line.compare(0, std::strlen(key), key) == 0) {
            const size_t c = line.find(':');
            std::string v = c == std::string::npos ? line : line.substr(c + 1);
            v.erase(0, v.find_first_not_of(" \t"));
            return v;
        }
    return "unknown";
}

std::string loadAverage() {
    std::ifstream f("/proc/loadavg");
    std::string a, b, c;
    f >> a >> b >> c;
    return a + " " + b + " " + c;
}

// ---- output ------------------------------------------------------------------------
const std::vector<std::string> kColumns = {"resolution",
                                           "active_voxels",
                                           "leaf_nodes",
                                           "grid_bytes",
                                           "rss_peak_bytes",
                                           "rss_process_peak_bytes",
                                           "rss_base_bytes",
                                           "dense_bytes",
                                           "ms_smoothing",
                                           "ms_normal_term",
                                           "ms_point_term",
                                           "ms_flow_step",
                                           "ms_rays",
                                           "ms_rebuild",
                                           "ms_rebuild_before",
                                           "ratio_rebuild_speedup",
                                           "rebuild_interval",
                                           "ms_rebuild_amortised",
                                           "ms_iteration",
                                           "mvox_s_iteration",
                                           "ms_solver_iteration",
                                           "mvox_s_solver_iteration",
                                           "ms_kernel_loop_iteration",
                                           "loop_rebuilds",
                                           "cpu_ms_iteration",
                                           "cpu_ms_solver_iteration",
                                           "ms_meancurvature",
                                           "cpu_ms_meancurvature",
                                           "mvox_s_meancurvature",
                                           "ratio_iteration_vs_meancurvature",
                                           "ratio_solver_vs_meancurvature",
                                           "cpu_ratio_iteration_vs_meancurvature",
                                           "ms_sdftosdf",
                                           "mvox_s_sdftosdf",
                                           "ratio_rebuild_vs_sdftosdf",
                                           "rebuild_in_flow_steps",
                                           "rebuild_before_in_flow_steps",
                                           "grid_copies_at_peak",
                                           "ms_stencil19",
                                           "mvox_s_stencil19",
                                           "bending_unknowns",
                                           "ms_bending_cg",
                                           "cpu_ms_bending_cg",
                                           "mvox_s_bending_cg",
                                           "ratio_bending_cg_vs_stencil19",
                                           "ratio_bending_cg_vs_meancurvature",
                                           "points",
                                           "rays",
                                           "rays_hit",
                                           "threads",
                                           "load_start",
                                           "load_end",
                                           "tts_seconds",
                                           "tts_converged",
                                           "tts_iterations",
                                           "tts_coarse_levels",
                                           "tts_max_point_residual_voxels",
                                           "bending_tts_seconds",
                                           "bending_tts_converged",
                                           "bending_tts_stop_reason",
                                           "bending_tts_iterations",
                                           "bending_tts_coarse_levels",
                                           "bending_tts_coarse_iterations",
                                           "bending_tts_max_point_residual_voxels",
                                           "bending_tts_grid_bytes",
                                           "bending_tts_rss_peak_bytes"};

std::string fmt(double v, int prec = 3) {
    if (!std::isfinite(v)) return "n/a";
    char b[64];
    std::snprintf(b, sizeof b, "%.*g", prec, v);
    return b;
}
std::string fixed(double v, int decimals) {
    if (!std::isfinite(v)) return "n/a";
    char b[64];
    std::snprintf(b, sizeof b, "%.*f", decimals, v);
    return b;
}
double get(const Row &r, const std::string &k) {
    auto it = r.find(k);
    return it == r.end() ? std::nan("") : it->second;
}
std::string mib(double bytes) { return fixed(bytes / 1048576.0, 1); }

bool ensureDir(const std::string &path) {
    const size_t s = path.find_last_of('/');
    if (s == std::string::npos || s == 0) return true;
    const std::string d = path.substr(0, s);
    return system(("mkdir -p '" + d + "'").c_str()) == 0;
}

void writeCsv(const std::string &path, const std::vector<Row> &rows,
              const std::vector<std::string> &cols) {
    ensureDir(path);
    std::ofstream f(path);
    for (size_t i = 0; i < cols.size(); ++i) f << (i ? "," : "") << cols[i];
    f << '\n';
    for (const Row &r : rows) {
        for (size_t i = 0; i < cols.size(); ++i) {
            const double v = get(r, cols[i]);
            f << (i ? "," : "");
            if (std::isfinite(v)) f << fmt(v, 6);
        }
        f << '\n';
    }
}

// Least-squares slope of log(y) against log(x) over x >= xmin.
double slope(const std::vector<Row> &rows, const std::string &k, double xmin, double *xlo,
             double *xhi) {
    double sx = 0, sy = 0, sxx = 0, sxy = 0;
    int n = 0;
    *xlo = 1e300;
    *xhi = 0;
    for (const Row &r : rows) {
        const double x = get(r, "resolution"), y = get(r, k);
        if (x < xmin || !(y > 0)) continue;
        const double lx = std::log(x), ly = std::log(y);
        sx += lx;
        sy += ly;
        sxx += lx * lx;
        sxy += lx * ly;
        ++n;
        *xlo = std::min(*xlo, x);
        *xhi = std::max(*xhi, x);
    }
    if (n < 2) return std::nan("");
    return (n * sxy - sx * sy) / (n * sxx - sx * sx);
}

const char *stopName(double v) {
    switch (int(v)) {
    case VSI_STOP_CONVERGED:
        return "converged";
    case VSI_STOP_MAX_ITERATIONS:
        return "iteration cap";
    case VSI_STOP_CANCELLED:
        return "time limit";
    case VSI_STOP_FAULT:
        return "fault";
    case VSI_STOP_SETTLED:
        return "settled";
    default:
        return "?";
    }
}

struct Verdict {
    std::string target, measured;
    int met; // 1 met, 0 not met, -1 not measured
};

void writeMarkdown(const Options &o, const std::vector<Row> &rows,
                   const std::vector<std::pair<std::string, Row>> &examples,
                   const std::string &loadStart, const std::string &loadEnd, double seconds) {
    ensureDir(o.markdown);
    std::ofstream f(o.markdown);
    struct utsname un;
    uname(&un);
    char date[64];
    const std::time_t t = std::time(nullptr);
    std::strftime(date, sizeof date, "%Y-%m-%d %H:%M UTC", std::gmtime(&t));
    f << "# Benchmarks\n\n"
      << "Generated by `make bench` (`" << o.command << "`, " << fixed(seconds / 60, 1)
      << " minutes) on " << date << ". Do not edit: every number below comes from that run; "
      << "run it again to regenerate this file, [`" << o.csv << "`](../" << o.csv
      << ") and the plot.\n\n";
    f << "## Machine\n\n"
      << "| | |\n| --- | --- |\n"
      << "| CPU | " << firstLine("/proc/cpuinfo", "model name") << " |\n"
      << "| cores online (nproc) | " << sysconf(_SC_NPROCESSORS_ONLN) << " |\n"
      << "| threads used | " << (rows.empty() ? 0 : int(get(rows[0], "threads"))) << " |\n"
      << "| memory | " << firstLine("/proc/meminfo", "MemTotal") << " |\n"
      << "| kernel | " << un.sysname << " " << un.release << " " << un.machine << " |\n"
      << "| compiler | "
      << "g++ " << __VERSION__ << ", "
      << "-O3 (CMake Release)"
      << " |\n"
      << "| OpenVDB | " << vsi_openvdb_version() << " |\n"
      << "| TBB | " << TBB_VERSION_MAJOR << "." << TBB_VERSION_MINOR << " |\n"
      << "| load average (1, 5, 15 min) at start / end | " << loadStart << " / " << loadEnd
      << " |\n\n"
      << "The machine is shared: a load average above the core count means other work was "
         "running and wall-clock times are inflated. The ratios against OpenVDB are measured in "
         "the same process, on the same grid, moments apart, so they are less affected.\n\n";

    f << "## Scene and method\n\n"
      << "Scene: "
      << (o.scene == "sphere" ? "the unit sphere, 30 points and 12 normal constraints (rays "
                                "from 3 units out towards the centre)"
                              : "`" + o.scene + "`")
      << "; the domain is the constraints' bounding box grown by 25%, the resolution is voxels "
         "across its longest side; band half-width 4 voxels; default parameters otherwise. Per "
         "size, in a process of its own: "
      << o.iterations
      << " iterations of `vsi_solve` from the sphere start (no coarse-to-fine, tolerance 0, so "
         "that every iteration runs); then, on the solved grid, each stage through the kernel "
         "API (`narrowband/narrowband.hpp`), median of at least 3 runs and "
      << o.minSeconds << " s:\n\n"
      << "- *smoothing*: `flowStep` with the area term only (at fixed volume for a closed "
         "surface);\n"
      << "- *normal term*, *point term*: what `flowStep` costs more with that term added "
         "(median of paired differences, alternating runs);\n"
      << "- *rays*: `firstCrossing` for every ray (the balls' re-intersection);\n"
      << "- *rebuild*: `rebuildBand` + `applyNeumann`, amortised over the rebuild interval "
         "measured in a kernel loop of "
      << o.iterations
      << " iterations with the solver's rule (the zero set moved max(1, W-3) voxels since the "
         "last rebuild, or 200 iterations); when it did not rebuild in them, counted as one "
         "rebuild per "
      << o.iterations
      << " iterations (a lower bound on the interval, so an upper bound on the cost);\n"
      << "- *full iteration* = `flowStep` with all terms + rays + amortised rebuild; *solver "
         "iteration*: `vsi_solve`'s own loop, from its first to its last iteration (progress "
         "callback), which adds its bookkeeping (the energy records with the volume and the "
         "zero set's motion every 10 iterations, the rebuild test against a packed snapshot "
         "of the zero set every 5, the ray hits, the normal term's sub-steps);\n"
      << "- anchors on the same grid: `tools::LevelSetFilter::meanCurvature()` (one step and "
         "its own tracking), `tools::sdfToSdf`, and a plain 19-point stencil pass through a "
         "`ValueAccessor`;\n"
      << "- *bending CG iteration*: one iteration of the bending model's conjugate gradients "
         "(`nb::BendingCG`, `narrowband/bending.cpp`: the matrix-free normal-equations "
         "operator, the two-level preconditioner (Jacobi plus the closest-point coarse "
         "correction) and the vector updates) on the system its outer "
         "loop builds on the same grid (its unknowns: the active voxels inside the domain), "
         "median of runs of 5 iterations.\n\n"
      << "Peak RSS: the solve's peak resident set (VmHWM reset before it, after `malloc_trim`); "
         "*process*: the whole measurement process (solve, stages and anchors with their "
         "copies). Dense: a float per voxel of the domain.\n\n";

    f << "## Per iteration\n\n"
      << "Milliseconds per iteration, wall clock, "
      << (rows.empty() ? 0 : int(get(rows[0], "threads"))) << " threads:\n\n"
      << "| across | active voxels | smoothing | normal term | point term | rays | rebuild (every "
         "N "
         "it.) | rebuild amortised | full iteration | solver iteration |\n"
      << "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n";
    for (const Row &r : rows)
        f << "| " << int(get(r, "resolution")) << " | " << fmt(get(r, "active_voxels"), 4) << " | "
          << fmt(get(r, "ms_smoothing")) << " | " << fmt(get(r, "ms_normal_term")) << " | "
          << fmt(get(r, "ms_point_term")) << " | " << fmt(get(r, "ms_rays")) << " | "
          << fmt(get(r, "ms_rebuild")) << " (" << fmt(get(r, "rebuild_interval")) << ") | "
          << fmt(get(r, "ms_rebuild_amortised")) << " | " << fmt(get(r, "ms_iteration")) << " | "
          << fmt(get(r, "ms_solver_iteration")) << " |\n";
    f << "\nThroughput (Mvox/s: million active voxels per second) against OpenVDB on the same "
         "grid, in the same process; the CPU column compares CPU seconds (all threads), which "
         "the machine's other load inflates less; load: the 1-minute load average during the "
         "measurement:\n\n"
      << "| across | load | full iteration | solver | meanCurvature | full / meanCurvature | "
         "solver / meanCurvature | CPU: full / meanCurvature | 19-point stencil | sdfToSdf |\n"
      << "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n";
    for (const Row &r : rows)
        f << "| " << int(get(r, "resolution")) << " | " << fixed(get(r, "load_start"), 1) << "-"
          << fixed(get(r, "load_end"), 1) << " | " << fmt(get(r, "mvox_s_iteration")) << " | "
          << fmt(get(r, "mvox_s_solver_iteration")) << " | " << fmt(get(r, "mvox_s_meancurvature"))
          << " | " << fixed(get(r, "ratio_iteration_vs_meancurvature"), 1) << "x | "
          << fixed(get(r, "ratio_solver_vs_meancurvature"), 1) << "x | "
          << fixed(get(r, "cpu_ratio_iteration_vs_meancurvature"), 1) << "x | "
          << fmt(get(r, "mvox_s_stencil19")) << " | " << fmt(get(r, "mvox_s_sdftosdf")) << " |\n";

    f << "\n## Bending model's solver\n\n"
      << "One CG iteration of `--smoothing bending` (docs/method.md, \"Bending model\") on "
         "the same grids, in the same process, against the anchors above: throughput in band "
         "voxels a second (the CG's unknowns, the anchors' active voxels), and its ratio to "
         "theirs (above 1: faster per voxel). A solve runs up to 1000 such iterations per "
         "outer step.\n\n"
      << "| across | unknowns | CG iteration ms | CPU ms | Mvox/s | 19-point stencil Mvox/s | "
         "meanCurvature Mvox/s | CG / 19-point stencil | CG / meanCurvature |\n"
      << "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n";
    for (const Row &r : rows)
        if (std::isfinite(get(r, "ms_bending_cg")))
            f << "| " << int(get(r, "resolution")) << " | " << fmt(get(r, "bending_unknowns"), 4)
              << " | " << fmt(get(r, "ms_bending_cg")) << " | " << fmt(get(r, "cpu_ms_bending_cg"))
              << " | " << fmt(get(r, "mvox_s_bending_cg")) << " | "
              << fmt(get(r, "mvox_s_stencil19")) << " | " << fmt(get(r, "mvox_s_meancurvature"))
              << " | " << fixed(get(r, "ratio_bending_cg_vs_stencil19"), 2) << "x | "
              << fixed(get(r, "ratio_bending_cg_vs_meancurvature"), 2) << "x |\n";

    f << "\n## Band rebuild\n\n"
      << "`rebuildBand` now against the path it replaced (`bench/reference_rebuild.hpp`: "
         "`dilateActiveValues`, pins through accessors, `tools::sdfToSdf`; the same grid bit for "
         "bit, `tests/test_perf_equiv.cpp`), on the same grid:\n\n"
      << "| across | before ms | now ms | speedup | before, in flow steps | now, in flow steps | "
         "now Mvox/s | sdfToSdf alone ms | now vs sdfToSdf alone |\n"
      << "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n";
    for (const Row &r : rows)
        f << "| " << int(get(r, "resolution")) << " | " << fmt(get(r, "ms_rebuild_before")) << " | "
          << fmt(get(r, "ms_rebuild")) << " | " << fixed(get(r, "ratio_rebuild_speedup"), 1)
          << "x | " << fixed(get(r, "rebuild_before_in_flow_steps"), 1) << " | "
          << fixed(get(r, "rebuild_in_flow_steps"), 1) << " | " << fmt(get(r, "mvox_s_rebuild"))
          << " | " << fmt(get(r, "ms_sdftosdf")) << " | "
          << fixed(get(r, "ratio_rebuild_vs_sdftosdf"), 1) << "x faster |\n";

    f << "\n## Memory\n\n"
      << "| across | leaf nodes | grid (memUsage) MiB | peak RSS MiB | RSS at start MiB | grids "
         "held at peak | process peak MiB | 2 x grid + 64 MiB | dense float grid MiB | dense / "
         "peak RSS |\n"
      << "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n";
    for (const Row &r : rows)
        f << "| " << int(get(r, "resolution")) << " | " << fmt(get(r, "leaf_nodes"), 6) << " | "
          << mib(get(r, "grid_bytes")) << " | " << mib(get(r, "rss_peak_bytes")) << " | "
          << mib(get(r, "rss_base_bytes")) << " | " << fixed(get(r, "grid_copies_at_peak"), 1)
          << " | " << mib(get(r, "rss_process_peak_bytes")) << " | "
          << mib(2 * get(r, "grid_bytes") + 64 * 1048576.0) << " | " << mib(get(r, "dense_bytes"))
          << " | " << fixed(get(r, "dense_bytes") / get(r, "rss_peak_bytes"), 1) << "x |\n";
    f << "\n*Grids held at peak*: (peak RSS - RSS at start) / memUsage, how many band-sized "
         "buffers the solve holds at its peak (the grid, the step's second buffer, copies, "
         "allocator slack).\n";

    f << "\n## Time to solution\n\n"
      << "The paper's model (`--smoothing volume` on the sphere and the closed examples, `area` "
         "on the window: the default until 2026-12-18, now the bending model, its rows below) "
         "and default parameters otherwise (auto start: Zhao's flow from the hull, or a plane; "
         "coarse-to-fine), "
         "wall clock from `vsi_solve` to its result, until the flow converges (the zero set's "
         "mean speed below 2e-4 voxel per iteration) or settles (that speed no longer falling), "
         "the iteration cap, or "
      << o.ttsLimit
      << " s. Iterations: the finest level's (coarser levels: how many, their iterations "
         "together). Rows with `--stages N`: the same solve with super-steps of up to N "
         "stages (opt-in, docs/method.md); the speed is then per explicit step. "
      << (o.bendingIterations > 0
              ? "Rows with `--smoothing bending`: the bending model (docs/method.md), capped "
                "for this page at " +
                    std::to_string(o.bendingIterations) +
                    " outer iterations a level (`--iterations`; the default is 4000) and " +
                    fixed(o.bendingLimit, 0) +
                    " s (`--bending-limit`; tested after each outer iteration, so a run can "
                    "pass it by one): *iteration cap* or *time limit* there means not "
                    "solved, and its numbers are those of the state at the cap. "
                    "Iterations are outer iterations (a CG solve and a band rebuild each).\n\n"
              : std::string("\n\n"))
      << "| scene | across | seconds | stop | iterations (coarser: iterations) | Zhao "
         "iterations | max point residual (voxels) | rays hit | mean angle error (deg) | peak "
         "RSS MiB |\n"
      << "| --- | ---: | ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: |\n";
    auto ttsLine = [&](const std::string &name, const Row &r) {
        f << "| " << name << " | " << int(get(r, "resolution")) << " | "
          << fixed(get(r, "seconds"), 2) << " | " << stopName(get(r, "stop_reason")) << " | "
          << int(get(r, "iterations")) << " (" << int(get(r, "coarse_levels")) << ": "
          << int(get(r, "coarse_iterations")) << ") | " << int(get(r, "init_iterations")) << " | "
          << fixed(get(r, "max_point_residual_voxels"), 2) << " | " << int(get(r, "rays_hit"))
          << "/" << int(get(r, "rays_total")) << " | " << fixed(get(r, "mean_angle_deg"), 1)
          << " | " << mib(get(r, "rss_peak_bytes")) << " |\n";
    };
    for (const Row &r : rows)
        if (std::isfinite(get(r, "tts_seconds"))) {
            Row t;
            for (const auto &kv : r)
                if (kv.first.compare(0, 4, "tts_") == 0) t[kv.first.substr(4)] = kv.second;
            t["resolution"] = get(r, "resolution");
            ttsLine(o.scene == "sphere" ? "sphere" : o.scene, t);
        }
    for (const Row &r : rows)
        if (std::isfinite(get(r, "bending_tts_seconds"))) {
            Row t;
            for (const auto &kv : r)
                if (kv.first.compare(0, 12, "bending_tts_") == 0)
                    t[kv.first.substr(12)] = kv.second;
            t["resolution"] = get(r, "resolution");
            ttsLine((o.scene == "sphere" ? "sphere" : o.scene) + " `--smoothing bending`", t);
        }
    for (const auto &e : examples) ttsLine("`" + e.first + "`", e.second);

    // Targets.
    std::vector<Verdict> v;
    for (int N : {256, 512}) {
        const Row *r = nullptr;
        for (const Row &x : rows)
            if (int(get(x, "resolution")) == N) r = &x;
        if (!r) {
            v.push_back(
                {"full iteration >= 5x meanCurvature at " + std::to_string(N), "not measured", -1});
            continue;
        }
        const double a = get(*r, "ratio_iteration_vs_meancurvature"),
                     b = get(*r, "ratio_solver_vs_meancurvature"),
                     c = get(*r, "cpu_ratio_iteration_vs_meancurvature");
        v.push_back({"full iteration >= 5x meanCurvature at " + std::to_string(N),
                     fixed(a, 1) + "x (step + rays + amortised rebuild; in CPU time " +
                         fixed(c, 1) + "x); the solver's own loop: " + fixed(b, 1) + "x",
                     a >= 5 ? 1 : 0});
    }
    {
        double lo, hi, lo2, hi2, lo3, hi3;
        const double e = slope(rows, "ms_iteration", 128, &lo, &hi);
        const double e2 = slope(rows, "ms_solver_iteration", 128, &lo2, &hi2);
        const double e3 = slope(rows, "cpu_ms_iteration", 128, &lo3, &hi3);
        const bool full = hi >= 1024;
        v.push_back({"time per iteration grows no faster than N^2.2 from 128 to 1024",
                     std::isfinite(e)
                         ? "exponent " + fixed(e, 2) + " (full iteration; CPU time " +
                               fixed(e3, 2) + "), " + fixed(e2, 2) +
                               " (solver's loop); least squares over " + std::to_string(int(lo)) +
                               ".." + std::to_string(int(hi)) + (full ? "" : " (1024 not run)")
                         : std::string("needs two sizes >= 128"),
                     std::isfinite(e) ? (e <= 2.2 && full ? 1
                                         : e <= 2.2       ? -1
                                                          : 0)
                                      : -1});
    }
    {
        int ok = 1, n = 0;
        std::string m;
        for (const Row &r : rows) {
            const double lim = 2 * get(r, "grid_bytes") + 64 * 1048576.0,
                         rss = get(r, "rss_peak_bytes");
            if (!(rss > 0)) continue;
            ++n;
            if (rss > lim) ok = 0;
            m += (m.empty() ? "" : ", ") + std::to_string(int(get(r, "resolution"))) + ": " +
                 mib(rss) + " vs " + mib(lim) + " MiB";
        }
        v.push_back(
            {"peak RSS <= 2 x memUsage + 64 MiB", m.empty() ? "not measured" : m, n ? ok : -1});
        std::string d;
        int far = -1;
        for (const Row &r : rows) {
            const double q = get(r, "dense_bytes") / get(r, "rss_peak_bytes");
            if (!(q > 0)) continue;
            if (int(get(r, "resolution")) >= 512) far = (far != 0 && q >= 4) ? 1 : 0;
            d += (d.empty() ? "" : ", ") + std::to_string(int(get(r, "resolution"))) + ": " +
                 fixed(q, 1) + "x";
        }
        v.push_back({"peak RSS far below the dense grid (taken as: dense / peak RSS >= 4 from 512 "
                     "across)",
                     d.empty() ? "not measured" : "dense / peak RSS: " + d, far});
    }
    {
        const Row *w = nullptr, *ws = nullptr;
        for (const auto &e : examples)
            if (e.first.find("window") != std::string::npos &&
                int(get(e.second, "smoothing")) != VSI_SMOOTH_BENDING)
                (get(e.second, "stages") > 1 ? ws : w) = &e.second;
        if (w) {
            const double best = ws ? std::min(get(*w, "seconds"), get(*ws, "seconds")) : get(*w, "seconds");
            std::string m = fixed(get(*w, "seconds"), 2) + " s (" + stopName(get(*w, "stop_reason")) + ")";
            if (ws)
                m += "; with --stages " + std::to_string(int(get(*ws, "stages"))) + ": " +
                     fixed(get(*ws, "seconds"), 2) + " s (" + stopName(get(*ws, "stop_reason")) + ")";
            v.push_back(
                {"car window at " + std::to_string(int(get(*w, "resolution"))) + " across < 1 s",
                 m, best < 1 && int(get(*w, "resolution")) >= 128 ? 1 : 0});
        }
        else
            v.push_back({"car window at 128 across < 1 s", "not measured", -1});
        const Row *s = nullptr;
        for (const Row &r : rows)
            if (int(get(r, "resolution")) == 512 && std::isfinite(get(r, "tts_seconds"))) s = &r;
        if (s)
            v.push_back({"sphere at 512 across converged < 60 s",
                         fixed(get(*s, "tts_seconds"), 1) + " s, " +
                             (get(*s, "tts_converged") > 0 ? "converged" : "not converged"),
                         get(*s, "tts_seconds") < 60 && get(*s, "tts_converged") > 0 ? 1 : 0});
        else
            v.push_back({"sphere at 512 across converged < 60 s", "not measured", -1});
    }
    // The bending model's (issue 13): converged within the time, at 128
    // across (512 for the sphere), under its cap for this page.
    {
        auto solved = [&](const Row &r) {
            return fixed(get(r, "seconds"), 2) + " s, " + stopName(get(r, "stop_reason")) +
                   " after " + std::to_string(int(get(r, "iterations"))) + " outer iterations";
        };
        auto met = [&](const Row &r, double seconds) {
            return get(r, "converged") > 0 && get(r, "seconds") <= seconds ? 1 : 0;
        };
        const struct {
            const char *file, *what;
            double seconds;
        } ex[] = {{"window.txt", "car window (`examples/window.txt`)", 0.3},
                  {"object.txt", "`examples/object.txt`", 1},
                  {"sphere_octant.txt", "octant (`examples/sphere_octant.txt`)", 1}};
        for (const auto &x : ex) {
            const Row *b = nullptr;
            for (const auto &e : examples)
                if (e.first.find(x.file) != std::string::npos &&
                    int(get(e.second, "smoothing")) == VSI_SMOOTH_BENDING)
                    b = &e.second;
            const std::string t = std::string("bending: ") + x.what + " at 128 across <= " +
                                  fmt(x.seconds) + " s, converged";
            if (b && int(get(*b, "resolution")) == 128)
                v.push_back({t, solved(*b), met(*b, x.seconds)});
            else
                v.push_back({t, b ? "run at " + std::to_string(int(get(*b, "resolution"))) +
                                        " across only"
                                  : std::string("not measured"),
                             -1});
        }
        Row sb;
        for (const Row &r : rows)
            if (int(get(r, "resolution")) == 512 && std::isfinite(get(r, "bending_tts_seconds")))
                for (const auto &kv : r)
                    if (kv.first.compare(0, 12, "bending_tts_") == 0)
                        sb[kv.first.substr(12)] = kv.second;
        const std::string t = "bending: sphere at 512 across <= 10 s, converged";
        if (!sb.empty())
            v.push_back({t, solved(sb), met(sb, 10)});
        else
            v.push_back({t, "not measured", -1});
        // Peak RSS over every bending solve.
        int ok = 1, n = 0;
        std::string m;
        auto rss = [&](const std::string &name, const Row &r) {
            const double lim = 2 * get(r, "grid_bytes") + 64 * 1048576.0,
                         peak = get(r, "rss_peak_bytes");
            if (!(peak > 0) || !(lim > 0)) return;
            ++n;
            if (peak > lim) ok = 0;
            m += (m.empty() ? "" : ", ") + name + ": " + mib(peak) + " vs " + mib(lim) + " MiB";
        };
        if (!sb.empty()) rss("sphere 512", sb);
        for (const auto &e : examples)
            if (int(get(e.second, "smoothing")) == VSI_SMOOTH_BENDING)
                rss(e.first.substr(9, e.first.find('`') - 9), e.second);
        v.push_back({"bending: peak RSS <= 2 x the result's memUsage + 64 MiB",
                     m.empty() ? "not measured" : m, n ? ok : -1});
    }
    // Where the time goes, at the largest size measured.
    const Row *big = nullptr;
    for (const Row &r : rows)
        if (std::isfinite(get(r, "ms_iteration"))) big = &r;
    if (big) {
        const Row &r = *big;
        const double it = get(r, "ms_iteration");
        auto pc = [&](double v) { return fixed(100 * v / it, 1) + "%"; };
        f << "\n## Where the time goes (" << int(get(r, "resolution")) << " across)\n\n"
          << "- flow step with all terms: " << fmt(get(r, "ms_flow_step")) << " ms, "
          << pc(get(r, "ms_flow_step")) << " of the full iteration; in it, the normal term "
          << fmt(get(r, "ms_normal_term")) << " ms and the point term "
          << fmt(get(r, "ms_point_term")) << " ms (they act on the balls and the point "
          << "supports only, whose size does not grow with the grid);\n"
          << "- rays: " << fmt(get(r, "ms_rays")) << " ms (" << pc(get(r, "ms_rays")) << ");\n"
          << "- band rebuild: " << fmt(get(r, "ms_rebuild")) << " ms once every "
          << fmt(get(r, "rebuild_interval")) << " iterations, "
          << pc(get(r, "ms_rebuild_amortised")) << " amortised ("
          << fixed(get(r, "rebuild_in_flow_steps"), 1) << " flow steps; the sdfToSdf path cost "
          << fixed(get(r, "rebuild_before_in_flow_steps"), 1) << ");\n"
          << "- the solver's own loop costs "
          << fixed(100 * (get(r, "ms_solver_iteration") / it - 1), 0)
          << "% more than the full iteration (its bookkeeping: energy records with the volume, "
             "the rebuild test against a packed snapshot of the zero set, the ray hits);\n"
          << "- memory: the solve holds " << fixed(get(r, "grid_copies_at_peak"), 1)
          << " band-sized buffers at its peak (peak RSS less the process's RSS before the "
             "solve, over memUsage).\n";
    }
    f << "\n## Targets (issue 5; bending: issue 13)\n\n| target | measured | met |\n| --- | --- | --- |\n";
    for (const Verdict &x : v)
        f << "| " << x.target << " | " << x.measured << " | "
          << (x.met == 1   ? "yes"
              : x.met == 0 ? "**no**"
                           : "not measured")
          << " |\n";
    f << "\n![time and memory against resolution]("
      << (o.plot.find("docs/") == 0 ? o.plot.substr(5) : o.plot) << ")\n";
}

void writePlot(const Options &o, const std::vector<Row> &rows) {
    ensureDir(o.plot);
    bench::Panel time, mem;
    time.title = "TIME PER ITERATION";
    time.yLabel = "MS";
    time.xLabel = "VOXELS ACROSS";
    mem.title = "MEMORY";
    mem.yLabel = "MIB";
    mem.xLabel = "VOXELS ACROSS";
    auto series = [&](const std::string &label, unsigned rgb, const std::string &key, double scale,
                      bool dashed = false) {
        bench::Series s;
        s.label = label;
        s.rgb = rgb;
        s.dashed = dashed;
        for (const Row &r : rows) {
            s.x.push_back(get(r, "resolution"));
            s.y.push_back(get(r, key) * scale);
        }
        return s;
    };
    time.series.push_back(series("VSI FULL ITERATION", 0x1f5fbf, "ms_iteration", 1));
    time.series.push_back(series("VSI SOLVER", 0x2a9d3a, "ms_solver_iteration", 1));
    time.series.push_back(series("OPENVDB MEANCURVATURE", 0xd0302a, "ms_meancurvature", 1));
    time.series.push_back(series("VSI REBUILD", 0x8a4fbf, "ms_rebuild", 1));
    time.series.push_back(series("OPENVDB SDFTOSDF", 0xe08a1e, "ms_sdftosdf", 1));
    time.series.push_back(series("VSI BENDING CG ITERATION", 0x20a0a0, "ms_bending_cg", 1));
    // N^2 through the first full-iteration point.
    if (!rows.empty()) {
        bench::Series ref;
        ref.label = "N^2";
        ref.rgb = 0x888888;
        ref.dashed = true;
        const double x0 = get(rows[0], "resolution"), y0 = get(rows[0], "ms_iteration");
        for (const Row &r : rows) {
            const double x = get(r, "resolution");
            ref.x.push_back(x);
            ref.y.push_back(y0 * (x / x0) * (x / x0));
        }
        time.series.push_back(ref);
    }
    const double M = 1.0 / 1048576.0;
    mem.series.push_back(series("GRID MEMUSAGE", 0x1f5fbf, "grid_bytes", M));
    mem.series.push_back(series("PEAK RSS (SOLVE)", 0x2a9d3a, "rss_peak_bytes", M));
    mem.series.push_back(series("DENSE FLOAT GRID", 0xd0302a, "dense_bytes", M));
    {
        bench::Series lim = series("2 X GRID + 64 MIB", 0x888888, "grid_bytes", 2 * M, true);
        for (double &y : lim.y) y += 64;
        mem.series.push_back(lim);
    }
    for (const Row &r : rows) {
        time.xTicks.push_back(get(r, "resolution"));
        mem.xTicks.push_back(get(r, "resolution"));
    }
    const std::string err = bench::writeLogLogPng(o.plot, {time, mem}, 560, 420);
    if (!err.empty()) std::fprintf(stderr, "vsi_bench: plot: %s\n", err.c_str());
}

} // namespace

int main(int argc, char **argv) {
    openvdb::initialize();
    Options o = parseArgs(argc, argv);
    if (!o.childKind.empty()) {
        Row row;
        if (o.childKind == "size")
            row = measureSize(o, std::atoi(o.childArg.c_str()));
        else if (o.childKind == "tts")
            row = measureTts(o, std::atoi(o.childArg.c_str()));
        else if (o.childKind == "example")
            row = measureExample(o, o.childArg);
        else
            return 2;
        writeRow(row, o.rowOut);
        return 0;
    }
    for (int i = 0; i < argc; ++i)
        o.command += (i ? " " : "") + std::string(i ? argv[i] : "vsi_bench");
    const std::string loadStart = loadAverage();
    const double t0 = now();
    std::vector<Row> rows;
    for (int N : o.sizes) {
        std::fprintf(stderr, "vsi_bench: %d across ...", N);
        Row r;
        if (!runChild(o, "size", std::to_string(N), r, argv[0])) return 1;
        std::fprintf(
            stderr,
            " %.0f active voxels, full iteration %.2f ms (%.1f Mvox/s, %.1fx meanCurvature), "
            "rebuild %.1f ms, bending CG iteration %.2f ms (%.2fx the 19-point stencil), "
            "peak RSS %.1f MiB\n",
            get(r, "active_voxels"), get(r, "ms_iteration"), get(r, "mvox_s_iteration"),
            get(r, "ratio_iteration_vs_meancurvature"), get(r, "ms_rebuild"),
            get(r, "ms_bending_cg"), get(r, "ratio_bending_cg_vs_stencil19"),
            get(r, "rss_peak_bytes") / 1048576.0);
        rows.push_back(r);
    }
    // The size's row (a new one when that size was not measured).
    auto rowAt = [&rows](int N) -> Row & {
        for (Row &r : rows)
            if (int(get(r, "resolution")) == N) return r;
        rows.push_back(Row{{"resolution", double(N)}});
        return rows.back();
    };
    for (int N : o.ttsSizes) {
        std::fprintf(stderr, "vsi_bench: time to solution at %d ...", N);
        Row t;
        if (!runChild(o, "tts", std::to_string(N), t, argv[0])) return 1;
        std::fprintf(stderr, " %.2f s (%s)\n", get(t, "seconds"), stopName(get(t, "stop_reason")));
        Row &target = rowAt(N);
        for (const char *k :
             {"seconds", "converged", "stop_reason", "iterations", "init_iterations",
              "coarse_levels", "coarse_iterations", "max_point_residual_voxels", "rays_hit",
              "rays_total", "mean_angle_deg", "rss_peak_bytes"})
            target[std::string("tts_") + k] = get(t, k);
    }
    // The same sizes with the bending model, capped.
    const Options ob = bendingOptions(o);
    for (int N : o.bendingIterations > 0 ? o.ttsSizes : std::vector<int>()) {
        std::fprintf(stderr, "vsi_bench: bending time to solution at %d ...", N);
        Row t;
        if (!runChild(ob, "tts", std::to_string(N), t, argv[0])) return 1;
        std::fprintf(stderr, " %.2f s (%s)\n", get(t, "seconds"), stopName(get(t, "stop_reason")));
        Row &target = rowAt(N);
        for (const auto &kv : t)
            if (kv.first != "resolution") target["bending_tts_" + kv.first] = kv.second;
    }
    std::sort(rows.begin(), rows.end(), [](const Row &a, const Row &b) {
        return get(a, "resolution") < get(b, "resolution");
    });
    std::vector<std::pair<std::string, Row>> examples;
    if (o.examples) {
        for (const char *name : {"object.txt", "sphere_octant.txt", "window.txt"}) {
            const std::string path = o.examplesDir + "/" + name;
            if (access(path.c_str(), R_OK) != 0) continue;
            // Variants: 1 stage, --stages N, the bending model (stages 0 here).
            std::vector<int> variants{1};
            if (o.exampleStages > 1) variants.push_back(o.exampleStages);
            if (o.bendingIterations > 0) variants.push_back(0);
            for (int stages : variants) {
                std::fprintf(stderr, "vsi_bench: %s at %d, %s ...", name, o.exampleResolution,
                             stages ? (std::to_string(stages) + " stage(s)").c_str()
                                    : "bending");
                Options oc = stages ? o : ob;
                oc.stages = std::max(1, stages);
                // The explicit variants: the paper's model (area on the
                // window's open plane start, at fixed volume on the closed
                // ones: the default until 2026-12-18, now bending).
                const bool open = std::string(name) == "window.txt";
                if (stages) oc.smoothing = open ? VSI_SMOOTH_AREA : VSI_SMOOTH_VOLUME;
                Row e;
                if (!runChild(oc, "example", path, e, argv[0])) return 1;
                std::fprintf(stderr, " %.2f s (%s)\n", get(e, "seconds"),
                             stopName(get(e, "stop_reason")));
                const std::string paper = open ? "` `--smoothing area" : "` `--smoothing volume";
                examples.emplace_back(std::string("examples/") + name +
                                          (stages > 1    ? paper + " --stages " + std::to_string(stages)
                                           : stages == 0 ? std::string("` `--smoothing bending")
                                                         : paper),
                                      e);
            }
        }
    }
    writeCsv(o.csv, rows, kColumns);
    if (!examples.empty()) {
        std::vector<Row> er;
        for (auto &e : examples) er.push_back(e.second);
        writeCsv(o.examplesCsv, er,
                 {"resolution", "stages", "smoothing", "seconds", "converged", "stop_reason", "iterations",
                  "coarse_levels", "coarse_iterations", "init_iterations", "seconds_init",
                  "seconds_flow", "active_voxels", "grid_bytes", "rss_peak_bytes",
                  "max_point_residual_voxels", "mean_angle_deg", "rays_hit", "rays_total"});
    }
    writeMarkdown(o, rows, examples, loadStart, loadAverage(), now() - t0);
    writePlot(o, rows);
    std::fprintf(stderr, "vsi_bench: wrote %s, %s, %s\n", o.csv.c_str(), o.markdown.c_str(),
                 o.plot.c_str());
    return 0;
}
