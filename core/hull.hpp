// Convex hull of a point set as an intersection of half-spaces.
//
// Used by the mesh writer (VSI_CLIP_HULL: keep the part of the surface inside
// the hull of the constraint positions, as in the paper's figures) and for an
// initial enclosing surface. Pure geometry: no grid, no OpenVDB tree.
#pragma once

#include <openvdb/math/Vec3.h>

#include <vector>

namespace vsi {

using Vec3 = openvdb::math::Vec3<double>; // == openvdb::Vec3d, as in internal.hpp

/// A closed half-space {x : n·x <= d}, n a unit outward normal.
struct HalfSpace {
    Vec3 n;
    double d;
};

/// The convex hull of `pts`, grown by `thicken` (world units, >= 0): every
/// face plane is pushed outwards by `thicken`. The result is never empty for
/// a non-empty input and always contains every input point.
///
/// Degenerate inputs are handled by dimension (tolerance 1e-9 of the set's
/// scale): a planar set gives its 2D hull polygon's edge planes plus the two
/// planes of a slab of half-thickness `thicken` about the plane; a collinear
/// set gives a square prism of half-width `thicken` about its segment; a
/// single (repeated) point gives a cube of half-width `thicken`. With
/// thicken == 0 these are zero-thickness (only points of the flat hull are
/// inside). To give a flat set a real thickness, pad it first (see
/// padThinDirections).
///
/// Algorithm: incremental hull (Clarkson-Shor style without conflict lists,
/// O(n·F) with F the current face count, so O(n^2) at worst, fine for a few
/// thousand points), visibility with a tolerance; the visible region is
/// grown from the most visible face so it stays connected, and a point whose
/// horizon is not a simple loop (numerically ambiguous) is skipped. Finally
/// every plane is moved to the support value max_i n·p_i over all points, so
/// the returned region contains every point exactly even if a near-coplanar
/// point was skipped. Near-duplicate planes are merged.
/// Empty input gives an empty vector.
std::vector<HalfSpace> convexHull(const std::vector<Vec3> &pts, double thicken);

/// n·x <= d + tol for every half-space (true for an empty list).
bool insideAll(const std::vector<HalfSpace> &hull, const Vec3 &x, double tol = 0.0);

/// Principal axes of a point set: unit axes sorted by decreasing extent,
/// extent = max - min of the points' projections on the axis.
struct PointSpread {
    Vec3 centroid{0.0};
    Vec3 axis[3] = {Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(0, 0, 1)};
    double extent[3] = {0, 0, 0};
};
PointSpread pointSpread(const std::vector<Vec3> &pts);

/// Returns pts plus copies offset by ±pad along every principal axis whose
/// extent is below minExtent (the Minkowski sum with a segment per thin axis),
/// so that the hull of the result has thickness >= 2·pad in every direction
/// the set lacks. Returns pts unchanged when no axis is thin.
std::vector<Vec3> padThinDirections(const std::vector<Vec3> &pts, double minExtent, double pad);

} // namespace vsi
