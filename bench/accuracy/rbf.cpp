// vsi_rbf: the reference a user would pick instead of vsi, given the oracle
// (issue 13): a Hermite RBF implicit through the true position and true
// normal of every constraint (Macêdo, Gois & Velho, "Hermite radial basis
// functions implicits", Computer Graphics Forum 2011):
//
//   f(x) = sum_j a_j phi(x - p_j) - b_j . grad phi(x - p_j) + c . x + d,
//   f(p_i) = 0,  grad f(p_i) = n_i,  sum_j a_j = 0,  sum_j a_j p_j + b_j = 0,
//
// with the kernel phi(v) = |v|^3. (The biharmonic |v| is not differentiable
// at 0, so its Hermite system has no gradient-gradient block; |v|^3 is C^2,
// conditionally positive definite of order 2, and the kernel of the paper's
// experiments.) A dense symmetric system of 4n + 4 unknowns, solved by LU
// with full pivoting. The constraints come from `vsi_score --oracle`: every
// point at its closest true point with the true normal, every ray at its
// true hit with its record's N_i. f is sampled on the grid of a vsi result
// (--like) or of --resolution over the domain, and redistanced to a signed
// distance level set with the same zero crossings, so that vsi_score
// scores it exactly as it scores vsi's .vdb.
#include "options.hpp"
#include "truth_surface.hpp"

#include <Eigen/Dense>
#include <openvdb/io/File.h>
#include <openvdb/tools/FastSweeping.h>
#include <openvdb/tools/SignedFloodFill.h>
#include <tbb/parallel_for.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

using namespace vsi_acc;

namespace {

const char *kUsage =
    "Usage: vsi_rbf --oracle ORACLE.txt --domain X0,Y0,Z0,X1,Y1,Z1 (--like VSI.vdb | --resolution N)\n"
    "               -o RESULT.vdb\n"
    "\n"
    "The Hermite RBF implicit (kernel |x|^3, linear polynomial) through the oracle's\n"
    "positions and normals (vsi_score --oracle), sampled on the grid of a vsi result\n"
    "(its transform) or with N voxels across the domain's longest side, and written\n"
    "as a signed distance level set named 'surface' (negative inside).";

std::vector<Option> table() {
    return {
        {"--oracle", nullptr, "FILE", "the oracle's constraints: lines 'point|ray X Y Z NX NY NZ' (required)"},
        {"--domain", nullptr, "X0,Y0,Z0,X1,Y1,Z1", "the box sampled (required; the scene's domain record)"},
        {"--like", nullptr, "VSI.vdb", "take the grid (voxel size, transform) of this result"},
        {"--resolution", nullptr, "N", "else: voxels across the domain's longest side"},
        {"--half-width", nullptr, "W", "half width of the level set's band, voxels (default 3)"},
        {"--output", "-o", "RESULT.vdb", "the level set (required)"},
        {"--quiet", "-q", nullptr, "no summary on stderr"},
    };
}

struct Constraint {
    V3 p, n;
};

std::vector<Constraint> readOracle(const std::string &path) {
    std::ifstream in(path);
    if (!in) throw std::runtime_error(path + ": cannot open");
    std::vector<Constraint> out;
    std::string line;
    int no = 0;
    while (std::getline(in, line)) {
        ++no;
        const size_t hash = line.find('#');
        if (hash != std::string::npos) line.resize(hash);
        std::istringstream s(line);
        std::string kind;
        if (!(s >> kind)) continue;
        Constraint c;
        if ((kind != "point" && kind != "ray") ||
            !(s >> c.p[0] >> c.p[1] >> c.p[2] >> c.n[0] >> c.n[1] >> c.n[2]) || !(c.n.length() > 0.5))
            throw std::runtime_error(path + ":" + std::to_string(no) + ": expected 'point|ray X Y Z NX NY NZ'");
        c.n = c.n.unitSafe();
        out.push_back(c);
    }
    if (out.empty()) throw std::runtime_error(path + ": no constraints");
    return out;
}

// The interpolant: a_j, b_j, c, d of the header's formula.
struct Hrbf {
    std::vector<V3> p, b;
    std::vector<double> a;
    V3 c{0.0};
    double d = 0;

    double value(const V3 &x) const {
        double f = c.dot(x) + d;
        for (size_t j = 0; j < p.size(); ++j) {
            const V3 v = x - p[j];
            const double r = v.length();
            f += a[j] * r * r * r - 3 * r * b[j].dot(v);
        }
        return f;
    }
};

Hrbf solve(const std::vector<Constraint> &cs, double &residual, int &rank) {
    const int n = int(cs.size()), N = 4 * n + 4;
    Eigen::MatrixXd A = Eigen::MatrixXd::Zero(N, N);
    Eigen::VectorXd rhs = Eigen::VectorXd::Zero(N);
    // Unknowns: a_j at j, b_j at n + 3j, c at 4n, d at 4n + 3; rows alike
    // (f(p_i), grad f(p_i), the moment conditions).
    for (int i = 0; i < n; ++i) {
        for (int j = 0; j < n; ++j) {
            const V3 v = cs[size_t(i)].p - cs[size_t(j)].p;
            const double r = v.length();
            A(i, j) = r * r * r;
            for (int k = 0; k < 3; ++k) {
                A(i, n + 3 * j + k) = -3 * r * v[k];      // -grad phi
                A(n + 3 * i + k, j) = 3 * r * v[k];       //  grad phi
                for (int l = 0; l < 3; ++l)               // -Hessian of phi
                    A(n + 3 * i + k, n + 3 * j + l) =
                        r > 0 ? -3 * ((k == l ? r : 0) + v[k] * v[l] / r) : 0;
            }
        }
        for (int k = 0; k < 3; ++k) {
            A(i, 4 * n + k) = A(4 * n + k, i) = cs[size_t(i)].p[k];
            A(n + 3 * i + k, 4 * n + k) = A(4 * n + k, n + 3 * i + k) = 1;
            rhs(n + 3 * i + k) = cs[size_t(i)].n[k];
        }
        A(i, 4 * n + 3) = A(4 * n + 3, i) = 1;
    }
    Eigen::FullPivLU<Eigen::MatrixXd> lu(A);
    const Eigen::VectorXd x = lu.solve(rhs);
    residual = (A * x - rhs).norm() / rhs.norm();
    rank = int(lu.rank());
    Hrbf h;
    for (int j = 0; j < n; ++j) {
        h.p.push_back(cs[size_t(j)].p);
        h.a.push_back(x(j));
        h.b.push_back(V3(x(n + 3 * j), x(n + 3 * j + 1), x(n + 3 * j + 2)));
    }
    h.c = V3(x(4 * n), x(4 * n + 1), x(4 * n + 2));
    h.d = x(4 * n + 3);
    return h;
}

openvdb::math::Transform::Ptr gridOf(const Options &o, const V3 &lo, const V3 &hi) {
    if (o.has("--like")) {
        const std::string path = o.get("--like");
        openvdb::GridBase::Ptr g;
        try {
            openvdb::io::File f(path);
            f.open();
            openvdb::GridPtrVecPtr grids = f.readAllGridMetadata();
            f.close();
            if (grids->empty()) throw std::runtime_error("no grid");
            g = (*grids)[0];
            for (auto &c : *grids)
                if (c->getName() == "surface") g = c;
        } catch (const std::exception &e) {
            throw std::runtime_error(path + ": " + e.what());
        }
        return g->transform().copy();
    }
    if (!o.has("--resolution")) throw std::runtime_error("--like VSI.vdb or --resolution N is required");
    const V3 e = hi - lo;
    const double L = std::max(e[0], std::max(e[1], e[2]));
    return openvdb::math::Transform::createLinearTransform(L / o.number("--resolution", 96, 4, 4096));
}

int run(int argc, char **argv) {
    Options o(kUsage, table());
    if (!o.parse(argc, argv)) return 0;
    if (!o.positional().empty()) throw std::runtime_error("unexpected argument '" + o.positional()[0] + "'");
    for (const char *req : {"--oracle", "--domain", "--output"})
        if (!o.has(req)) throw std::runtime_error(std::string(req) + " is required");
    const auto t0 = std::chrono::steady_clock::now();
    openvdb::initialize();
    const std::vector<Constraint> cs = readOracle(o.get("--oracle"));
    const std::vector<double> dv = parseList(o.get("--domain"), 6, "--domain");
    const V3 lo(dv[0], dv[1], dv[2]), hi(dv[3], dv[4], dv[5]);
    if (!(lo[0] < hi[0] && lo[1] < hi[1] && lo[2] < hi[2])) throw std::runtime_error("--domain: empty box");
    const int W = int(o.number("--half-width", 3, 1, 32));
    const openvdb::math::Transform::Ptr xf = gridOf(o, lo, hi);
    const double h = xf->voxelSize()[0];

    double residual = 0;
    int rank = 0;
    const Hrbf f = solve(cs, residual, rank);
    const auto t1 = std::chrono::steady_clock::now();

    // f at every voxel of the domain (vertex-centred, as the engine), in
    // x-slabs in parallel; |grad f| = 1 at the constraints, so f/h is about
    // a distance in voxels near them.
    const openvdb::Vec3d ilo = xf->worldToIndex(openvdb::Vec3d(lo[0], lo[1], lo[2]));
    const openvdb::Vec3d ihi = xf->worldToIndex(openvdb::Vec3d(hi[0], hi[1], hi[2]));
    openvdb::Coord a, b;
    for (int k = 0; k < 3; ++k) {
        a[k] = int(std::floor(std::min(ilo[k], ihi[k])));
        b[k] = int(std::ceil(std::max(ilo[k], ihi[k])));
    }
    const openvdb::Coord dim = b - a + openvdb::Coord(1);
    if (double(dim.x()) * dim.y() * dim.z() > 2e9) throw std::runtime_error("grid too large");
    std::vector<float> val(size_t(dim.x()) * dim.y() * dim.z());
    auto at = [&](int i, int j, int k) -> float & {
        return val[(size_t(i) * dim.y() + j) * dim.z() + k];
    };
    tbb::parallel_for(0, dim.x(), [&](int i) {
        for (int j = 0; j < dim.y(); ++j)
            for (int k = 0; k < dim.z(); ++k) {
                const openvdb::Vec3d w = xf->indexToWorld(openvdb::Coord(a.x() + i, a.y() + j, a.z() + k));
                at(i, j, k) = float(f.value(V3(w[0], w[1], w[2])));
            }
    });
    // f / |grad f| (central differences on the samples) is a first-order
    // signed distance: the voxels where it is within the band's half width,
    // signs flood-filled, then redistanced by fast sweeping with the sign
    // and the zero crossings of f kept (tools::sdfToSdf; a mesh-based
    // rebuild would lose the sign of an open sheet that leaves the domain).
    const float bg = float(W * h);
    openvdb::FloatGrid::Ptr g = openvdb::FloatGrid::create(bg);
    g->setTransform(xf->copy());
    g->setGridClass(openvdb::GRID_LEVEL_SET);
    {
        auto acc = g->getAccessor();
        auto diff = [&](int i, int j, int k, int axis) {
            openvdb::Coord u(i, j, k), l(i, j, k);
            if (u[axis] + 1 < dim[axis]) u[axis] += 1;
            if (l[axis] > 0) l[axis] -= 1;
            if (u[axis] == l[axis]) return 0.0;
            return double(at(u.x(), u.y(), u.z()) - at(l.x(), l.y(), l.z())) / ((u[axis] - l[axis]) * h);
        };
        for (int i = 0; i < dim.x(); ++i)
            for (int j = 0; j < dim.y(); ++j)
                for (int k = 0; k < dim.z(); ++k) {
                    const double v = at(i, j, k);
                    if (std::fabs(v) > 8 * bg) continue; // |grad f| ~ 1 near the surface
                    const double gl = std::sqrt(std::pow(diff(i, j, k, 0), 2) + std::pow(diff(i, j, k, 1), 2) +
                                                std::pow(diff(i, j, k, 2), 2));
                    const double d = gl > 0 ? v / gl : v;
                    if (std::fabs(d) < bg) acc.setValue(a + openvdb::Coord(i, j, k), float(d));
                }
    }
    openvdb::tools::signedFloodFill(g->tree());
    openvdb::FloatGrid::Ptr ls = openvdb::tools::sdfToSdf(*g, 0.0f, 1);
    ls->setName("surface");
    ls->setGridClass(openvdb::GRID_LEVEL_SET);
    const auto t2 = std::chrono::steady_clock::now();
    const double tSolve = std::chrono::duration<double>(t1 - t0).count();
    const double tAll = std::chrono::duration<double>(t2 - t0).count();
    ls->insertMeta("rbf_kernel", openvdb::StringMetadata("cubic |x|^3, linear polynomial (Hermite)"));
    ls->insertMeta("rbf_constraints", openvdb::Int32Metadata(int(cs.size())));
    ls->insertMeta("rbf_relative_residual", openvdb::DoubleMetadata(residual));
    ls->insertMeta("rbf_seconds", openvdb::DoubleMetadata(tAll));
    writeVdb(ls, o.get("--output"));
    if (!o.has("--quiet"))
        std::fprintf(stderr,
                     "vsi_rbf: %zu constraints, %d unknowns (rank %d), relative residual %.2g; solve %.3f s, "
                     "all %.2f s; %d x %d x %d voxels of %.4g\n",
                     cs.size(), 4 * int(cs.size()) + 4, rank, residual, tSolve, tAll, dim.x(), dim.y(), dim.z(), h);
    if (residual > 1e-6) std::fprintf(stderr, "vsi_rbf: warning: the system is (nearly) singular\n");
    return 0;
}

} // namespace

int main(int argc, char **argv) {
    try {
        return run(argc, argv);
    } catch (const std::exception &e) {
        std::fprintf(stderr, "vsi_rbf: error: %s\n", e.what());
        return 2;
    }
}
