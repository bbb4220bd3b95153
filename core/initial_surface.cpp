// The initial surfaces. To add one: a build function here, its row in
// kInitialSurfaces, and its vsi_init value (vsi.h, with its name table).
#include "initial_surface.hpp"

#include "hull.hpp"

#include <algorithm>
#include <utility>

namespace vsi {

namespace {

using openvdb::FloatGrid;

// The points' bounding box ((0,0,0) twice without points).
std::pair<Vec3, Vec3> pointBounds(const std::vector<Vec3> &points) {
    Vec3 pmin(0.0), pmax(0.0);
    if (!points.empty()) {
        pmin = pmax = points[0];
        for (const Vec3 &p : points) {
            pmin = openvdb::math::minComponent(pmin, p);
            pmax = openvdb::math::maxComponent(pmax, p);
        }
    }
    return {pmin, pmax};
}

// Enclosing surface: the points' convex hull grown by 3 voxels (padded where
// the set is flat); Zhao's flow takes it onto the points.
FloatGrid::Ptr buildHull(const InitContext &c, std::string *) {
    const double h = c.h;
    std::vector<Vec3> pts = padThinDirections(c.points, 4 * h, 2 * h);
    std::vector<HalfSpace> hull = convexHull(pts, 3 * h);
    std::vector<std::pair<Vec3, double>> planes;
    for (const HalfSpace &s : hull) planes.emplace_back(s.n, s.d);
    return nb::sampleFunction([planes](const Vec3 &x) { return nb::halfSpacesSdf(x, planes); }, h,
                              c.halfWidth, c.box);
}

// Centred on the points' bounding box, through the farthest point, grown by
// two voxels.
FloatGrid::Ptr buildSphere(const InitContext &c, std::string *) {
    const std::pair<Vec3, Vec3> b = pointBounds(c.points);
    const Vec3 centre = 0.5 * (b.first + b.second);
    double r = 0;
    for (const Vec3 &q : c.points) r = std::max(r, (q - centre).length());
    r += 2 * c.h;
    return nb::sampleFunction([centre, r](const Vec3 &x) { return nb::sphereSdf(x, centre, r); },
                              c.h, c.halfWidth, c.box);
}

// The points' bounding box grown by two voxels.
FloatGrid::Ptr buildBox(const InitContext &c, std::string *) {
    const std::pair<Vec3, Vec3> pb = pointBounds(c.points);
    const Vec3 a = pb.first - Vec3(2 * c.h), b = pb.second + Vec3(2 * c.h);
    return nb::sampleFunction([a, b](const Vec3 &x) { return nb::boxSdf(x, a, b); }, c.h,
                              c.halfWidth, c.box);
}

// A unit vector perpendicular to the unit vector a.
Vec3 perpendicular(const Vec3 &a) {
    Vec3 n = a.cross(Vec3(0, 0, 1));
    if (n.length() < 1e-9) n = a.cross(Vec3(0, 1, 0));
    n.normalize();
    return n;
}

// Least-squares plane through the points, oriented by the mean target normal
// (else towards the mean ray origin, else +z). With two points, the plane
// holds their segment and is as close as possible to perpendicular to the
// mean normal; with one, it is perpendicular to the mean normal.
FloatGrid::Ptr buildPlane(const InitContext &c, std::string *) {
    const std::vector<Vec3> &points = c.points;
    Vec3 meanN(0.0), meanO(0.0);
    for (size_t i : c.rays) {
        meanN += c.problem.constraints[i].normal;
        meanO += c.problem.constraints[i].position;
    }
    const Vec3 centre = points.empty() ? 0.5 * (c.domainMin + c.domainMax) : [&] {
        Vec3 s(0.0);
        for (const Vec3 &p : points) s += p;
        return s / double(points.size());
    }();
    Vec3 n(0, 0, 1);
    const PointSpread s = pointSpread(points);
    if (points.size() >= 3 && s.extent[1] > 1e-9 * s.extent[0]) {
        n = s.axis[2];
    } else if (meanN.length() > 1e-9) {
        n = meanN.unitSafe();
        if (points.size() == 2) {
            const Vec3 a = (points[1] - points[0]).unitSafe();
            n = (n - n.dot(a) * a);
            if (n.length() < 1e-9)
                n = perpendicular(a);
            else
                n.normalize();
        }
    } else if (points.size() == 2) {
        n = perpendicular((points[1] - points[0]).unitSafe());
    }
    if (meanN.length() > 1e-9) {
        if (n.dot(meanN) < 0) n = -n;
    } else if (!c.rays.empty()) {
        if (n.dot(meanO / double(c.rays.size()) - centre) < 0) n = -n;
    }
    return nb::sampleFunction([n, centre](const Vec3 &x) { return n.dot(x - centre); }, c.h,
                              c.halfWidth, c.box);
}

// The caller's function or grid (vsi_set_init_function, vsi_set_init_vdb).
FloatGrid::Ptr buildUser(const InitContext &c, std::string *error) {
    const vsi_problem &p = c.problem;
    if (p.initFn) {
        vsi_sdf_fn fn = p.initFn;
        void *u = p.initUser;
        return nb::sampleFunction([fn, u](const Vec3 &x) { return fn(x[0], x[1], x[2], u); }, c.h,
                                  c.halfWidth, c.box);
    }
    if (p.initGrid) return nb::resample(*p.initGrid, c.h, c.halfWidth, c.box);
    *error = "init = user without a function or grid";
    return nullptr;
}

const InitialSurface kInitialSurfaces[] = {
    {VSI_INIT_ZHAO, buildHull, true},  {VSI_INIT_SPHERE, buildSphere, false},
    {VSI_INIT_BOX, buildBox, false},   {VSI_INIT_PLANE, buildPlane, false},
    {VSI_INIT_USER, buildUser, false},
};

} // namespace

const InitialSurface *findInitialSurface(vsi_init id) {
    for (const InitialSurface &s : kInitialSurfaces)
        if (s.id == id) return &s;
    return nullptr;
}

} // namespace vsi
