// The bending model (docs/method.md, "Bending model"): linearly implicit
// steps of E = lambda_B/T sum_S |Hess_h phi|^2 h^3 (the thin plate) + its
// curvature variation lambda_B beta L^2/T sum_S2 |P_n grad_h lap_h phi|^2 h^3 + the
// points' and the normals' least squares + a proximal term, each solved by conjugate
// gradients on the band with a two-level preconditioner (Jacobi and a
// coarse space of closest-point hats), the band rebuilt between solves.
#pragma once

#include "narrowband.hpp"

#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace vsi {
namespace nb {

struct BendingRay {
    Vec3 origin{0.0}, direction{0.0}; // unit direction
    Vec3 N{0.0};                      // target unit normal (eq. 1, 2)
    bool contour = false;             // eq. 2: met at its tangency, not its crossing
};

constexpr double kDistanceWeightStart = 4, kDistanceWeightRefine = 16;

struct BendingParams {
    double h = 0;            // voxel size
    double L = 1;            // the domain's longest side (unit invariance)
    RebuildOptions rebuild;  // the band rebuild between solves
    CoordBBox interior;      // the domain without its Neumann ghost layer
    openvdb::BBoxd worldBox; // where rays are marched
    double lambdaB = 0.1;    // bending weight (alpha)
    /// The curvature variation's weight beta, in lambda_B L^2 beta
    /// int |grad_Gamma H|^2 (0: the thin plate alone; docs/method.md).
    double curvatureVariation = 0.005;
    double lambdaP = 1; // point weight (weight_point)
    double lambdaN = 1; // normal weight (weight_normal)
    /// A normal whose angle theta to the surface at its ray's hit is large
    /// pulls with weight 1/(1 + (theta/s)^2), s = max(normalScale, 3 times
    /// the median angle) (Cauchy's robust loss, degrees; 0: every normal
    /// at full weight, the paper's quadratic; docs/method.md).
    double normalScale = 10;
    double tolVoxels = 0.02; // stop: displacement left under this (voxels)
    int maxIterations = 500; // outer iterations (band rebuilds)
    int cgMaxIterations = 1000;
    double cgTol = 1e-4; // preconditioned residual of a solve, relative to the warm start's
    /// The solve's tolerance loosens with the last step's largest motion m
    /// (voxels): cgTol * clamp(m / cgTolMotion, 1, 100), the first step's
    /// at cgTol (inexact steps while the zero set moves; 0: always cgTol;
    /// docs/method.md, "Solve").
    double cgTolMotion = 0.01;
    /// The distance-keeping term's weight on S, k_E in units of lambda_B/h^2
    /// (docs/method.md, "The distance term's weight"): it holds the band's
    /// normal profile, the solves' slowest modes, so a stiffer one speeds
    /// them, but it also holds the band's topology: 4 where the surface
    /// still travels (from the initial surface), 16 on a level that starts
    /// from a coarser level's rest (kDistanceWeightRefine).
    double distanceWeight = kDistanceWeightStart;
    int coarseSpacing = 4; // the two-level preconditioner's coarse grid, voxels (0: Jacobi)
    double rhoMax = 1e8;   // longest step (rho)
};

struct BendingProgress {
    int iteration = 0;
    double motionMean = 0, motionMax = 0; // zero set's motion in the step (voxels)
    double left = 0;                      // estimated displacement left (voxels)
    double rho = 0;                       // step length (proximal weight lambda_B/(rho h^4))
    int cgIterations = 0;
    int raysHit = 0;
    double eBend = 0, ePoint = 0, eNormal = 0;
};

enum class BendingFault { None, Vanished, NotFinite };

struct BendingStats {
    int iterations = 0;    // outer iterations done
    long cgIterations = 0; // over all solves
    bool converged = false, cancelled = false;
    bool settled = false; // at rest to the band rebuild's floor, above the tolerance
    std::string fault;    // non-empty: a numerical fault (phi is the last good state)
    BendingFault faultKind = BendingFault::None;
    BendingProgress last;
};

/// The outer loop's "settled" stop (docs/method.md, "Outer loop"): over
/// 2 x kWindow steps in a row of rho >= kLongStep (a flicker that moves a
/// voxel halves rho now and then; a limit cycle, rays hitting and missing
/// by turns, keeps it below the longest), the energy's mean over the last
/// kWindow steps is not below the kWindow before (within 1e-3) while the
/// zero set moves less than 10 x tolVoxels a step on average: a floor the
/// band rebuild keeps, or a cycle, not a descent.
class SettledRule {
public:
    static constexpr double kLongStep = 1024;
    static constexpr size_t kWindow = 10;
    explicit SettledRule(double tolVoxels) : tol_(tolVoxels) {}
    /// One outer step at length rho with its energy and mean motion
    /// (voxels); true once settled.
    bool add(double rho, double energy, double motionMean);

private:
    double tol_;
    std::vector<std::pair<double, double>> atLong_; // (energy, motion) since rho >= kLongStep
};

/// The bending model's band rebuild (docs/method.md, "Band rebuild from the
/// pins", "Free faces"): swept from the pins; where the band reaches the
/// domain's faces (atFaces), the voxels within the band's half-width of a
/// face keep their values (a sweep would measure their distance to the
/// surface cut at the face, not to its continuation).
RebuildOptions bendingRebuild(const RebuildOptions &base, const CoordBBox &interior, bool atFaces);

/// Runs the outer loop on phi (a signed-distance band, rebuilt on return).
/// report is called after every outer iteration; returning false cancels.
BendingStats bendingFlow(FloatGrid &phi, const BendingParams &p, const std::vector<Vec3> &points,
                         const std::vector<BendingRay> &rays,
                         const std::function<bool(const BendingProgress &)> &report);

/// One outer step's linear system on phi at step length rho, built as
/// bendingFlow builds it, and its CG iterations one at a time: the
/// benchmark's entry point (bench/bench.cpp times an iteration).
class BendingCG {
public:
    BendingCG(const FloatGrid &phi, const BendingParams &p, double rho,
              const std::vector<Vec3> &points, const std::vector<BendingRay> &rays);
    ~BendingCG();
    size_t unknowns() const;
    /// Back to the warm start phi^k (one operator application).
    void restart();
    /// One iteration: the operator on the search direction, the vector
    /// updates, the two-level preconditioner (Jacobi plus the coarse
    /// correction); false when CG has broken down (p^T A p not positive:
    /// restart).
    bool iterate();

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

} // namespace nb
} // namespace vsi
