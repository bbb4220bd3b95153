// A reconstructed surface: level set or mesh (see result_surface.hpp).
#include "result_surface.hpp"

#include <openvdb/io/File.h>
#include <openvdb/tools/Interpolation.h>
#include <openvdb/tools/VolumeToMesh.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace vsi_acc {
namespace {

std::string lower(std::string s) {
    for (char &c : s) c = char(std::tolower(static_cast<unsigned char>(c)));
    return s;
}

bool endsWith(const std::string &s, const std::string &e) {
    return s.size() >= e.size() && lower(s.substr(s.size() - e.size())) == e;
}

// Möller-Trumbore; t > 1e-12 (relative to the ray's unit length).
bool rayTriangle(const V3 &o, const V3 &r, const V3 &a, const V3 &b, const V3 &c, double &t) {
    const V3 e1 = b - a, e2 = c - a, p = r.cross(e2);
    const double det = e1.dot(p);
    if (std::fabs(det) < 1e-300) return false;
    const double inv = 1 / det;
    const V3 s = o - a;
    const double u = s.dot(p) * inv;
    if (u < 0 || u > 1) return false;
    const V3 q = s.cross(e1);
    const double v = r.dot(q) * inv;
    if (v < 0 || u + v > 1) return false;
    t = e2.dot(q) * inv;
    return t > 1e-12;
}

// Squared distance from p to triangle abc (Ericson, Real-Time Collision
// Detection, 5.1.5).
double pointTriangle2(const V3 &p, const V3 &a, const V3 &b, const V3 &c) {
    const V3 ab = b - a, ac = c - a, ap = p - a;
    const double d1 = ab.dot(ap), d2 = ac.dot(ap);
    if (d1 <= 0 && d2 <= 0) return ap.lengthSqr();
    const V3 bp = p - b;
    const double d3 = ab.dot(bp), d4 = ac.dot(bp);
    if (d3 >= 0 && d4 <= d3) return bp.lengthSqr();
    const double vc = d1 * d4 - d3 * d2;
    if (vc <= 0 && d1 >= 0 && d3 <= 0) return (p - (a + ab * (d1 / (d1 - d3)))).lengthSqr();
    const V3 cp = p - c;
    const double d5 = ab.dot(cp), d6 = ac.dot(cp);
    if (d6 >= 0 && d5 <= d6) return cp.lengthSqr();
    const double vb = d5 * d2 - d1 * d6;
    if (vb <= 0 && d2 >= 0 && d6 <= 0) return (p - (a + ac * (d2 / (d2 - d6)))).lengthSqr();
    const double va = d3 * d6 - d5 * d4;
    if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0)
        return (p - (b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6))))).lengthSqr();
    const double den = 1 / (va + vb + vc);
    return (p - (a + ab * (vb * den) + ac * (vc * den))).lengthSqr();
}

V3 vec(const openvdb::Vec3s &v) { return V3(v[0], v[1], v[2]); }

double readScalar(std::istream &in, const std::string &type, bool binary) {
    if (!binary) {
        double x;
        if (!(in >> x)) throw std::runtime_error("truncated ASCII PLY");
        return x;
    }
    auto rd = [&](void *p, size_t n) {
        if (!in.read(static_cast<char *>(p), std::streamsize(n))) throw std::runtime_error("truncated PLY");
    };
    if (type == "char" || type == "int8") { int8_t v; rd(&v, 1); return v; }
    if (type == "uchar" || type == "uint8") { uint8_t v; rd(&v, 1); return v; }
    if (type == "short" || type == "int16") { int16_t v; rd(&v, 2); return v; }
    if (type == "ushort" || type == "uint16") { uint16_t v; rd(&v, 2); return v; }
    if (type == "int" || type == "int32") { int32_t v; rd(&v, 4); return v; }
    if (type == "uint" || type == "uint32") { uint32_t v; rd(&v, 4); return v; }
    if (type == "float" || type == "float32") { float v; rd(&v, 4); return v; }
    if (type == "double" || type == "float64") { double v; rd(&v, 8); return v; }
    throw std::runtime_error("PLY property type '" + type + "' is not supported");
}

} // namespace

ResultSurface::ResultSurface(const std::string &path, double h, double band) {
    openvdb::initialize();
    if (endsWith(path, ".vdb")) {
        openvdb::GridPtrVecPtr grids;
        try {
            openvdb::io::File f(path);
            f.open();
            grids = f.getGrids();
            f.close();
        } catch (const std::exception &e) {
            throw std::runtime_error(path + ": " + e.what());
        }
        openvdb::FloatGrid::Ptr pick;
        for (auto &g : *grids) {
            auto fg = openvdb::gridPtrCast<openvdb::FloatGrid>(g);
            if (!fg) continue;
            if (fg->getName() == "surface") { pick = fg; break; }
            if (!pick && fg->getGridClass() == openvdb::GRID_LEVEL_SET) pick = fg;
        }
        if (!pick)
            for (auto &g : *grids)
                if ((pick = openvdb::gridPtrCast<openvdb::FloatGrid>(g))) break;
        if (!pick) throw std::runtime_error(path + ": no float grid");
        phi_ = pick;
        const openvdb::Vec3d vs = phi_->voxelSize();
        if (std::fabs(vs[0] - vs[1]) > 1e-9 * vs[0] || std::fabs(vs[0] - vs[2]) > 1e-9 * vs[0])
            throw std::runtime_error(path + ": voxels are not cubes");
        h_ = h > 0 ? h : vs[0];
        background_ = std::fabs(phi_->background());
        openvdb::CoordBBox b = phi_->evalActiveVoxelBoundingBox();
        b.expand(1);
        box_ = phi_->transform().indexToWorld(b);
        std::vector<openvdb::Vec4I> quads;
        openvdb::tools::volumeToMesh(*phi_, pts_, tris_, quads, 0.0, 0.0);
        for (const openvdb::Vec4I &q : quads) {
            tris_.emplace_back(q[0], q[1], q[2]);
            tris_.emplace_back(q[0], q[2], q[3]);
        }
        return;
    }
    if (!(h > 0)) throw std::runtime_error(path + ": a mesh has no voxel size: give --voxel-size");
    h_ = h;
    band_ = band * h;
    readMesh(path);
    if (tris_.empty()) throw std::runtime_error(path + ": no triangles");
    box_ = openvdb::BBoxd();
    for (const auto &p : pts_) box_.expand(vec(p));
    box_.expand(h_);
    buildCells();
}

namespace {
uint64_t cellKey(long i, long j, long k) {
    return (uint64_t(i + (1 << 20)) << 42) | (uint64_t(j + (1 << 20)) << 21) | uint64_t(k + (1 << 20));
}
} // namespace

// Triangles bucketed by the cubes their bounding boxes overlap; the cube
// is twice the voxel or twice the longest edge, whichever is larger.
void ResultSurface::buildCells() {
    double longest = 0;
    for (const openvdb::Vec3I &t : tris_)
        for (int k = 0; k < 3; ++k)
            longest = std::max(longest, (vec(pts_[t[k]]) - vec(pts_[t[(k + 1) % 3]])).length());
    cell_ = std::max(2 * h_, 2 * longest);
    for (size_t i = 0; i < tris_.size(); ++i) {
        V3 lo = vec(pts_[tris_[i][0]]), hi = lo;
        for (int k = 1; k < 3; ++k) {
            lo = openvdb::math::minComponent(lo, vec(pts_[tris_[i][k]]));
            hi = openvdb::math::maxComponent(hi, vec(pts_[tris_[i][k]]));
        }
        for (long a = long(std::floor(lo[0] / cell_)); a <= long(std::floor(hi[0] / cell_)); ++a)
            for (long b = long(std::floor(lo[1] / cell_)); b <= long(std::floor(hi[1] / cell_)); ++b)
                for (long c = long(std::floor(lo[2] / cell_)); c <= long(std::floor(hi[2] / cell_)); ++c)
                    cells_[cellKey(a, b, c)].push_back(uint32_t(i));
    }
}

long ResultSurface::nearest(const V3 &x, double reach, double &dist) const {
    // The 27 cubes around x first (they hold every triangle within one cube
    // of x), then all cubes within reach if nothing that near was found.
    const long ci = long(std::floor(x[0] / cell_)), cj = long(std::floor(x[1] / cell_)),
               ck = long(std::floor(x[2] / cell_));
    double best2 = std::numeric_limits<double>::infinity();
    long bestT = -1;
    auto scan = [&](long r) {
        for (long a = ci - r; a <= ci + r; ++a)
            for (long b = cj - r; b <= cj + r; ++b)
                for (long c = ck - r; c <= ck + r; ++c) {
                    auto it = cells_.find(cellKey(a, b, c));
                    if (it == cells_.end()) continue;
                    for (uint32_t t : it->second) {
                        const openvdb::Vec3I &T = tris_[t];
                        const double d2 = pointTriangle2(x, vec(pts_[T[0]]), vec(pts_[T[1]]), vec(pts_[T[2]]));
                        if (d2 < best2) best2 = d2, bestT = long(t);
                    }
                }
    };
    scan(1);
    // no farther than the mesh's box reaches from x
    const V3 far = openvdb::math::maxComponent(x - box_.min(), box_.max() - x);
    reach = std::min(reach, far.length());
    if (!(best2 <= cell_ * cell_)) scan(long(std::ceil(reach / cell_)) + 1);
    dist = std::sqrt(best2);
    if (!(dist <= reach)) return -1;
    return bestT;
}

void ResultSurface::readMesh(const std::string &path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw std::runtime_error(path + ": cannot open");
    if (endsWith(path, ".obj")) {
        std::string line;
        while (std::getline(in, line)) {
            std::istringstream ls(line);
            std::string k;
            ls >> k;
            if (k == "v") {
                double x, y, z;
                if (!(ls >> x >> y >> z)) throw std::runtime_error(path + ": bad vertex line");
                pts_.emplace_back(float(x), float(y), float(z));
            } else if (k == "f") {
                std::vector<int> ids;
                std::string tok;
                while (ls >> tok) {
                    int i = std::atoi(tok.c_str());
                    if (i < 0) i = int(pts_.size()) + i + 1;
                    if (i < 1 || i > int(pts_.size())) throw std::runtime_error(path + ": face index out of range");
                    ids.push_back(i - 1);
                }
                for (size_t j = 2; j < ids.size(); ++j)
                    tris_.emplace_back(ids[0], ids[j - 1], ids[j]);
            }
        }
        return;
    }
    if (!endsWith(path, ".ply")) throw std::runtime_error(path + ": expected .vdb, .ply or .obj");
    std::string line, format;
    size_t nv = 0, nf = 0;
    std::vector<std::pair<std::string, std::string>> vprops; // type, name
    std::string fCount, fIndex;
    std::string current;
    std::getline(in, line);
    if (line.rfind("ply", 0) != 0) throw std::runtime_error(path + ": not a PLY file");
    while (std::getline(in, line)) {
        if (!line.empty() && line.back() == '\r') line.pop_back();
        std::istringstream ls(line);
        std::string k;
        ls >> k;
        if (k == "format") ls >> format;
        else if (k == "element") {
            ls >> current;
            size_t n;
            ls >> n;
            if (current == "vertex") nv = n;
            else if (current == "face") nf = n;
            else if (n) throw std::runtime_error(path + ": PLY element '" + current + "' is not supported");
        } else if (k == "property") {
            std::string t;
            ls >> t;
            if (t == "list") {
                std::string ct, it, name;
                ls >> ct >> it >> name;
                if (current == "face") fCount = ct, fIndex = it;
            } else if (current == "vertex") {
                std::string name;
                ls >> name;
                vprops.emplace_back(t, name);
            }
        } else if (k == "end_header") break;
    }
    const bool binary = format == "binary_little_endian";
    if (!binary && format != "ascii") throw std::runtime_error(path + ": PLY format '" + format + "' is not supported");
    int ix = -1, iy = -1, iz = -1;
    for (size_t i = 0; i < vprops.size(); ++i) {
        if (vprops[i].second == "x") ix = int(i);
        if (vprops[i].second == "y") iy = int(i);
        if (vprops[i].second == "z") iz = int(i);
    }
    if (ix < 0 || iy < 0 || iz < 0) throw std::runtime_error(path + ": PLY vertices without x, y, z");
    std::vector<double> v(vprops.size());
    for (size_t i = 0; i < nv; ++i) {
        for (size_t p = 0; p < vprops.size(); ++p) v[p] = readScalar(in, vprops[p].first, binary);
        pts_.emplace_back(float(v[size_t(ix)]), float(v[size_t(iy)]), float(v[size_t(iz)]));
    }
    for (size_t i = 0; i < nf; ++i) {
        const int n = int(readScalar(in, fCount, binary));
        std::vector<int> ids(size_t(std::max(n, 0)));
        for (int &id : ids) {
            id = int(readScalar(in, fIndex, binary));
            if (id < 0 || size_t(id) >= nv) throw std::runtime_error(path + ": face index out of range");
        }
        for (size_t j = 2; j < ids.size(); ++j) tris_.emplace_back(ids[0], ids[j - 1], ids[j]);
    }
}

double ResultSurface::phi(const V3 &x) const {
    if (!phi_) return std::numeric_limits<double>::quiet_NaN();
    return openvdb::tools::BoxSampler::sample(phi_->tree(), phi_->transform().worldToIndex(x));
}

double ResultSurface::distance(const V3 &x) const {
    if (phi_) {
        const double v = std::fabs(phi(x));
        return v >= 0.999 * background_ ? std::numeric_limits<double>::infinity() : v;
    }
    double d;
    return nearest(x, band_, d) < 0 ? std::numeric_limits<double>::infinity() : d;
}

V3 ResultSurface::normalAt(const V3 &x) const {
    if (phi_) {
        const double d = h_;
        V3 g(phi(x + V3(d, 0, 0)) - phi(x - V3(d, 0, 0)), phi(x + V3(0, d, 0)) - phi(x - V3(0, d, 0)),
             phi(x + V3(0, 0, d)) - phi(x - V3(0, 0, d)));
        return g.unitSafe();
    }
    double d;
    long t = nearest(x, std::numeric_limits<double>::infinity(), d);
    if (t < 0) return V3(0.0);
    const openvdb::Vec3I &T = tris_[size_t(t)];
    const V3 a = vec(pts_[T[0]]), b = vec(pts_[T[1]]), c = vec(pts_[T[2]]);
    return (b - a).cross(c - a).unitSafe();
}

bool ResultSurface::firstHit(const V3 &o, const V3 &r, V3 &x, V3 &n) const {
    if (!phi_) {
        double best = std::numeric_limits<double>::max();
        bool any = false;
        for (const openvdb::Vec3I &t : tris_) {
            const V3 a = vec(pts_[t[0]]), b = vec(pts_[t[1]]), c = vec(pts_[t[2]]);
            double s;
            if (rayTriangle(o, r, a, b, c, s) && s < best) {
                best = s;
                n = (b - a).cross(c - a).unitSafe();
                any = true;
            }
        }
        if (any) x = o + best * r;
        return any;
    }
    // Clip to the band's box, then march: steps of half |phi| (a distance
    // in the band, at least the band width outside it), at least a tenth of
    // a voxel; the first sign change is refined by bisection.
    double t0 = 0, t1 = std::numeric_limits<double>::max();
    for (int a = 0; a < 3; ++a) {
        if (std::fabs(r[a]) < 1e-300) {
            if (o[a] < box_.min()[a] || o[a] > box_.max()[a]) return false;
            continue;
        }
        double ta = (box_.min()[a] - o[a]) / r[a], tb = (box_.max()[a] - o[a]) / r[a];
        if (ta > tb) std::swap(ta, tb);
        t0 = std::max(t0, ta);
        t1 = std::min(t1, tb);
    }
    if (!(t0 < t1)) return false;
    double t = t0, f = phi(o + t * r);
    const bool outside = f > 0;
    while (t < t1) {
        const double step = std::max(0.5 * std::fabs(f), 0.1 * h_);
        const double tn = std::min(t + step, t1);
        const double fn = phi(o + tn * r);
        if ((fn > 0) != outside) {
            double lo = t, hi = tn;
            for (int k = 0; k < 60; ++k) {
                const double m = 0.5 * (lo + hi);
                ((phi(o + m * r) > 0) == outside ? lo : hi) = m;
            }
            x = o + 0.5 * (lo + hi) * r;
            n = normalAt(x);
            return true;
        }
        if (tn >= t1) break;
        t = tn;
        f = fn;
    }
    return false;
}

} // namespace vsi_acc
