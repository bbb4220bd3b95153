// The true surface as the engine's outputs are: an OpenVDB level set over a
// domain box, and a triangle mesh of its parametrisation (OBJ).
#pragma once

#include "shapes.hpp"

#include <openvdb/openvdb.h>

#include <string>

namespace vsi_acc {

/// phi = the exact signed distance on every voxel of the box [lo, hi]
/// (world units, index = world / h, vertex-centred as OpenVDB is) within
/// halfWidth voxels of the surface; background halfWidth * h. Class level
/// set, named "surface".
openvdb::FloatGrid::Ptr truthLevelSet(const Shape &s, double h, int halfWidth, const V3 &lo,
                                      const V3 &hi);

/// Writes the grid to a .vdb file; throws std::runtime_error on failure.
void writeVdb(const openvdb::FloatGrid::Ptr &grid, const std::string &path);

/// A mesh of the parametrisation with about `cells` quads along u, split
/// into triangles, as OBJ. Throws on failure.
void writeTruthObj(const Shape &s, const std::string &path, int cells);

} // namespace vsi_acc
