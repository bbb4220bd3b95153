// What a camera sees of an analytic shape: specular highlights (paper,
// section 2.1, eq. 1) and apparent-contour points (eq. 2), exactly.
#pragma once

#include "shapes.hpp"

#include <vector>

namespace vsi_acc {

/// A light: the sun (a direction from the surface towards it) or a flash at
/// the camera centre.
struct Light {
    bool flash = false;
    V3 dir{0, 0, 1}; // unit, for the sun
};

/// The unit bisector of the directions from y to the camera and to the light:
/// at a highlight it is the outward normal.
V3 halfway(const V3 &y, const V3 &camera, const Light &light);

struct Highlight {
    V3 x;             // the surface point
    V3 normal;        // the true outward normal there
    double residualRad; // angle between the normal and halfway() at x
    double incidenceDeg; // angle between the normal and the direction to the camera
};

/// Every highlight the camera sees: the surface points where the normal
/// bisects the directions to the camera and to the light, facing both, not
/// hidden from the camera, not in the sun's shadow, on the patch, seen at
/// most maxIncidenceDeg from the normal. They are the stationary points of
/// |x - C| - l.x on the surface (|x - C| for a flash); found by Newton's
/// method in local tangent charts from the local minima of the misalignment
/// on a parameter grid, converged to an angle below 1e-11 rad.
std::vector<Highlight> findHighlights(const Shape &s, const V3 &camera, const Light &light,
                                      double maxIncidenceDeg);

struct ContourPoint {
    V3 x;        // the point where the ray grazes the surface
    V3 normal;   // the true outward normal there (perpendicular to the ray)
    double residualRad; // angle between the true normal and the plane normal to the ray
};

/// The apparent contour seen from the camera in the half-plane through the
/// line camera-centre at image angle theta (radians, about that line): the
/// outermost ray that still meets the surface, by bisection to 1e-15 rad.
/// False if the camera sees nothing in that direction.
bool findContour(const Shape &s, const V3 &camera, double theta, ContourPoint &out);

/// Whether x (on the surface) is the first crossing of the ray from camera
/// through x.
bool visible(const Shape &s, const V3 &camera, const V3 &x);

} // namespace vsi_acc
