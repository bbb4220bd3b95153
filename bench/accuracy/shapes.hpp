// Analytic ground-truth shapes for the accuracy experiments (issue 4).
//
// Each shape is a smooth surface with an exact signed distance (negative
// inside, the engine's convention), its closest point, outward unit normal,
// first ray crossing and a parametrisation over [0,1]^2 used for sampling and
// for seeding the specular search. The ground truth is written and read as a
// one-line text record (see parseTruth / Shape::record):
//
//   sphere    CX CY CZ  R
//   ellipsoid CX CY CZ  A B C          axis-aligned semi-axes
//   cylpatch  CX CY CZ  R HX HY        the top (z > CZ) of the cylinder of
//                                      radius R about the line x = CX, z = CZ
//                                      (axis along y), cut to |x - CX| <= HX,
//                                      |y - CY| <= HY: a car-window patch
//   torus     CX CY CZ  R r            axis along z, tube radius r < R
//
// Distances, sdf and closest points of a patch are those of the whole
// surface it is cut from (the infinite cylinder); rays only hit the patch.
#pragma once

#include <openvdb/math/Vec3.h>

#include <memory>
#include <string>

namespace vsi_acc {

using V3 = openvdb::math::Vec3<double>;

class Shape {
public:
    virtual ~Shape() = default;
    /// The truth record, e.g. "sphere 0 0 0 1" (full precision).
    virtual std::string record() const = 0;
    virtual std::string kind() const = 0;
    /// Exact signed distance to the (uncut) surface, negative inside.
    virtual double sdf(const V3 &x) const = 0;
    /// The closest point of the (uncut) surface to x.
    virtual V3 closest(const V3 &x) const = 0;
    /// Outward unit normal at a point of the surface (at other points: the
    /// normal at closest(x)).
    virtual V3 normal(const V3 &x) const = 0;
    /// Smallest t > tmin with o + t d on the surface (the patch, for a
    /// patch); d need not be unit length. False if there is none.
    virtual bool intersect(const V3 &o, const V3 &d, double tmin, double &t) const = 0;
    /// Whether a point of the surface belongs to the (cut) patch.
    virtual bool inPatch(const V3 &) const { return true; }
    virtual bool closed() const { return true; }
    /// Bounding box of the (cut) surface.
    virtual void bounds(V3 &lo, V3 &hi) const = 0;
    /// The inner reference of the region of interest: the centre, the
    /// closest axis point, the closest point of the tube's core circle. The
    /// segment from core(x) to a surface point x lies inside the shape.
    virtual V3 core(const V3 &x) const = 0;
    /// Parametrisation over [0,1]^2: the point and the partial derivatives.
    virtual V3 param(double u, double v, V3 *xu = nullptr, V3 *xv = nullptr) const = 0;
    virtual bool periodicU() const { return false; }
    virtual bool periodicV() const { return true; }
    /// Largest extent of the bounding box: "object size" in the reports.
    double size() const;
    /// Centre of the bounding box.
    V3 centre() const;
};

/// Parses "sphere 0 0 0 1", "sphere:0,0,0,1" (either separator) etc. Throws
/// std::runtime_error with a readable message.
std::unique_ptr<Shape> parseShape(const std::string &spec);
/// Reads a truth file: comments (#) and blank lines, then one shape record.
std::unique_ptr<Shape> readTruth(const std::string &path);

/// Unit vectors t1, t2 completing n to a right-handed orthonormal frame.
void tangentFrame(const V3 &n, V3 &t1, V3 &t2);

} // namespace vsi_acc
