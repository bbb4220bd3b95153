// Initial surfaces of section 3.4 as narrow-band level sets, and the passive
// convection (16). Zhao's flow (15) itself runs through flowStep (wZhao > 0).
#include "narrowband.hpp"

#include <openvdb/tools/Interpolation.h>
#include <openvdb/tree/LeafManager.h>

#include <algorithm>
#include <cmath>

namespace vsi {
namespace nb {

FloatGrid::Ptr sampleFunction(const SdfFn &fn, double h, int halfWidth, const CoordBBox &box) {
    return sampleLevelSet(fn, h, halfWidth, box);
}

double sphereSdf(const Vec3 &x, const Vec3 &centre, double radius) {
    return (x - centre).length() - radius;
}

double boxSdf(const Vec3 &x, const Vec3 &mn, const Vec3 &mx) {
    const Vec3 c = 0.5 * (mn + mx), e = 0.5 * (mx - mn);
    Vec3 q;
    for (int a = 0; a < 3; ++a) q[a] = std::fabs(x[a] - c[a]) - e[a];
    const Vec3 qp(std::max(q[0], 0.0), std::max(q[1], 0.0), std::max(q[2], 0.0));
    return qp.length() + std::min(std::max(q[0], std::max(q[1], q[2])), 0.0);
}

double halfSpacesSdf(const Vec3 &x, const std::vector<std::pair<Vec3, double>> &planes) {
    double m = -std::numeric_limits<double>::max();
    for (const auto &p : planes) m = std::max(m, p.first.dot(x) - p.second);
    return m;
}

FloatGrid::Ptr resample(const FloatGrid &src, double h, int halfWidth, const CoordBBox &box) {
    const openvdb::math::Transform &xf = src.transform();
    return sampleFunction(
        [&](const Vec3 &x) {
            ConstAccessor acc(src.tree()); // per call: thread-safe
            return double(openvdb::tools::BoxSampler::sample(acc, xf.worldToIndex(x)));
        },
        h, halfWidth, box);
}

void convect(FloatGrid &phi, const DistanceField &df, double c) {
    const double h = phi.voxelSize()[0];
    using TreeT = FloatGrid::TreeType;
    using LeafT = TreeT::LeafNodeType;
    openvdb::tree::LeafManager<TreeT> lm(phi.tree(), 1);
    lm.foreach ([&](LeafT &leaf, size_t n) {
        ConstAccessor acc(phi.tree());
        auto dacc = df.nearest->getConstAccessor();
        float *dst = lm.getBuffer(n, 1).data();
        std::copy(leaf.buffer().data(), leaf.buffer().data() + LeafT::SIZE, dst);
        for (auto it = leaf.cbeginValueOn(); it; ++it) {
            const Coord p = it.getCoord();
            const double gx =
                acc.getValue(p.offsetBy(1, 0, 0)) - acc.getValue(p.offsetBy(-1, 0, 0));
            const double gy =
                acc.getValue(p.offsetBy(0, 1, 0)) - acc.getValue(p.offsetBy(0, -1, 0));
            const double gz =
                acc.getValue(p.offsetBy(0, 0, 1)) - acc.getValue(p.offsetBy(0, 0, -1));
            const double g = std::sqrt(gx * gx + gy * gy + gz * gz) / (2 * h);
            const int i = dacc.getValue(p);
            const double d =
                i >= 0 ? (Vec3(p.x(), p.y(), p.z()) * h - df.points[size_t(i)]).length() : 0.0;
            dst[it.pos()] = float(*it + c * d * g);
        }
    });
    lm.swapLeafBuffer(1);
}

} // namespace nb
} // namespace vsi
