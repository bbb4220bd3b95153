// The summary's residual fields, one convention for a solve and a re-read .vdb.
#pragma once

#include "internal.hpp"
#include "narrowband/narrowband.hpp"

#include <vector>

namespace vsi {

/// Sets the summary's max point residual, mean and max angle, rays hit and
/// rays total from the residuals. NaN stands for no data: no point gives a
/// NaN point residual, no ray hit NaN angles (the report writes null).
void summariseResiduals(const std::vector<vsi_residual> &res, vsi_summary &s);

/// Whether the zero set reaches the domain's boundary: an interface voxel
/// (|phi| < h) within a voxel of a face of `interior` (index box, the
/// domain without its ghost layer). Such a surface is open.
bool zeroSetOpen(const openvdb::FloatGrid &phi, const nb::CoordBBox &interior);

/// The volume the zero set encloses; NaN for an open surface, which
/// encloses none.
double enclosedVolume(const openvdb::FloatGrid &phi, const nb::CoordBBox &interior);

/// The index box of a domain given in world units (vsi_summary's
/// domain_min/max), for voxel size h.
nb::CoordBBox domainIndexBox(const double min[3], const double max[3], double h);

} // namespace vsi
