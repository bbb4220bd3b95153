// sampleLevelSet: a narrow-band level set from a (1-Lipschitz) signed
// distance function, evaluated leaf block by leaf block. A block whose centre
// is farther from the zero set than its half-diagonal plus the band cannot
// hold a band voxel and is skipped; signs of the skipped space come from
// tools::signedFloodFill of the internal nodes (a leaf's inactive voxels
// have the function's sign), except where it guesses against the function: a
// block without band voxels whose centre's sign the flood fill contradicts
// (a surface that the box cuts, such as a coarse level's open sheet: the
// flood fill's scanlines cross the box's faces, where the band ends without
// a sign change) becomes a tile of the centre's sign (docs/method.md, "Signs
// where the box cuts the surface").
#pragma once

#include <openvdb/tools/SignedFloodFill.h>
#include <openvdb/tools/Prune.h>

#include <cmath>
#include <mutex>
#include <tbb/parallel_for.h>

namespace vsi {
namespace nb {

template <typename Fn>
FloatGrid::Ptr sampleLevelSet(Fn &&fn, double h, int halfWidth, const CoordBBox &box) {
    const float bg = float(halfWidth * h);
    FloatGrid::Ptr grid = FloatGrid::create(bg);
    grid->setTransform(openvdb::math::Transform::createLinearTransform(h));
    grid->setGridClass(openvdb::GRID_LEVEL_SET);

    // Leaf-aligned blocks covering the box.
    const int L = 8;
    auto floorDiv = [](int a) { return a >= 0 ? a / 8 : -((-a + 7) / 8); };
    const Coord b0(floorDiv(box.min().x()), floorDiv(box.min().y()), floorDiv(box.min().z()));
    const Coord b1(floorDiv(box.max().x()), floorDiv(box.max().y()), floorDiv(box.max().z()));
    std::vector<Coord> blocks;
    for (int i = b0.x(); i <= b1.x(); ++i)
        for (int j = b0.y(); j <= b1.y(); ++j)
            for (int k = b0.z(); k <= b1.z(); ++k) blocks.emplace_back(i * L, j * L, k * L);

    const double halfDiag = std::sqrt(3.0) * 0.5 * (L - 1) * h;
    using LeafT = FloatGrid::TreeType::LeafNodeType;
    std::vector<std::unique_ptr<LeafT>> leaves(blocks.size());
    std::vector<signed char> sign(blocks.size(), 0); // a block without a leaf: its centre's sign
    tbb::parallel_for(
        tbb::blocked_range<size_t>(0, blocks.size(), 16), [&](const tbb::blocked_range<size_t> &r) {
            for (size_t b = r.begin(); b != r.end(); ++b) {
                const Coord o = blocks[b];
                const Vec3 centre = (Vec3(o.x(), o.y(), o.z()) + Vec3(0.5 * (L - 1))) * h;
                const double fc = fn(centre);
                if (std::isfinite(fc)) sign[b] = fc < 0 ? -1 : 1;
                if (!(std::fabs(fc) <= halfDiag + bg)) continue; // also skips NaN
                auto leaf = std::make_unique<LeafT>(o, fc < 0 ? -bg : bg, false);
                bool any = false;
                for (int i = 0; i < L; ++i)
                    for (int j = 0; j < L; ++j)
                        for (int k = 0; k < L; ++k) {
                            const Coord ijk = o.offsetBy(i, j, k);
                            if (!box.isInside(ijk)) continue;
                            double v = fn(Vec3(ijk.x(), ijk.y(), ijk.z()) * h);
                            if (!std::isfinite(v)) v = bg;
                            if (std::fabs(v) < bg) {
                                leaf->setValueOn(ijk, float(v));
                                any = true;
                            } else {
                                leaf->setValueOff(ijk, v < 0 ? -bg : bg);
                            }
                        }
                if (any) {
                    leaves[b] = std::move(leaf);
                    sign[b] = 0;
                }
            }
        });
    auto &tree = grid->tree();
    for (auto &leaf : leaves)
        if (leaf) tree.addLeaf(leaf.release());
    // From the internal nodes up only: the leaves hold the function's own
    // signs, inactive voxels too. A leaf's scanline fill would carry a sign
    // along each scanline into the inactive voxels past a band that ends at
    // a face of the box, from voxels outside the box (docs/method.md,
    // "Signs where the box cuts the surface": 215 voxels of the wrong sign
    // next to the octant example's band at 128 across).
    openvdb::tools::signedFloodFill(tree, true, 1, 1);
    for (size_t b = 0; b < blocks.size(); ++b) {
        if (sign[b] == 0 || (tree.getValue(blocks[b]) < 0) == (sign[b] < 0)) continue;
        tree.addTile(1, blocks[b], sign[b] < 0 ? -bg : bg, false);
    }
    openvdb::tools::prune(tree); // not pruneLevelSet: as in rebuildBandInPlace (reinit.cpp)
    return grid;
}

} // namespace nb
} // namespace vsi
