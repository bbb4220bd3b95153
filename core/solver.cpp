// The solver driver (see solver.hpp and docs/method.md).
#include "solver.hpp"

#include "hull.hpp"
#include "initial_surface.hpp"
#include "step_settings.hpp"
#include "summary.hpp"
#include "narrowband/bending.hpp"
#include "narrowband/narrowband.hpp"

#include <tbb/global_control.h>

#include <unistd.h>
#ifdef __GLIBC__
#include <malloc.h>
#endif

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <memory>
#include <optional>
#include <sstream>

namespace vsi {

using nb::Coord;
using nb::CoordBBox;
using openvdb::FloatGrid;

namespace {

double now() {
    using namespace std::chrono;
    return duration<double>(steady_clock::now().time_since_epoch()).count();
}

// A numerical fault: its kind (vsi_summary.fault_code) and its message.
struct Fault {
    vsi_fault code = VSI_FAULT_NONE;
    std::string what;
    bool any() const { return code != VSI_FAULT_NONE; }
};

// The stop rule (docs/method.md) on samples of the zero set's mean speed,
// in voxels per explicit step, each weighted by the flow time it stands for:
// calm, the speed under the tolerance for 3 units in a row; or settled, no
// longer falling: its mean over the last 20 units within 3% of the 20 before
// and under ten times the tolerance (the normal term keeps a floor of ~1e-3
// voxel per step in place). The largest speed is not used: the ball voxels
// jump as the ray hits move between voxels.
class StopRule {
public:
    explicit StopRule(double tol) : tol_(tol) {}
    void add(double weight, double meanSpeed) {
        samples_.emplace_back(weight, meanSpeed);
        calmW_ = meanSpeed < tol_ ? calmW_ + weight : 0;
        const size_t ns = samples_.size();
        // Two windows of 20 units each, back from the last sample.
        size_t k = ns;
        double wa = 0, wb = 0;
        while (k > 0 && wa < 20) wa += samples_[--k].first;
        const size_t ka = k;
        while (k > 0 && wb < 20) wb += samples_[--k].first;
        if (calmW_ < 3 && wa >= 20 && wb >= 20 && tol_ > 0) {
            double A = 0, B = 0;
            for (size_t q = ka; q < ns; ++q) A += samples_[q].first * samples_[q].second;
            for (size_t q = k; q < ka; ++q) B += samples_[q].first * samples_[q].second;
            // ... and slow: a front in steady travel (a shrinking start)
            // does not fall either.
            if (A * wb >= 0.97 * B * wa && A < 10 * tol_ * wa) settled_ = true;
        }
    }
    bool calm() const { return calmW_ >= 3; }
    bool settled() const { return settled_; }

private:
    double tol_;
    std::vector<std::pair<double, double>> samples_; // (weight, speed)
    double calmW_ = 0;
    bool settled_ = false;
};

// The stage count of the next super-step: up while the zero set moves under
// half a voxel an iteration at its fastest, halved above one voxel (the band
// is rebuilt when it has moved max(1, W-3) voxels; a super-step must not
// carry it out of the band).
int adaptStages(int S, int sMax, double maxChange) {
    if (maxChange > 1.0) return std::max(1, S / 2);
    if (maxChange < 0.5 && S < sMax) return S + 1;
    return S;
}

// The energy (13): wN E_N + E_P (weight in ePoint) + alpha area.
double totalEnergy(const nb::StepParams &sp, const nb::StepStats &st) {
    return sp.wNormal * st.eNormal + st.ePoint + sp.alpha * st.area;
}

vsi_energy_record energyRecord(int it, double time, double eNormal, double ePoint, double area,
                               double eTotal, double volume, double maxSpeed, double meanSpeed,
                               int raysHit) {
    vsi_energy_record r{};
    r.iteration = it;
    r.time = time;
    r.e_normal = eNormal;
    r.e_point = ePoint;
    r.area = area;
    r.e_total = eTotal;
    r.volume = volume;
    r.max_speed = maxSpeed;
    r.mean_speed = meanSpeed;
    r.rays_hit = raysHit;
    return r;
}

class Solver {
public:
    Solver(const vsi_problem &p, vsi_progress_fn fn, void *user)
        : prob_(p), par_(p.params), progress_(fn), user_(user) {}

    vsi_status run(vsi_result **out);
    /// Validation, domain and the memory estimate only: no grid is made.
    vsi_status check() { return setup(); }

private:
    double P(vsi_param k) const { return par_[k]; }
    vsi_status setup();
    vsi_status initialSurface();
    bool zhaoFlow();
    double worstPointResidual() const;
    void mainFlow();
    void explicitFlow(vsi_smoothing sm);
    void bendingFlow();
    double setTimeStep(nb::StepParams &sp, const nb::DistanceField *df, int S) const;
    void convect();
    vsi_init resolveInit() const;
    vsi_smoothing resolveSmoothing() const;
    Fault checkFault(const nb::StepStats &st, bool precondition, double etot, double e0,
                     double area0, int it) const;
    nb::RebuildOptions rebuildOptions(int extra) const;
    void rebuild(int extra = 0);
    void rebuild(const nb::RebuildOptions &o);
    void findBalls();
    bool report(vsi_stage stage, int it, int maxIt);
    vsi_result *makeResult();

    const vsi_problem &prob_;
    Params par_;
    vsi_progress_fn progress_;
    void *user_;

    std::vector<Vec3> points_;
    std::vector<size_t> rays_; // constraint indices of ray constraints
    Vec3 dmin_{0.0}, dmax_{0.0};
    double h_ = 0, L_ = 0;
    int W_ = 4;
    CoordBBox interior_, box_;
    openvdb::BBoxd worldBox_;

    FloatGrid::Ptr phi_;
    std::vector<nb::PointKernel> kernels_;
    nb::Workspace ws_;
    std::vector<nb::Ball> balls_;
    int raysHit_ = 0;

    vsi_summary sum_{};
    std::vector<vsi_energy_record> energies_;
    vsi_progress prog_{};
    double t0_ = 0;
    bool cancelled_ = false;
    Fault fault_;
    /// The bending model's final (E, E_N, E_P): its own energy, not the area model's.
    std::optional<std::array<double, 3>> bendingEnergies_;
};

vsi_status Solver::setup() {
    for (size_t i = 0; i < prob_.constraints.size(); ++i) {
        const Constraint &c = prob_.constraints[i];
        if (c.kind == VSI_POINT)
            points_.push_back(c.position);
        else
            rays_.push_back(i);
    }
    const bool userInit = P(VSI_PARAM_INIT) == VSI_INIT_USER;
    if (points_.empty() && !userInit)
        return setError(VSI_ERR_INVALID_ARGUMENT,
                        "no point constraint: normals alone fix no depth; give at least one "
                        "point or an initial surface");
    // Domain.
    if (prob_.hasDomain) {
        dmin_ = prob_.domainMin;
        dmax_ = prob_.domainMax;
    } else if (!points_.empty()) {
        dmin_ = dmax_ = points_[0];
        for (const Vec3 &p : points_) {
            dmin_ = openvdb::math::minComponent(dmin_, p);
            dmax_ = openvdb::math::maxComponent(dmax_, p);
        }
        const Vec3 e0 = dmax_ - dmin_;
        const double E = std::max(e0[0], std::max(e0[1], e0[2]));
        if (!(E > 0))
            return setError(VSI_ERR_INVALID_ARGUMENT,
                            "all points coincide: cannot infer a domain; add a domain record "
                            "(vsi_set_domain)");
        const double m = P(VSI_PARAM_DOMAIN_MARGIN) * E + 1e-9 * E;
        dmin_ -= Vec3(m);
        dmax_ += Vec3(m);
    } else {
        if (!prob_.initGrid)
            return setError(VSI_ERR_INVALID_ARGUMENT,
                            "a problem without points and without an initial grid needs a "
                            "domain (vsi_set_domain)");
        const CoordBBox b = prob_.initGrid->evalActiveVoxelBoundingBox();
        const openvdb::BBoxd wb = prob_.initGrid->transform().indexToWorld(b);
        dmin_ = wb.min();
        dmax_ = wb.max();
    }
    const Vec3 ext = dmax_ - dmin_;
    L_ = std::max(ext[0], std::max(ext[1], ext[2]));
    h_ = P(VSI_PARAM_VOXEL_SIZE) > 0 ? P(VSI_PARAM_VOXEL_SIZE) : L_ / P(VSI_PARAM_RESOLUTION);
    if (!(h_ > 0) || !std::isfinite(h_))
        return setError(VSI_ERR_INVALID_ARGUMENT, "degenerate domain: voxel size is zero");
    W_ = int(P(VSI_PARAM_BAND_HALF_WIDTH));
    double cells = 1;
    Coord lo, hi;
    for (int a = 0; a < 3; ++a) {
        double l = std::floor(dmin_[a] / h_), u = std::ceil(dmax_[a] / h_);
        const double need = 2 * W_ + 4;
        if (u - l < need) {
            const double grow = std::ceil((need - (u - l)) / 2);
            l -= grow;
            u += grow;
        }
        if (std::fabs(l) > 1e8 || std::fabs(u) > 1e8)
            return setError(VSI_ERR_INVALID_ARGUMENT,
                            "voxel size too small for the domain (index range beyond 1e8)");
        lo[a] = int(l);
        hi[a] = int(u);
        cells *= (u - l + 1);
    }
    interior_ = CoordBBox(lo, hi);
    box_ = interior_;
    box_.expand(2); // the Neumann ghost layer
    worldBox_ =
        openvdb::BBoxd(Vec3(lo.x(), lo.y(), lo.z()) * h_, Vec3(hi.x(), hi.y(), hi.z()) * h_);

    // Memory estimate, refused before any allocation: a surface as large as
    // the box's faces, (2W+3) voxels thick, ~40 bytes a band voxel (phi, the
    // step's buffer, leaf overhead, the distance field of Zhao's flow), plus
    // the leaf-block scan of the initial sampling.
    const Coord d = interior_.dim();
    const double faces =
        2.0 * (double(d.x()) * d.y() + double(d.y()) * d.z() + double(d.x()) * d.z());
    const double bytes = faces * (2 * W_ + 3) * 40.0 + cells / 512.0 * 32.0;
    double limit = P(VSI_PARAM_MEMORY_LIMIT_MB) * 1024.0 * 1024.0;
    if (limit <= 0) limit = 0.8 * double(sysconf(_SC_PHYS_PAGES)) * double(sysconf(_SC_PAGE_SIZE));
    if (bytes > limit) {
        std::ostringstream m;
        m << "the grid would need about " << std::llround(bytes / 1048576.0) << " MiB (" << d.x()
          << " x " << d.y() << " x " << d.z() << " voxels of size " << h_
          << "), above the limit of " << std::llround(limit / 1048576.0)
          << " MiB; lower the resolution or raise the voxel size";
        return setError(VSI_ERR_OUT_OF_MEMORY, m.str());
    }
    kernels_ = pointKernels(points_, par_, h_);
    sum_.voxel_size = h_;
    for (int a = 0; a < 3; ++a) {
        sum_.domain_min[a] = lo[a] * h_;
        sum_.domain_max[a] = hi[a] * h_;
    }
    sum_.rays_total = int(rays_.size());
    return VSI_OK;
}

nb::RebuildOptions Solver::rebuildOptions(int extra) const {
    nb::RebuildOptions o;
    o.halfWidth = W_;
    o.box = box_;
    o.extraDilation = extra;
    return o;
}

void Solver::rebuild(int extra) { rebuild(rebuildOptions(extra)); }

void Solver::rebuild(const nb::RebuildOptions &o) {
    ws_.invalidate();
    nb::rebuildBandInPlace(*phi_, o);
    nb::applyNeumann(*phi_, interior_);
#ifdef __GLIBC__
    // Give the rebuild's freed nodes back to the system: without it the
    // resident set creeps up rebuild after rebuild (docs/method.md, Band
    // rebuild).
    malloc_trim(0);
#endif
}

vsi_status Solver::initialSurface() {
    const vsi_init init = resolveInit();
    sum_.init_used = init;
    const InitialSurface *start = findInitialSurface(init);
    if (!start) return setError(VSI_ERR_INVALID_ARGUMENT, "unknown initial surface");
    const InitContext ctx{prob_, points_, rays_, dmin_, dmax_, h_, W_, box_};
    std::string error;
    phi_ = start->build(ctx, &error);
    if (!phi_) return setError(VSI_ERR_INVALID_ARGUMENT, error);
    if (start->zhaoFlow) {
        rebuild();
        if (!zhaoFlow()) return VSI_ERR_NUMERICAL;
    }
    // The bending model's start is rebuilt as its steps are: where the band
    // reaches the faces, the voxels near a face keep their values (free
    // faces; a start rebuilt by the sweep took 11-15 fine steps to relax
    // there: docs/method.md, "A level's start at the free faces").
    const bool freeFaces =
        resolveSmoothing() == VSI_SMOOTH_BENDING && nb::reachesFaces(*phi_, interior_);
    rebuild(freeFaces ? nb::bendingRebuild(rebuildOptions(0), interior_, true) : rebuildOptions(0));
    if (phi_->activeVoxelCount() == 0)
        return setError(VSI_ERR_INVALID_ARGUMENT,
                        "the initial surface does not cross the domain: no band voxel");

    convect();
    return VSI_OK;
}

// AUTO: Zhao's enclosing start for a set of 3 or more points with depth (its
// third extent above a tenth of its first), else the plane.
vsi_init Solver::resolveInit() const {
    const vsi_init init = vsi_init(int(P(VSI_PARAM_INIT)));
    if (init != VSI_INIT_AUTO) return init;
    if (points_.size() >= 3) {
        const PointSpread s = pointSpread(points_);
        if (s.extent[2] > 0.1 * s.extent[0]) return VSI_INIT_ZHAO;
    }
    return VSI_INIT_PLANE;
}

// Passive convection (16): phi0 + c d |grad phi0| keeps the points on the
// zero set and moves the rest by c*d (c > 0 moves it inwards).
void Solver::convect() {
    const double c = P(VSI_PARAM_CONVECT);
    if (c == 0 || points_.empty()) return;
    nb::DistanceField df = nb::distanceField(*phi_, points_);
    const int extra = int(std::ceil(std::fabs(c) * df.maxInterfaceD / h_)) + 1;
    phi_ = nb::rebuildBand(*phi_, rebuildOptions(extra));
    df = nb::distanceField(*phi_, points_);
    nb::convect(*phi_, df, c);
    phi_ = nb::rebuildBand(*phi_, rebuildOptions(0));
    nb::applyNeumann(*phi_, interior_);
}

bool Solver::report(vsi_stage stage, int it, int maxIt) {
    prog_.stage = stage;
    prog_.iteration = it;
    prog_.max_iterations = maxIt;
    prog_.rays_hit = raysHit_;
    prog_.rays_total = int(rays_.size());
    prog_.elapsed_seconds = now() - t0_;
    if (progress_ && progress_(&prog_, user_) != 0) {
        cancelled_ = true;
        return false;
    }
    return true;
}

// Zhao's distance-potential flow (15) from the enclosing surface. On sparse
// points it passes through them and then keeps shrinking between them, so it
// stops as soon as every point is within half a voxel of the zero set (or at
// equilibrium, or at the cap).
// The largest |phi(y)| over the points, in voxels.
double Solver::worstPointResidual() const {
    double worst = 0;
    for (const Vec3 &y : points_) worst = std::max(worst, std::fabs(nb::sample(*phi_, y)) / h_);
    return worst;
}

bool Solver::zhaoFlow() {
    const int cap = int(P(VSI_PARAM_INIT_ITERATIONS));
    nb::DistanceField df = nb::distanceField(*phi_, points_);
    double moved = 0, t = 0;
    int sinceRebuild = 0;
    const double rebuildAt = std::max(1.0, W_ - 2.0);
    // The state closest to the points so far (smallest worst |phi(y)|):
    // where the flow never gets every point within half a voxel (points on
    // a patch, where it shrinks past some), that state is the start.
    FloatGrid::Ptr best;
    double bestWorst = std::numeric_limits<double>::max();
    int it = 0;
    for (; it < cap; ++it) {
        if (phi_->activeVoxelCount() == 0) break; // shrunk away: keep the best
        nb::StepParams sp = zhaoStepParams(interior_);
        sp.dt = nb::stableDt(h_, df.maxInterfaceD, 1.0, P(VSI_PARAM_CFL));
        const bool check = it % 10 == 0;
        sp.measureChange = check;
        nb::StepStats st = nb::flowStep(*phi_, sp, {}, {}, &df, ws_);
        if (!st.finite || st.maxKernelMove > 2.0) {
            fault_.code = st.finite ? VSI_FAULT_UNSTABLE : VSI_FAULT_NOT_FINITE;
            fault_.what = (st.finite ? "unstable: the front moved " +
                                           std::to_string(st.maxKernelMove) + " voxels in one step"
                                     : std::string("NaN or infinity in phi")) +
                          " during Zhao's flow at iteration " + std::to_string(it) +
                          " (cfl = " + std::to_string(P(VSI_PARAM_CFL)) + ")";
            nb::undoStep(ws_); // the last good state
            return false;
        }
        t += sp.dt;
        moved += st.maxKernelMove;
        ++sinceRebuild;
        prog_.time = t;
        prog_.area = st.area;
        prog_.e_point = st.ePoint;
        prog_.e_total = st.ePoint;
        prog_.max_speed = st.maxKernelMove;
        if (moved >= rebuildAt || sinceRebuild >= 50) {
            rebuild();
            df = nb::distanceField(*phi_, points_);
            moved = 0;
            sinceRebuild = 0;
        }
        if (check) {
            const double worst = worstPointResidual();
            if (worst < bestWorst) {
                bestWorst = worst;
                best = phi_->deepCopy();
            }
            if (worst < 0.5) {
                ++it;
                break;
            }
            if (st.meanChange < P(VSI_PARAM_TOLERANCE)) {
                ++it;
                break;
            }
        }
        if (!report(VSI_STAGE_INIT, it, cap)) {
            ++it;
            break;
        }
    }
    sum_.init_iterations = it;
    if (best) phi_ = best;
    rebuild();
    return true;
}

void Solver::findBalls() {
    balls_.clear();
    raysHit_ = 0;
    const double r = ballRadius(par_, h_);
    for (size_t i : rays_) {
        const Constraint &c = prob_.constraints[i];
        nb::RayHit hit = nb::firstCrossing(*phi_, c.position, c.direction, worldBox_);
        if (!hit.hit) continue;
        ++raysHit_;
        balls_.push_back(nb::Ball{hit.position, c.normal, r});
    }
}

// AUTO: bending, the accuracy study's pick on each of its scenes, open and
// closed (docs/accuracy.md; until 2026-12-18 the paper's area smoothing, at
// fixed volume for a closed start).
vsi_smoothing Solver::resolveSmoothing() const {
    const vsi_smoothing sm = vsi_smoothing(int(P(VSI_PARAM_SMOOTHING)));
    return sm == VSI_SMOOTH_AUTO ? VSI_SMOOTH_BENDING : sm;
}

// Why the step just taken is a fault ("" if it is not): a non-finite phi or
// energy, a front moved more than two voxels (a stable explicit step moves it
// well under one; a super-step: its measured motion), an energy or area blown
// up, or a surface that vanished.
Fault Solver::checkFault(const nb::StepStats &st, bool precondition, double etot, double e0,
                         double area0, int it) const {
    const std::string at = " at iteration " + std::to_string(it);
    const std::string cfl =
        " (time step too large? cfl = " + std::to_string(P(VSI_PARAM_CFL)) + ")";
    const double move = precondition ? st.maxChange : st.maxKernelMove;
    if (!st.finite || !std::isfinite(etot))
        return {VSI_FAULT_NOT_FINITE, "NaN or infinity in phi" + at + cfl};
    if (move > 2.0)
        return {VSI_FAULT_UNSTABLE, "unstable: the front moved " + std::to_string(move) +
                                        " voxels in one step" + at + cfl};
    if (etot > 1e3 * std::max(e0, 1e-30) + 1e-30 || st.area > 100 * area0)
        return {VSI_FAULT_ENERGY, "energy blew up" + at + " (E = " + std::to_string(etot) +
                                      ", started at " + std::to_string(e0) + ")"};
    if (area0 > 0 && st.area < 1e-6 * area0)
        return {VSI_FAULT_VANISHED, "the surface vanished" + at};
    return {};
}

// The iteration's time step for S stages (sp.dt, stages, normal sub-steps);
// returns the explicit steps it stands for. The bulk step is limited by alpha
// (and Zhao's term); the normal term, on the balls only, is sub-cycled within
// it (explicit) or slowed to it by its mobility (with stages).
double Solver::setTimeStep(nb::StepParams &sp, const nb::DistanceField *df, int S) const {
    const double alpha = sp.alpha;
    const double b = alpha + (df ? sp.wZhao * df->maxInterfaceD : 0.0);
    const double a = (df ? sp.wZhao : 0.0) + nb::smoothingAdvection(sp);
    sp.stages = 1;
    nb::setTimeStep(sp, h_, b, a, !balls_.empty(), P(VSI_PARAM_CFL));
    const double dt1 = sp.dt;
    if (S > 1) {
        sp.stages = S;
        nb::setTimeStep(sp, h_, b, a, !balls_.empty(), P(VSI_PARAM_CFL));
    }
    return sp.dt / dt1;
}

// The main flow (14): the smoothing model's own loop (docs/architecture.md,
// "How to add a smoothing model").
void Solver::mainFlow() {
    const vsi_smoothing sm = resolveSmoothing();
    sum_.smoothing_used = sm;
    if (sm == VSI_SMOOTH_BENDING)
        bendingFlow();
    else
        explicitFlow(sm);
}

// The explicit models (area, volume): flowStep to equilibrium.
void Solver::explicitFlow(vsi_smoothing sm) {
    ws_.invalidate(); // phi_ may have been replaced since (convection, best start)
    const int cap = int(P(VSI_PARAM_MAX_ITERATIONS));
    const int every = int(P(VSI_PARAM_RECORD_EVERY));
    const int pt = int(P(VSI_PARAM_POINT_TERM));

    nb::StepParams sp = flowStepParams(par_, L_, h_, sm, interior_);
    std::unique_ptr<nb::DistanceField> df;
    if (pt == nb::POINT_ZHAO) df.reset(new nb::DistanceField(nb::distanceField(*phi_, points_)));
    const std::vector<nb::PointKernel> &kern = kernels_;
    sp.pointStiffness = nb::pointStiffness(sp, kern);

    findBalls();
    nb::StepStats s0 = nb::evaluateEnergies(*phi_, sp, balls_, kern, df.get());
    const double e0 = totalEnergy(sp, s0);
    const double area0 = s0.area;
    sp.kappaBar = s0.area > 0 ? s0.kappaArea / s0.area : 0.0;
    double moved = 0, t = 0;
    int sinceRebuild = 0, it = 0;
    const double rebuildAt = std::max(1.0, W_ - 3.0);
    // The band is rebuilt when the zero set has moved max(1, W-3) voxels
    // since the last rebuild (against that state, every 5 iterations), or
    // after 200 iterations (docs/method.md, Band rebuild).
    nb::FrontSnapshot atRebuild;
    nb::snapshotFront(*phi_, atRebuild, rebuildAt + 1);
    sum_.stop_reason = VSI_STOP_MAX_ITERATIONS;
    const double tol = P(VSI_PARAM_TOLERANCE);
    // Stages (docs/method.md): an iteration is one RKL1 super-step of S
    // stages, S adapted to the zero set's motion between 1 and sMax.
    const int sMax = int(P(VSI_PARAM_MAX_STAGES));
    // With stages the flow is preconditioned: every term in every stage,
    // each voxel's speed scaled by its mobility (docs/method.md).
    sp.precondition = sMax > 1;
    int S = 1;
    // The stop rule's samples: with one stage, one a record, each of weight
    // 1; with stages, one an iteration, weighted by the flow time it stands
    // for in units of 10 explicit steps (the default record interval).
    StopRule stop(tol);
    for (; it < cap; ++it) {
        const double equiv = setTimeStep(sp, df.get(), S);
        const bool rec = it % every == 0;
        const bool sample = rec || sMax > 1;
        sp.measureChange = sample;
        const double volBefore = rec ? enclosedVolume(*phi_, interior_) : 0.0;
        nb::StepStats st = nb::flowStep(*phi_, sp, balls_, kern, df.get(), ws_);
        const double etot = totalEnergy(sp, st);
        // A fault takes the step back: phi stays the last good state.
        fault_ = checkFault(st, sp.precondition, etot, e0, area0, it);
        if (fault_.any()) {
            nb::undoStep(ws_);
            break;
        }
        t += sp.dt;
        ++sinceRebuild;
        // With stages, tested every iteration, and not on the point
        // supports, where the pulls make new crossings (as in the flow
        // step's own motion test; its workspace made their mask).
        if (sinceRebuild % 5 == 0 || S > 1)
            moved = nb::maxInterfaceChange(
                *phi_, atRebuild, sMax > 1 && ws_.pointMaskMade ? &ws_.pointMask : nullptr);
        sp.kappaBar = st.area > 0 ? st.kappaArea / st.area : 0.0;
        const double vMax = st.maxChange / equiv, vMean = st.meanChange / equiv;
        if (rec) {
            energies_.push_back(energyRecord(it, t - sp.dt, st.eNormal, st.ePoint, st.area, etot,
                                             volBefore, vMax, vMean, raysHit_));
            prog_.max_speed = vMax;
            prog_.mean_speed = vMean;
        }
        if (sample) stop.add(sMax > 1 ? equiv / 10.0 : 1.0, vMean);
        prog_.time = t;
        prog_.e_total = etot;
        prog_.e_normal = st.eNormal;
        prog_.e_point = st.ePoint;
        prog_.area = st.area;
        if (moved >= rebuildAt || sinceRebuild >= 200) {
            atRebuild.release(); // not held through the rebuild
            rebuild();
            if (df) *df = nb::distanceField(*phi_, points_);
            nb::snapshotFront(*phi_, atRebuild, rebuildAt + 1);
            moved = 0;
            sinceRebuild = 0;
        }
        findBalls();
        if (sMax > 1) S = adaptStages(S, sMax, st.maxChange);
        if (stop.calm() || stop.settled()) {
            sum_.stop_reason = stop.calm() ? VSI_STOP_CONVERGED : VSI_STOP_SETTLED;
            ++it;
            break;
        }
        if (!report(VSI_STAGE_FLOW, it, cap)) {
            sum_.stop_reason = VSI_STOP_CANCELLED;
            ++it;
            break;
        }
    }
    sum_.iterations = it;
    if (fault_.any()) sum_.stop_reason = VSI_STOP_FAULT;
}

// The bending model (narrowband/bending.hpp): linearly implicit steps, the
// band rebuilt and the rays re-intersected between them.
void Solver::bendingFlow() {
    nb::BendingParams bp = bendingParams(par_, L_, h_, rebuildOptions(0), interior_, worldBox_);
    if (prob_.refinement) bp.distanceWeight = nb::kDistanceWeightRefine;
    std::vector<nb::BendingRay> rays;
    for (size_t i : rays_) {
        const Constraint &c = prob_.constraints[i];
        rays.push_back(nb::BendingRay{c.position, c.direction, c.normal, c.kind == VSI_CONTOUR});
    }
    ws_.invalidate();
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const nb::BendingStats st =
        nb::bendingFlow(*phi_, bp, points_, rays, [&](const nb::BendingProgress &g) {
            prog_.max_speed = g.motionMax;
            prog_.mean_speed = g.motionMean;
            prog_.e_point = g.ePoint;
            prog_.e_normal = g.eNormal;
            prog_.e_total = g.eBend + g.ePoint + g.eNormal;
            raysHit_ = g.raysHit;
            // One record per outer step: max_speed is the solve's largest change
            // near the zero set, mean_speed the zero set's mean motion (rebuilt to
            // rebuilt); neither the flow time nor the area is measured per step.
            energies_.push_back(energyRecord(g.iteration, nan, g.eNormal, g.ePoint, nan,
                                             prog_.e_total, enclosedVolume(*phi_, interior_),
                                             g.motionMax, g.motionMean, g.raysHit));
            return report(VSI_STAGE_FLOW, g.iteration, bp.maxIterations);
        });
    sum_.iterations = st.iterations;
    bendingEnergies_ = {st.last.eBend + st.last.ePoint + st.last.eNormal, st.last.eNormal,
                        st.last.ePoint};
    if (!st.fault.empty())
        fault_ = {st.faultKind == nb::BendingFault::Vanished ? VSI_FAULT_VANISHED
                                                             : VSI_FAULT_NOT_FINITE,
                  st.fault};
    sum_.stop_reason = fault_.any()   ? VSI_STOP_FAULT
                       : st.cancelled ? VSI_STOP_CANCELLED
                       : st.converged ? VSI_STOP_CONVERGED
                       : st.settled   ? VSI_STOP_SETTLED
                                      : VSI_STOP_MAX_ITERATIONS;
}

vsi_result *Solver::makeResult() {
    std::unique_ptr<vsi_result> r(new vsi_result_s());
    // A final rebuild gives a clean signed distance band for the writers.
    if (!fault_.any()) rebuild();
    phi_->setName("surface");
    phi_->setGridClass(openvdb::GRID_LEVEL_SET);
    r->grid = phi_;
    r->constraints = prob_.constraints;
    r->params = par_;
    r->residuals = computeResiduals(*phi_, prob_.constraints);
    // Final energies on the returned state.
    nb::StepParams sp = flowStepParams(par_, L_, h_, sum_.smoothing_used, interior_);
    std::unique_ptr<nb::DistanceField> df;
    if (sp.pointTerm == nb::POINT_ZHAO)
        df.reset(new nb::DistanceField(nb::distanceField(*phi_, points_)));
    findBalls();
    nb::StepStats st = nb::evaluateEnergies(*phi_, sp, balls_, kernels_, df.get());
    sum_.e_normal = st.eNormal;
    sum_.e_point = st.ePoint;
    sum_.area = st.area;
    sum_.e_total = totalEnergy(sp, st);
    if (bendingEnergies_) {
        sum_.e_total = (*bendingEnergies_)[0];
        sum_.e_normal = (*bendingEnergies_)[1];
        sum_.e_point = (*bendingEnergies_)[2];
    }
    sum_.volume = enclosedVolume(*phi_, interior_);
    sum_.converged = sum_.stop_reason == VSI_STOP_CONVERGED || sum_.stop_reason == VSI_STOP_SETTLED;
    sum_.active_voxels = phi_->activeVoxelCount();
    sum_.grid_bytes = phi_->memUsage();
    summariseResiduals(r->residuals, sum_);
    if (fault_.any()) std::snprintf(sum_.fault, sizeof sum_.fault, "%s", fault_.what.c_str());
    sum_.fault_code = fault_.code;
    // The last record: the returned state.
    energies_.push_back(energyRecord(sum_.iterations, prog_.time, sum_.e_normal, sum_.e_point,
                                     sum_.area, sum_.e_total, sum_.volume, prog_.max_speed,
                                     prog_.mean_speed, sum_.rays_hit));
    r->energies = energies_;
    r->summary = sum_;
    return r.release();
}

vsi_status Solver::run(vsi_result **out) {
    t0_ = now();
    std::unique_ptr<tbb::global_control> threads;
    if (P(VSI_PARAM_THREADS) > 0)
        threads.reset(new tbb::global_control(tbb::global_control::max_allowed_parallelism,
                                              size_t(P(VSI_PARAM_THREADS))));
    vsi_status s = setup();
    if (s != VSI_OK) return s;
    s = initialSurface();
    sum_.seconds_init = now() - t0_;
    if (s == VSI_ERR_NUMERICAL) {
        sum_.stop_reason = VSI_STOP_FAULT;
        if (out && phi_) *out = makeResult();
        return setError(VSI_ERR_NUMERICAL, fault_.what);
    }
    if (s != VSI_OK) return s;
    const double t1 = now();
    if (!cancelled_)
        mainFlow();
    else
        sum_.stop_reason = VSI_STOP_CANCELLED;
    sum_.seconds_flow = now() - t1;
    vsi_result *r = makeResult();
    if (out)
        *out = r;
    else
        vsi_result_free(r);
    if (fault_.any()) return setError(VSI_ERR_NUMERICAL, fault_.what);
    return VSI_OK;
}

} // namespace

// Coarse-to-fine: the flow is diffusive, so the iterations to equilibrium
// grow as resolution^2; a coarser level settles the shape cheaply and the
// finer level only refines it (docs/method.md has the measurements). Levels
// run at resolution/2, /4, ... while at least VSI_PARAM_COARSE_RESOLUTION;
// only the coarsest builds the initial surface, each finer level starts from
// the coarser result resampled. A cancel or a fault at a coarser level
// returns that level's result.
vsi_status solve(const vsi_problem &p, vsi_progress_fn progress, void *user, vsi_result **out) {
    const double coarse = p.params[VSI_PARAM_COARSE_RESOLUTION];
    const double res = p.params[VSI_PARAM_RESOLUTION];
    const bool byVoxel = p.params[VSI_PARAM_VOXEL_SIZE] > 0;
    const bool userInit = p.params[VSI_PARAM_INIT] == VSI_INIT_USER;
    if (coarse <= 0 || byVoxel || userInit || std::floor(res / 2) < coarse) {
        Solver s(p, progress, user);
        return s.run(out);
    }
    // The finest level is validated (and its memory estimated) before any
    // coarser level runs: a refusal comes at once, not after the coarse work.
    {
        Solver finest(p, nullptr, nullptr);
        const vsi_status c0 = finest.check();
        if (c0 != VSI_OK) return c0;
    }
    vsi_problem_s lower = p;
    lower.params.v[VSI_PARAM_RESOLUTION] = std::floor(res / 2);
    vsi_result *c = nullptr;
    vsi_status st = solve(lower, progress, user, &c);
    if (st != VSI_OK || !c || c->summary.stop_reason == VSI_STOP_CANCELLED) {
        if (out)
            *out = c;
        else
            delete c;
        return st;
    }
    vsi_problem_s finer = p;
    finer.initGrid = c->grid;
    finer.initFn = nullptr;
    finer.refinement = true;
    finer.params.v[VSI_PARAM_INIT] = VSI_INIT_USER;
    vsi_result *f = nullptr;
    Solver s(finer, progress, user);
    st = s.run(&f);
    if (f) {
        // Report the start as the user asked for it, and the levels below.
        f->params = p.params;
        f->summary.init_used = c->summary.init_used;
        f->summary.init_iterations = c->summary.init_iterations;
        f->summary.coarse_levels = c->summary.coarse_levels + 1;
        f->summary.coarse_iterations = c->summary.coarse_iterations + c->summary.iterations;
        f->summary.seconds_init += c->summary.seconds_init + c->summary.seconds_flow;
    }
    delete c;
    if (out)
        *out = f;
    else
        delete f;
    return st;
}

} // namespace vsi
