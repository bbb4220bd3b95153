// The true surface as a level set and as a mesh (see truth_surface.hpp).
#include "truth_surface.hpp"

#include <openvdb/io/File.h>
#include <openvdb/tools/SignedFloodFill.h>

#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace vsi_acc {

openvdb::FloatGrid::Ptr truthLevelSet(const Shape &s, double h, int W, const V3 &lo, const V3 &hi) {
    const float bg = float(W * h);
    openvdb::FloatGrid::Ptr g = openvdb::FloatGrid::create(bg);
    g->setTransform(openvdb::math::Transform::createLinearTransform(h));
    g->setGridClass(openvdb::GRID_LEVEL_SET);
    g->setName("surface");
    auto acc = g->getAccessor();
    openvdb::Coord a, b;
    for (int k = 0; k < 3; ++k) {
        a[k] = int(std::floor(lo[k] / h));
        b[k] = int(std::ceil(hi[k] / h));
    }
    // Blocks of 8^3 voxels; the distance is 1-Lipschitz, so a block whose
    // centre is farther than the band plus its half-diagonal holds no band voxel.
    const int B = 8;
    const double reach = W * h + std::sqrt(3.0) * 0.5 * B * h;
    for (int bx = a.x(); bx <= b.x(); bx += B)
        for (int by = a.y(); by <= b.y(); by += B)
            for (int bz = a.z(); bz <= b.z(); bz += B) {
                const V3 c = V3(bx + 0.5 * (B - 1), by + 0.5 * (B - 1), bz + 0.5 * (B - 1)) * h;
                if (std::fabs(s.sdf(c)) > reach) continue;
                for (int i = bx; i < bx + B && i <= b.x(); ++i)
                    for (int j = by; j < by + B && j <= b.y(); ++j)
                        for (int k = bz; k < bz + B && k <= b.z(); ++k) {
                            const double d = s.sdf(V3(i, j, k) * h);
                            if (std::fabs(d) < W * h) acc.setValue(openvdb::Coord(i, j, k), float(d));
                        }
            }
    openvdb::tools::signedFloodFill(g->tree());
    return g;
}

void writeVdb(const openvdb::FloatGrid::Ptr &grid, const std::string &path) {
    try {
        openvdb::io::File f(path);
        openvdb::GridPtrVec grids{grid};
        f.write(grids);
        f.close();
    } catch (const std::exception &e) {
        throw std::runtime_error(path + ": " + e.what());
    }
}

void writeTruthObj(const Shape &s, const std::string &path, int cells) {
    std::FILE *f = std::fopen(path.c_str(), "w");
    if (!f) throw std::runtime_error(path + ": cannot write");
    const int nu = cells, nv = s.periodicV() ? 2 * cells : cells;
    std::fprintf(f, "# the true surface: %s\n", s.record().c_str());
    for (int i = 0; i <= nu; ++i)
        for (int j = 0; j <= nv; ++j) {
            const V3 x = s.param(double(i) / nu, double(j) / nv);
            std::fprintf(f, "v %.9g %.9g %.9g\n", x[0], x[1], x[2]);
        }
    auto id = [&](int i, int j) { return i * (nv + 1) + j + 1; };
    for (int i = 0; i < nu; ++i)
        for (int j = 0; j < nv; ++j) {
            std::fprintf(f, "f %d %d %d\n", id(i, j), id(i + 1, j), id(i + 1, j + 1));
            std::fprintf(f, "f %d %d %d\n", id(i, j), id(i + 1, j + 1), id(i, j + 1));
        }
    if (std::fclose(f) != 0) throw std::runtime_error(path + ": write failed");
}

} // namespace vsi_acc
