// A reconstructed surface to be scored: an OpenVDB level set (.vdb, as vsi
// writes it) or a triangle mesh (.ply, binary or ASCII, or .obj).
#pragma once

#include <openvdb/openvdb.h>

#include <limits>
#include <string>
#include <unordered_map>
#include <vector>

namespace vsi_acc {

using V3 = openvdb::math::Vec3<double>;

class ResultSurface {
public:
    /// Reads path (by extension). h: the voxel size used for "voxels" and
    /// for a mesh's distance field; 0 = the .vdb's own (a mesh needs h > 0).
    /// band: voxels of distance the unsigned field of a mesh must hold.
    /// Throws std::runtime_error with a readable message.
    ResultSurface(const std::string &path, double h, double band);

    double voxelSize() const { return h_; }
    bool isGrid() const { return bool(phi_); }
    const std::vector<openvdb::Vec3s> &points() const { return pts_; }
    const std::vector<openvdb::Vec3I> &triangles() const { return tris_; }

    /// Unsigned distance from x to the surface; +infinity beyond the band
    /// (a level set's; for a mesh, the `band` voxels given).
    double distance(const V3 &x) const;
    /// phi(x) in world units for a level set (NaN for a mesh).
    double phi(const V3 &x) const;
    /// First crossing of the ray o + t r (r unit), t > 0: a sign change of
    /// phi refined by bisection, or the nearest triangle hit. Fills the
    /// outward unit normal there.
    bool firstHit(const V3 &o, const V3 &r, V3 &x, V3 &n) const;
    /// Outward unit normal near x: the gradient of phi (central differences
    /// over one voxel), or the normal of the nearest triangle.
    V3 normalAt(const V3 &x) const;

private:
    void readMesh(const std::string &path);
    void buildCells();
    /// The nearest triangle within `reach` of x (exact distance), or -1.
    long nearest(const V3 &x, double reach, double &dist) const;
    double h_ = 0;
    openvdb::FloatGrid::Ptr phi_; // the level set, or a mesh:
    double band_ = 0;             // its distance reach, world units
    double cell_ = 0;             // and its triangles bucketed in cubes of cell_
    std::unordered_map<uint64_t, std::vector<uint32_t>> cells_;
    float background_ = 0;
    openvdb::BBoxd box_;          // world box of the active voxels / vertices
    std::vector<openvdb::Vec3s> pts_;
    std::vector<openvdb::Vec3I> tris_;
};

} // namespace vsi_acc
