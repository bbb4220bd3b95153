#include "step_settings.hpp"

#include <algorithm>

namespace vsi {

double scaledPointWeight(const Params &P, double L) {
    const double wP = P[VSI_PARAM_WEIGHT_POINT];
    return int(P[VSI_PARAM_POINT_TERM]) == nb::POINT_ZHAO ? wP / L : wP * L;
}

nb::StepParams flowStepParams(const Params &P, double L, double h, vsi_smoothing smoothing,
                              const nb::CoordBBox &interior) {
    const int pt = int(P[VSI_PARAM_POINT_TERM]);
    nb::StepParams sp;
    sp.interior = interior;
    sp.alpha = P[VSI_PARAM_ALPHA];
    sp.smoothing = smoothing;
    sp.wNormal = P[VSI_PARAM_WEIGHT_NORMAL];
    sp.pointTerm = pt;
    sp.wPoint = scaledPointWeight(P, L);
    sp.wZhao = pt == nb::POINT_ZHAO ? sp.wPoint : 0.0;
    sp.pointCapture = (3.0 * P[VSI_PARAM_POINT_WIDTH] + 1.0) * h;
    return sp;
}

nb::BendingParams bendingParams(const Params &P, double L, double h,
                                const nb::RebuildOptions &rebuild, const nb::CoordBBox &interior,
                                const openvdb::BBoxd &worldBox) {
    nb::BendingParams bp;
    bp.h = h;
    bp.L = L;
    bp.rebuild = rebuild;
    bp.interior = interior;
    bp.worldBox = worldBox;
    bp.lambdaB = P[VSI_PARAM_ALPHA];
    bp.curvatureVariation = P[VSI_PARAM_CURVATURE_VARIATION];
    bp.lambdaP = P[VSI_PARAM_WEIGHT_POINT];
    bp.lambdaN = P[VSI_PARAM_WEIGHT_NORMAL];
    bp.normalScale = P[VSI_PARAM_NORMAL_SCALE];
    bp.tolVoxels = 100 * P[VSI_PARAM_TOLERANCE];
    bp.maxIterations = int(P[VSI_PARAM_MAX_ITERATIONS]);
    return bp;
}

nb::StepParams zhaoStepParams(const nb::CoordBBox &interior) {
    nb::StepParams sp;
    sp.interior = interior;
    sp.wZhao = 1.0;
    return sp;
}

std::vector<nb::PointKernel> pointKernels(const std::vector<Vec3> &points, const Params &P,
                                          double h) {
    const double sigma = P[VSI_PARAM_POINT_WIDTH] * h;
    std::vector<nb::PointKernel> k;
    k.reserve(points.size());
    for (const Vec3 &y : points) k.push_back(nb::pointKernel(y, sigma, h));
    return k;
}

double ballRadius(const Params &P, double h) { return P[VSI_PARAM_BALL_RADIUS] * h; }

} // namespace vsi
