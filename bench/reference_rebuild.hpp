// The band rebuild as it was before the leaf-local sweep (narrowband/
// reinit.cpp at commit bdcdef1): dilate with tools::dilateActiveValues, pin
// the zero crossings through accessors, tools::sdfToSdf, pin, trim. Kept as
// the unoptimised path: tests/test_perf_equiv.cpp checks rebuildBand gives
// its grid bit for bit, vsi_bench times both.
#pragma once

#include "narrowband/narrowband.hpp"

#include <openvdb/tools/ChangeBackground.h>
#include <openvdb/tools/FastSweeping.h>
#include <openvdb/tools/Morphology.h>
#include <openvdb/tools/Prune.h>
#include <openvdb/tree/LeafManager.h>

#include <cmath>
#include <vector>

namespace vsi {
namespace bench {

using nb::Coord;
using nb::CoordBBox;
using nb::FloatGrid;
using nb::RebuildOptions;
using nb::Vec3;

// True when voxel p (value v) has one of its 26 neighbours across the zero
// set: every corner of a cell that the zero set crosses, so that trilinear
// phi keeps its zero set exactly where it was.
template <typename Acc> inline bool atInterface(const Acc &acc, const Coord &p, float v) {
    for (int i = -1; i <= 1; ++i)
        for (int j = -1; j <= 1; ++j)
            for (int k = -1; k <= 1; ++k) {
                const float w = acc.getValue(p.offsetBy(i, j, k));
                if ((w < 0) != (v < 0)) return true;
            }
    return false;
}

inline FloatGrid::Ptr referenceRebuild(const FloatGrid &phi, const RebuildOptions &opt) {
    using LeafT = FloatGrid::TreeType::LeafNodeType;
    const double h = phi.voxelSize()[0];
    const float bg = float(opt.halfWidth * h);
    FloatGrid::Ptr g = phi.deepCopy();
    auto &tree = g->tree();

    // 1. Grow the band: a front that moved up to a voxel or two, or a larger
    //    requested half-width, must find active voxels to land on.
    const int grow = 1 + opt.extraDilation;
    openvdb::tools::dilateActiveValues(tree, grow, openvdb::tools::NN_FACE_EDGE,
                                       openvdb::tools::IGNORE_TILES);
    {
        auto acc = g->getAccessor();
        for (const auto &kb : opt.keep) {
            const int r = int(std::ceil(kb.second));
            const Coord c(int(std::lround(kb.first.x())), int(std::lround(kb.first.y())),
                          int(std::lround(kb.first.z())));
            for (int i = -r; i <= r; ++i)
                for (int j = -r; j <= r; ++j)
                    for (int k = -r; k <= r; ++k) {
                        const Coord p = c.offsetBy(i, j, k);
                        if (!opt.box.isInside(p)) continue;
                        if ((Vec3(p.x(), p.y(), p.z()) - kb.first).length() <= kb.second)
                            acc.setActiveState(p, true);
                    }
        }
    }
    // Keep the active set inside the box.
    {
        openvdb::tree::LeafManager<FloatGrid::TreeType> lm(tree);
        const CoordBBox box = opt.box;
        lm.foreach([box](LeafT &leaf, size_t) {
            if (box.isInside(leaf.getNodeBoundingBox())) return;
            for (auto it = leaf.beginValueOn(); it; ++it)
                if (!box.isInside(it.getCoord())) it.setValueOff();
        });
    }

    // 2. Remember the zero crossings: the values of the voxels next to the
    //    zero set, normalised by their central-difference gradient. For a
    //    signed distance input this is the identity, so the zero set does
    //    not drift however often the band is rebuilt (tests/test_reinit).
    struct Pin {
        Coord ijk;
        float v;
    };
    std::vector<std::vector<Pin>> pins;
    {
        openvdb::tree::LeafManager<const FloatGrid::TreeType> lm(phi.tree());
        pins.resize(lm.leafCount());
        lm.foreach([&](const LeafT &leaf, size_t n) {
            auto acc = phi.getConstAccessor();
            for (auto it = leaf.cbeginValueOn(); it; ++it) {
                const Coord p = it.getCoord();
                const float v = *it;
                if (!opt.box.isInside(p) || !atInterface(acc, p, v)) continue;
                // v/|grad v| (central differences): the identity on a signed
                // distance function up to O(h^2 kappa^2), so the zero set does
                // not drift however often the band is rebuilt. sdfToSdf's own
                // estimate (per-axis crossings) shrinks a sphere of radius 30
                // voxels by 0.09 voxel in 100 rebuilds (tests/test_engine.cpp).
                const double gx =
                    acc.getValue(p.offsetBy(1, 0, 0)) - acc.getValue(p.offsetBy(-1, 0, 0));
                const double gy =
                    acc.getValue(p.offsetBy(0, 1, 0)) - acc.getValue(p.offsetBy(0, -1, 0));
                const double gz =
                    acc.getValue(p.offsetBy(0, 0, 1)) - acc.getValue(p.offsetBy(0, 0, -1));
                const double gl = std::sqrt(gx * gx + gy * gy + gz * gz) / (2 * h);
                // A kink (|grad| far from 1) keeps its value.
                const float pinned = (gl > 0.2 && gl < 5) ? float(v / gl) : v;
                pins[n].push_back({p, pinned});
            }
        });
    }

    // 3. Fast sweeping on the grown active set.
    FloatGrid::Ptr s = openvdb::tools::sdfToSdf(*g, 0.0f, 1);
    s->setTransform(phi.transform().copy());
    s->setGridClass(openvdb::GRID_LEVEL_SET);
    s->setName(phi.getName());
    auto &st = s->tree();
    {
        auto acc = s->getAccessor();
        for (const auto &leafPins : pins)
            for (const Pin &p : leafPins) acc.setValueOn(p.ijk, p.v);
    }

    // 4. Trim beyond the half-width, except the keep balls; values that the
    //    sweep could not reach (disconnected bits) are treated as far.
    {
        std::vector<std::pair<Vec3, double>> keep = opt.keep;
        openvdb::tree::LeafManager<FloatGrid::TreeType> lm(st);
        lm.foreach([&](LeafT &leaf, size_t) {
            for (auto it = leaf.beginValueOn(); it; ++it) {
                const float v = *it;
                if (std::fabs(v) <= bg) continue;
                bool kept = false;
                if (std::fabs(v) < 1e30f) {
                    const Coord p = it.getCoord();
                    const Vec3 q(p.x(), p.y(), p.z());
                    for (const auto &kb : keep)
                        if ((q - kb.first).length() <= kb.second) {
                            kept = true;
                            break;
                        }
                }
                if (!kept) leaf.setValueOff(it.pos(), v < 0 ? -bg : bg);
            }
        });
    }
    // Background and inactive values back to +-bg (sdfToSdf used +-FLT_MAX).
    openvdb::tools::changeLevelSetBackground(st, bg);
    openvdb::tools::pruneLevelSet(st);
    return s;
}

} // namespace bench
} // namespace vsi
