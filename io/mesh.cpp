// vsi_result_write_mesh: the zero set as a triangle mesh, binary PLY or OBJ.
//
// openvdb::tools::volumeToMesh (isovalue 0, adaptivity 0) gives quads that
// share their vertices, so an unclipped closed surface comes out watertight.
// Each quad is split along its shorter diagonal; faces are wound counter-
// clockwise seen from outside (phi > 0), i.e. reversed from OpenVDB's order.
// Vertex normals are grad phi, central differences at the voxels trilinearly
// interpolated to the vertex, normalised.
//
// VSI_CLIP_HULL keeps the triangles whose centroid lies inside the convex
// hull (core/hull.hpp) of the constraint positions: the points and the hits
// of the rays that meet the surface (r->residuals), grown by one voxel. A set
// thinner than 6 voxels along a principal axis (a flat window, a line of
// points) is first padded by 3 voxels both ways along that axis. Fewer than
// three distinct positions define no useful region: the call is refused
// (VSI_ERR_INVALID_ARGUMENT) rather than silently writing an unclipped mesh.
#include "hull.hpp"
#include "error.hpp"
#include "internal.hpp"
#include "io_internal.hpp"

#include <openvdb/tools/VolumeToMesh.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <array>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>

namespace vsi {
namespace {

using Tri = std::array<uint32_t, 3>;

struct Mesh {
    std::vector<openvdb::Vec3s> points;
    std::vector<openvdb::Vec3s> normals;
    std::vector<Tri> tris;
};

// grad phi (index space, per voxel) by central differences.
openvdb::Vec3d voxelGradient(const openvdb::FloatGrid::ConstAccessor &acc,
                             const openvdb::Coord &c) {
    using openvdb::Coord;
    return openvdb::Vec3d(
        0.5 * (double(acc.getValue(c.offsetBy(1, 0, 0))) - acc.getValue(c.offsetBy(-1, 0, 0))),
        0.5 * (double(acc.getValue(c.offsetBy(0, 1, 0))) - acc.getValue(c.offsetBy(0, -1, 0))),
        0.5 * (double(acc.getValue(c.offsetBy(0, 0, 1))) - acc.getValue(c.offsetBy(0, 0, -1))));
}

// The voxel gradients trilinearly interpolated to index-space point p.
openvdb::Vec3d interpolatedGradient(const openvdb::FloatGrid::ConstAccessor &acc,
                                    const openvdb::Vec3d &p) {
    const openvdb::Coord b(int(std::floor(p.x())), int(std::floor(p.y())), int(std::floor(p.z())));
    const openvdb::Vec3d f = p - b.asVec3d();
    openvdb::Vec3d g(0.0);
    for (int dz = 0; dz < 2; ++dz)
        for (int dy = 0; dy < 2; ++dy)
            for (int dx = 0; dx < 2; ++dx) {
                const double w =
                    (dx ? f.x() : 1 - f.x()) * (dy ? f.y() : 1 - f.y()) * (dz ? f.z() : 1 - f.z());
                if (w != 0.0) g += w * voxelGradient(acc, b.offsetBy(dx, dy, dz));
            }
    return g;
}

// The constraint positions the hull is built from: points and ray hits.
std::vector<Vec3> constraintPositions(const vsi_result_s &r) {
    std::vector<Vec3> pos;
    for (size_t i = 0; i < r.constraints.size(); ++i) {
        const Constraint &c = r.constraints[i];
        if (c.kind == VSI_POINT) {
            pos.push_back(c.position);
        } else if (i < r.residuals.size() && r.residuals[i].hit) {
            const double *h = r.residuals[i].hit_position;
            if (std::isfinite(h[0]) && std::isfinite(h[1]) && std::isfinite(h[2]))
                pos.emplace_back(h[0], h[1], h[2]);
        }
    }
    return pos;
}

// How many distinct positions (up to 3: all the clip needs to know), two
// positions being the same within tol.
size_t countDistinct(const std::vector<Vec3> &pos, double tol) {
    std::vector<Vec3> seen;
    for (const Vec3 &p : pos) {
        bool fresh = true;
        for (const Vec3 &q : seen) fresh = fresh && (p - q).length() > tol;
        if (fresh) seen.push_back(p);
        if (seen.size() == 3) break;
    }
    return seen.size();
}

void putLE32(std::vector<unsigned char> &b, uint32_t v) {
    b.push_back(static_cast<unsigned char>(v));
    b.push_back(static_cast<unsigned char>(v >> 8));
    b.push_back(static_cast<unsigned char>(v >> 16));
    b.push_back(static_cast<unsigned char>(v >> 24));
}
void putFloat(std::vector<unsigned char> &b, float f) {
    uint32_t u;
    std::memcpy(&u, &f, 4);
    putLE32(b, u);
}

std::string writePly(const std::string &tmp, const Mesh &m, bool clipped) {
    std::FILE *f = std::fopen(tmp.c_str(), "wb");
    if (!f) return std::strerror(errno);
    std::string header =
        "ply\nformat binary_little_endian 1.0\ncomment written by vsi " VSI_VERSION_STRING "\n";
    if (clipped) header += "comment clipped to the convex hull of the constraints\n";
    header += "element vertex " + std::to_string(m.points.size()) +
              "\nproperty float x\nproperty float y\nproperty float z\n"
              "property float nx\nproperty float ny\nproperty float nz\n"
              "element face " +
              std::to_string(m.tris.size()) +
              "\nproperty list uchar int vertex_indices\nend_header\n";
    std::fwrite(header.data(), 1, header.size(), f);
    std::vector<unsigned char> buf;
    const size_t chunk = 1 << 16;
    buf.reserve(chunk * 24);
    for (size_t i = 0; i < m.points.size(); ++i) {
        for (int k = 0; k < 3; ++k) putFloat(buf, m.points[i][k]);
        for (int k = 0; k < 3; ++k) putFloat(buf, m.normals[i][k]);
        if (buf.size() >= chunk * 24) {
            std::fwrite(buf.data(), 1, buf.size(), f);
            buf.clear();
        }
    }
    for (const Tri &t : m.tris) {
        buf.push_back(3);
        for (int k = 0; k < 3; ++k) putLE32(buf, t[k]);
        if (buf.size() >= chunk * 24) {
            std::fwrite(buf.data(), 1, buf.size(), f);
            buf.clear();
        }
    }
    std::fwrite(buf.data(), 1, buf.size(), f);
    const bool bad = std::ferror(f) != 0;
    const int e = errno;
    if (std::fclose(f) != 0 || bad) return std::strerror(bad ? e : errno);
    return "";
}

std::string writeObj(const std::string &tmp, const Mesh &m, bool clipped) {
    std::FILE *f = std::fopen(tmp.c_str(), "w");
    if (!f) return std::strerror(errno);
    std::fprintf(f, "# written by vsi %s%s\n# %zu vertices, %zu triangles\n", VSI_VERSION_STRING,
                 clipped ? ", clipped to the convex hull of the constraints" : "", m.points.size(),
                 m.tris.size());
    for (const openvdb::Vec3s &p : m.points)
        std::fprintf(f, "v %.9g %.9g %.9g\n", double(p.x()), double(p.y()), double(p.z()));
    for (const openvdb::Vec3s &n : m.normals)
        std::fprintf(f, "vn %.6g %.6g %.6g\n", double(n.x()), double(n.y()), double(n.z()));
    for (const Tri &t : m.tris)
        std::fprintf(f, "f %u//%u %u//%u %u//%u\n", t[0] + 1, t[0] + 1, t[1] + 1, t[1] + 1,
                     t[2] + 1, t[2] + 1);
    const bool bad = std::ferror(f) != 0;
    const int e = errno;
    if (std::fclose(f) != 0 || bad) return std::strerror(bad ? e : errno);
    return "";
}

} // namespace
} // namespace vsi

using namespace vsi;

extern "C" vsi_status vsi_result_write_mesh(const vsi_result *r, const char *path, vsi_clip clip) {
    return guarded("vsi_result_write_mesh", [&]() -> vsi_status {
        if (!r) return setError(VSI_ERR_INVALID_ARGUMENT, "vsi_result_write_mesh: result is NULL");
        if (!path) return setError(VSI_ERR_INVALID_ARGUMENT, "vsi_result_write_mesh: path is NULL");
        if (!r->grid)
            return setError(VSI_ERR_INVALID_ARGUMENT,
                            "vsi_result_write_mesh: the result has no grid");
        const std::string ext = fileExtension(path);
        if (ext != ".ply" && ext != ".obj")
            return setError(VSI_ERR_INVALID_ARGUMENT,
                            "cannot write '" + std::string(path) +
                                "': the mesh format is chosen by extension, .ply or .obj");
        // C callers may pass any int: read it as one (a C++ load of an
        // out-of-range enum value is undefined).
        static_assert(sizeof(vsi_clip) == sizeof(int), "a C enum is an int here");
        int mode;
        std::memcpy(&mode, &clip, sizeof mode);
        if (mode != VSI_CLIP_NONE && mode != VSI_CLIP_HULL)
            return setError(VSI_ERR_INVALID_ARGUMENT,
                            "vsi_result_write_mesh: unknown clip mode " + std::to_string(mode));
        const bool clipped = mode == VSI_CLIP_HULL;
        const openvdb::FloatGrid &grid = *r->grid;
        const double h = grid.voxelSize()[0];

        // The clip region first: a refusal should not cost a meshing.
        std::vector<HalfSpace> hull;
        if (clipped) {
            std::vector<Vec3> pos = constraintPositions(*r);
            const size_t distinct = countDistinct(pos, 1e-3 * h);
            if (distinct < 3)
                return setError(VSI_ERR_INVALID_ARGUMENT,
                                "cannot clip '" + std::string(path) +
                                    "' to the convex hull: the constraints give only " +
                                    std::to_string(distinct) +
                                    " distinct position(s) (points and ray hits), at least 3 are "
                                    "needed; write it unclipped (VSI_CLIP_NONE)");
            pos = padThinDirections(pos, 6.0 * h, 3.0 * h);
            hull = convexHull(pos, h);
        }

        std::vector<openvdb::Vec3s> points;
        std::vector<openvdb::Vec3I> vtris;
        std::vector<openvdb::Vec4I> quads;
        openvdb::tools::volumeToMesh(grid, points, vtris, quads, 0.0, 0.0);

        std::vector<Tri> tris;
        tris.reserve(2 * quads.size() + vtris.size());
        auto emit = [&](uint32_t a, uint32_t b, uint32_t c) {
            if (a != b && b != c && c != a) tris.push_back(Tri{a, b, c});
        };
        for (const openvdb::Vec4I &q : quads) {
            // Reversed (OpenVDB winds quads clockwise seen from outside).
            const uint32_t a = q[3], b = q[2], c = q[1], d = q[0];
            if ((points[a] - points[c]).lengthSqr() <= (points[b] - points[d]).lengthSqr()) {
                emit(a, b, c);
                emit(a, c, d);
            } else {
                emit(a, b, d);
                emit(b, c, d);
            }
        }
        for (const openvdb::Vec3I &t : vtris) emit(t[2], t[1], t[0]);

        if (clipped) {
            std::vector<Tri> kept;
            for (const Tri &t : tris) {
                const Vec3 c = (Vec3(points[t[0]]) + Vec3(points[t[1]]) + Vec3(points[t[2]])) / 3.0;
                if (insideAll(hull, c)) kept.push_back(t);
            }
            tris.swap(kept);
        }
        if (tris.empty())
            return setError(VSI_ERR_INVALID_ARGUMENT,
                            "cannot write '" + std::string(path) + "': " +
                                (clipped && !quads.empty()
                                     ? "no part of the surface lies inside the constraints' hull"
                                     : "the result has no surface (phi has no zero crossing)"));

        // Keep only the vertices in use (clipping), renumbered in order.
        Mesh m;
        std::vector<uint32_t> remap(points.size(), UINT32_MAX);
        for (Tri &t : tris)
            for (uint32_t &v : t) {
                if (remap[v] == UINT32_MAX) {
                    remap[v] = uint32_t(m.points.size());
                    m.points.push_back(points[v]);
                }
                v = remap[v];
            }
        m.tris.swap(tris);

        // Normals: interpolated grad phi; a zero gradient falls back to the
        // area-weighted face normals around the vertex.
        m.normals.assign(m.points.size(), openvdb::Vec3s(0.0f));
        std::vector<char> bad(m.points.size(), 0);
        const openvdb::math::Transform &xf = grid.transform();
        tbb::parallel_for(tbb::blocked_range<size_t>(0, m.points.size(), 1024),
                          [&](const tbb::blocked_range<size_t> &range) {
                              openvdb::FloatGrid::ConstAccessor acc = grid.getConstAccessor();
                              for (size_t i = range.begin(); i != range.end(); ++i) {
                                  openvdb::Vec3d g = interpolatedGradient(
                                      acc, xf.worldToIndex(openvdb::Vec3d(m.points[i])));
                                  const double len = g.length();
                                  if (len > 1e-12 && std::isfinite(len))
                                      m.normals[i] = openvdb::Vec3s(g / len);
                                  else
                                      bad[i] = 1;
                              }
                          });
        std::vector<openvdb::Vec3d> faceSum;
        for (const Tri &t : m.tris) {
            if (!bad[t[0]] && !bad[t[1]] && !bad[t[2]]) continue;
            if (faceSum.empty()) faceSum.assign(m.points.size(), openvdb::Vec3d(0.0));
            const openvdb::Vec3d a(m.points[t[0]]), b(m.points[t[1]]), c(m.points[t[2]]);
            const openvdb::Vec3d n = (b - a).cross(c - a);
            for (uint32_t v : t) faceSum[v] += n;
        }
        for (size_t i = 0; i < m.points.size(); ++i) {
            if (!bad[i]) continue;
            const double len = faceSum.empty() ? 0.0 : faceSum[i].length();
            m.normals[i] =
                len > 0 ? openvdb::Vec3s(faceSum[i] / len) : openvdb::Vec3s(0.0f, 0.0f, 1.0f);
        }

        return writeThroughTemp(path, [&](const std::string &tmp) {
            return ext == ".ply" ? writePly(tmp, m, clipped) : writeObj(tmp, m, clipped);
        });
    });
}
