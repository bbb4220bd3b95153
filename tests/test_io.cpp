// Tests of the outputs (io/) and the convex hull (core/hull.*).
//
// The writers' input is a vsi_result_s built here by hand: a level-set sphere
// (tools::createLevelSetSphere), a few constraints, and their residuals
// computed analytically (ray-sphere intersection). No solve is needed.
#include "core/hull.hpp"
#include "core/internal.hpp"
#include "core/summary.hpp"

#include <openvdb/io/File.h>
#include <openvdb/tools/Interpolation.h>
#include <openvdb/tools/LevelSetSphere.h>

#include <ImfRgbaFile.h>
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <dirent.h>
#include <fstream>
#include <map>
#include <memory>
#include <random>
#include <sstream>
#include <sys/stat.h>
#include <unistd.h>

using vsi::HalfSpace;
using vsi::Vec3;

namespace {

// ---- fixtures ------------------------------------------------------------------

std::string tempDir()
{
    static std::string dir = [] {
        char tmpl[] = "/tmp/vsi_test_io.XXXXXX";
        const char *d = ::mkdtemp(tmpl);
        return std::string(d ? d : "/tmp");
    }();
    return dir;
}
std::string out(const std::string &name) { return tempDir() + "/" + name; }

bool exists(const std::string &p)
{
    struct stat st;
    return ::stat(p.c_str(), &st) == 0;
}

std::string slurp(const std::string &p)
{
    std::ifstream f(p, std::ios::binary);
    std::ostringstream s;
    s << f.rdbuf();
    return s.str();
}

// Names in a directory containing ".tmp." (leftover temporaries).
int countTemporaries(const std::string &dir)
{
    int n = 0;
    if (DIR *d = ::opendir(dir.c_str())) {
        while (dirent *e = ::readdir(d))
            if (std::strstr(e->d_name, ".tmp.")) ++n;
        ::closedir(d);
    }
    return n;
}

struct ResultDeleter {
    void operator()(vsi_result *r) const { vsi_result_free(r); }
};
using ResultPtr = std::unique_ptr<vsi_result, ResultDeleter>;

vsi::Constraint pointC(const Vec3 &p)
{
    vsi::Constraint c;
    c.kind = VSI_POINT;
    c.position = p;
    return c;
}

vsi::Constraint rayC(const Vec3 &o, Vec3 d, const Vec3 &n)
{
    vsi::Constraint c;
    c.kind = VSI_NORMAL;
    c.position = o;
    d.normalize();
    c.direction = d;
    Vec3 nn = n;
    nn.normalize();
    c.normal = nn;
    c.raw = n;
    return c;
}

// Analytic residual of a constraint against the sphere |x - c| = R.
vsi_residual sphereResidual(const vsi::Constraint &k, const Vec3 &c, double R, double h)
{
    vsi_residual r{};
    r.kind = k.kind;
    if (k.kind == VSI_POINT) {
        r.phi_voxels = ((k.position - c).length() - R) / h;
        return r;
    }
    const Vec3 oc = k.position - c;
    const double b = oc.dot(k.direction), q = oc.lengthSqr() - R * R, disc = b * b - q;
    if (disc < 0 || -b - std::sqrt(disc) <= 0) {
        r.hit = 0;
        r.angle_deg = NAN;
        return r;
    }
    const double t = -b - std::sqrt(disc);
    const Vec3 x = k.position + k.direction * t;
    Vec3 n = x - c;
    n.normalize();
    r.hit = 1;
    r.depth = t;
    for (int a = 0; a < 3; ++a) {
        r.hit_position[a] = x[a];
        r.surface_normal[a] = n[a];
    }
    r.angle_deg = std::acos(std::max(-1.0, std::min(1.0, n.dot(k.normal)))) * 180.0 / M_PI;
    return r;
}

struct Sphere {
    Vec3 c{0.1, 0.2, -0.1};
    double R = 1.0, h = 0.05;
};

// A result holding a sphere, three points on it, two rays that hit, one miss.
ResultPtr sphereResult(const Sphere &s = Sphere(), std::vector<vsi::Constraint> cs = {})
{
    openvdb::initialize();
    auto *r = new vsi_result_s;
    r->grid = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(
        float(s.R), openvdb::Vec3f(s.c), float(s.h), 4.0f);
    r->grid->setTransform(openvdb::math::Transform::createLinearTransform(s.h)); // exact h
    r->grid->setName("surface");
    if (cs.empty()) {
        cs.push_back(pointC(s.c + Vec3(s.R, 0, 0)));
        cs.push_back(pointC(s.c + Vec3(0, s.R, 0)));
        cs.push_back(pointC(s.c + Vec3(0, 0, s.R)));
        cs.push_back(rayC(s.c + Vec3(5, 0.3, 0.2), Vec3(-1, 0, 0), Vec3(1, 0.2, 0.1)));
        cs.push_back(rayC(s.c + Vec3(0.2, 5, 0.4), Vec3(0, -1, 0), Vec3(0, 1, 0)));
        cs.push_back(rayC(s.c + Vec3(5, 0, 1.5), Vec3(-1, 0, 0), Vec3(1, 0, 0))); // passes over it
    }
    r->constraints = cs;
    for (const auto &k : cs) r->residuals.push_back(sphereResidual(k, s.c, s.R, s.h));
    r->params.v[VSI_PARAM_ALPHA] = 0.7;
    r->params.v[VSI_PARAM_RESOLUTION] = 50;
    vsi_summary &m = r->summary;
    m.stop_reason = VSI_STOP_CONVERGED;
    m.converged = 1;
    m.iterations = 123;
    m.init_iterations = 45;
    m.init_used = VSI_INIT_ZHAO;
    m.smoothing_used = VSI_SMOOTH_VOLUME;
    m.voxel_size = s.h;
    for (int k = 0; k < 3; ++k) {
        m.domain_min[k] = s.c[k] - 1.5;
        m.domain_max[k] = s.c[k] + 1.5;
    }
    m.active_voxels = r->grid->activeVoxelCount();
    m.grid_bytes = r->grid->memUsage();
    m.e_total = 12.5;
    m.e_normal = 0.25;
    m.e_point = 0.125;
    m.area = 4 * M_PI;
    m.volume = 4.0 / 3.0 * M_PI;
    m.max_point_residual_voxels = 0.01;
    m.mean_angle_deg = 3.5;
    m.max_angle_deg = 6.0;
    m.rays_hit = 2;
    m.rays_total = 3;
    m.seconds_init = 0.5;
    m.seconds_flow = 1.5;
    for (int i = 0; i < 3; ++i) {
        vsi_energy_record e{};
        e.iteration = 10 * i;
        e.time = 0.1 * i;
        e.e_total = 13 - i;
        e.e_normal = 0.3;
        e.e_point = 0.2;
        e.area = 12.6;
        e.volume = 4.19;
        e.max_speed = i == 0 ? NAN : 0.01; // NaN must come out as null
        e.rays_hit = 2;
        r->energies.push_back(e);
    }
    return ResultPtr(r);
}

// ---- mesh parsing ----------------------------------------------------------------

struct MeshData {
    std::vector<Vec3> v, n;
    std::vector<std::array<int, 3>> f;
};

uint32_t le32(const unsigned char *p)
{
    return uint32_t(p[0]) | uint32_t(p[1]) << 8 | uint32_t(p[2]) << 16 | uint32_t(p[3]) << 24;
}
float lefloat(const unsigned char *p)
{
    const uint32_t u = le32(p);
    float f;
    std::memcpy(&f, &u, 4);
    return f;
}

// A strict reader of the PLY layout the writer promises; false on any deviation.
bool readPly(const std::string &path, MeshData &m, std::string &err)
{
    const std::string s = slurp(path);
    const size_t end = s.find("end_header\n");
    if (s.compare(0, 4, "ply\n") != 0 || end == std::string::npos) { err = "no PLY header"; return false; }
    std::istringstream hs(s.substr(0, end));
    std::string line;
    long nv = -1, nf = -1;
    std::vector<std::string> props;
    bool sawFormat = false, sawList = false;
    while (std::getline(hs, line)) {
        std::istringstream ls(line);
        std::string w;
        ls >> w;
        if (w == "format") { std::string f; ls >> f; sawFormat = f == "binary_little_endian"; }
        else if (w == "element") { std::string e; long n; ls >> e >> n; (e == "vertex" ? nv : nf) = n; }
        else if (w == "property") {
            std::string t, name;
            ls >> t;
            if (t == "list") { std::string a, b; ls >> a >> b >> name; sawList = a == "uchar" && b == "int" && name == "vertex_indices"; }
            else { ls >> name; if (t == "float") props.push_back(name); }
        }
    }
    if (!sawFormat || !sawList || nv < 0 || nf < 0) { err = "bad header"; return false; }
    if (props != std::vector<std::string>{"x", "y", "z", "nx", "ny", "nz"}) { err = "bad vertex properties"; return false; }
    const size_t body = end + 11;
    if (s.size() != body + size_t(nv) * 24 + size_t(nf) * 13) { err = "wrong body size"; return false; }
    const unsigned char *p = reinterpret_cast<const unsigned char *>(s.data()) + body;
    for (long i = 0; i < nv; ++i, p += 24) {
        m.v.emplace_back(lefloat(p), lefloat(p + 4), lefloat(p + 8));
        m.n.emplace_back(lefloat(p + 12), lefloat(p + 16), lefloat(p + 20));
    }
    for (long i = 0; i < nf; ++i, p += 13) {
        if (p[0] != 3) { err = "non-triangle face"; return false; }
        std::array<int, 3> t{int(le32(p + 1)), int(le32(p + 5)), int(le32(p + 9))};
        for (int k : t)
            if (k < 0 || k >= nv) { err = "index out of range"; return false; }
        m.f.push_back(t);
    }
    return true;
}

bool readObj(const std::string &path, MeshData &m, std::string &err)
{
    std::ifstream f(path);
    std::string line;
    while (std::getline(f, line)) {
        std::istringstream ls(line);
        std::string w;
        ls >> w;
        if (w == "v") { double x, y, z; ls >> x >> y >> z; m.v.emplace_back(x, y, z); }
        else if (w == "vn") { double x, y, z; ls >> x >> y >> z; m.n.emplace_back(x, y, z); }
        else if (w == "f") {
            std::array<int, 3> t;
            for (int k = 0; k < 3; ++k) {
                std::string tok;
                ls >> tok;
                int a = 0, b = 0;
                if (std::sscanf(tok.c_str(), "%d//%d", &a, &b) != 2 || a != b) { err = "bad face " + tok; return false; }
                t[k] = a - 1;
            }
            std::string extra;
            if (ls >> extra) { err = "non-triangle face"; return false; }
            m.f.push_back(t);
        }
    }
    for (const auto &t : m.f)
        for (int k : t)
            if (k < 0 || k >= int(m.v.size())) { err = "index out of range"; return false; }
    if (m.n.size() != m.v.size()) { err = "normal count differs"; return false; }
    return true;
}

// Every undirected edge is used by exactly two triangles, once each way.
bool closedAndOriented(const MeshData &m, size_t &badEdges)
{
    std::map<std::pair<int, int>, int> directed;
    for (const auto &t : m.f)
        for (int k = 0; k < 3; ++k) ++directed[{t[k], t[(k + 1) % 3]}];
    badEdges = 0;
    for (const auto &e : directed) {
        auto twin = directed.find({e.first.second, e.first.first});
        if (e.second != 1 || twin == directed.end() || twin->second != 1) ++badEdges;
    }
    return badEdges == 0;
}

// ---- image parsing ----------------------------------------------------------------

bool pngSize(const std::string &path, uint32_t &w, uint32_t &h, int &depth, int &colour)
{
    const std::string s = slurp(path);
    static const unsigned char sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    if (s.size() < 33 || std::memcmp(s.data(), sig, 8) != 0 || s.compare(12, 4, "IHDR") != 0) return false;
    auto be = [&](size_t o) {
        const unsigned char *p = reinterpret_cast<const unsigned char *>(s.data()) + o;
        return uint32_t(p[0]) << 24 | uint32_t(p[1]) << 16 | uint32_t(p[2]) << 8 | uint32_t(p[3]);
    };
    w = be(16);
    h = be(20);
    depth = static_cast<unsigned char>(s[24]);
    colour = static_cast<unsigned char>(s[25]);
    return true;
}

std::vector<Imf::Rgba> readExr(const std::string &path, int &w, int &h)
{
    Imf::RgbaInputFile f(path.c_str());
    const Imath::Box2i dw = f.dataWindow();
    w = dw.max.x - dw.min.x + 1;
    h = dw.max.y - dw.min.y + 1;
    std::vector<Imf::Rgba> px(size_t(w) * h);
    f.setFrameBuffer(px.data() - dw.min.x - dw.min.y * w, 1, size_t(w));
    f.readPixels(dw.min.y, dw.max.y);
    return px;
}

double maxChannelDiff(const Imf::Rgba &a, const Imf::Rgba &b)
{
    return std::max({std::fabs(float(a.r) - float(b.r)), std::fabs(float(a.g) - float(b.g)),
                     std::fabs(float(a.b) - float(b.b))});
}

bool havePython() { return std::system("python3 -c 'pass' >/dev/null 2>&1") == 0; }

} // namespace

// ======================================================================
// Convex hull
// ======================================================================

TEST(Hull, CubeGivesSixFaces)
{
    std::vector<Vec3> pts;
    for (int i = 0; i < 8; ++i) pts.emplace_back(i & 1 ? 1 : -1, i & 2 ? 1 : -1, i & 4 ? 1 : -1);
    pts.emplace_back(0, 0, 0);
    pts.emplace_back(1, 0, 0); // face centres: coplanar with faces
    pts.emplace_back(0, -1, 0.5);
    const auto hull = vsi::convexHull(pts, 0.0);
    ASSERT_EQ(hull.size(), 6u);
    for (const HalfSpace &hs : hull) {
        EXPECT_NEAR(hs.n.length(), 1.0, 1e-12);
        EXPECT_NEAR(hs.d, 1.0, 1e-12);
        EXPECT_NEAR(std::fabs(hs.n.x()) + std::fabs(hs.n.y()) + std::fabs(hs.n.z()), 1.0, 1e-9);
    }
    EXPECT_TRUE(vsi::insideAll(hull, Vec3(0.99, -0.99, 0.5)));
    EXPECT_FALSE(vsi::insideAll(hull, Vec3(1.01, 0, 0)));
    EXPECT_FALSE(vsi::insideAll(hull, Vec3(0, 0, -1.01)));
    const auto grown = vsi::convexHull(pts, 0.5);
    EXPECT_TRUE(vsi::insideAll(grown, Vec3(1.4, 1.4, -1.4)));
    EXPECT_FALSE(vsi::insideAll(grown, Vec3(1.6, 0, 0)));
}

TEST(Hull, RandomBallContainsAllAndIsTight)
{
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> u(-1, 1);
    std::vector<Vec3> pts;
    while (pts.size() < 2000) {
        const Vec3 p(u(rng), u(rng), u(rng));
        if (p.lengthSqr() <= 1) pts.push_back(p + Vec3(3, -2, 1));
    }
    const auto hull = vsi::convexHull(pts, 0.0);
    ASSERT_GE(hull.size(), 4u);
    for (const Vec3 &p : pts) ASSERT_TRUE(vsi::insideAll(hull, p, 1e-9));
    for (int i = 0; i < 200; ++i) {
        Vec3 d(u(rng), u(rng), u(rng));
        if (d.length() < 1e-3) continue;
        d.normalize();
        // Outside the ball is outside the hull ...
        EXPECT_FALSE(vsi::insideAll(hull, Vec3(3, -2, 1) + d * 1.001));
        // ... and just beyond the farthest point in any direction is outside too.
        double best = -1e300;
        for (const Vec3 &p : pts) best = std::max(best, d.dot(p));
        const Vec3 centre(3, -2, 1);
        const Vec3 q = centre + d * (best - d.dot(centre) + 1e-6);
        EXPECT_FALSE(vsi::insideAll(hull, q));
    }
    EXPECT_TRUE(vsi::insideAll(hull, Vec3(3, -2, 1)));
}

TEST(Hull, AllPointsOnSphereIsFastAndCorrect)
{
    // Worst case for an incremental hull: every point is a vertex.
    std::mt19937 rng(11);
    std::normal_distribution<double> g;
    std::vector<Vec3> pts;
    for (int i = 0; i < 3000; ++i) {
        Vec3 p(g(rng), g(rng), g(rng));
        p.normalize();
        pts.push_back(p * 2.0);
    }
    const auto hull = vsi::convexHull(pts, 0.0);
    EXPECT_GT(hull.size(), 3000u); // ~2n faces
    for (const Vec3 &p : pts) ASSERT_TRUE(vsi::insideAll(hull, p, 1e-9));
    EXPECT_FALSE(vsi::insideAll(hull, Vec3(0, 0, 2.001)));
    EXPECT_TRUE(vsi::insideAll(hull, Vec3(0, 0, 1.9)));
}

TEST(Hull, LatticeAndNearlyCoplanarSetsStayCorrect)
{
    // A lattice: many coplanar and collinear points on every face.
    std::vector<Vec3> lat;
    for (int i = 0; i < 6; ++i)
        for (int j = 0; j < 6; ++j)
            for (int k = 0; k < 6; ++k) lat.emplace_back(0.2 * i, 0.2 * j, 0.2 * k);
    const auto box = vsi::convexHull(lat, 0.0);
    EXPECT_EQ(box.size(), 6u);
    for (const Vec3 &p : lat) ASSERT_TRUE(vsi::insideAll(box, p, 1e-12));
    EXPECT_FALSE(vsi::insideAll(box, Vec3(0.5, 0.5, 1.0 + 1e-6)));
    EXPECT_FALSE(vsi::insideAll(box, Vec3(-1e-6, 0.5, 0.5)));
    // A slab 1e-7 thick: 3D, but barely.
    std::mt19937 rng(17);
    std::uniform_real_distribution<double> u(-1, 1);
    std::vector<Vec3> slab;
    for (int i = 0; i < 500; ++i) slab.emplace_back(u(rng), u(rng), 5e-8 * u(rng));
    const auto thin = vsi::convexHull(slab, 0.0);
    for (const Vec3 &p : slab) ASSERT_TRUE(vsi::insideAll(thin, p, 1e-12));
    EXPECT_FALSE(vsi::insideAll(thin, Vec3(0, 0, 1e-6)));
    EXPECT_FALSE(vsi::insideAll(thin, Vec3(1.0 + 1e-6, 0, 0)));
    for (int i = 0; i < 50; ++i) { // tight in-plane too
        Vec3 d(u(rng), u(rng), 0);
        d.normalize();
        double best = -1e300;
        for (const Vec3 &p : slab) best = std::max(best, d.dot(p));
        EXPECT_FALSE(vsi::insideAll(thin, d * (best + 1e-6)));
    }
}

TEST(Hull, CoplanarSetIsThickened)
{
    // Points on a tilted plane through (1, 2, 3) with normal w.
    Vec3 w(1, 2, 2);
    w.normalize();
    Vec3 a = w.cross(Vec3(1, 0, 0));
    a.normalize();
    const Vec3 b = w.cross(a);
    const Vec3 o(1, 2, 3);
    std::vector<Vec3> pts;
    std::mt19937 rng(3);
    std::uniform_real_distribution<double> u(-1, 1);
    for (int i = 0; i < 50; ++i) pts.push_back(o + a * u(rng) + b * u(rng));
    pts.push_back(o + a * 1.0 + b * 1.0);
    pts.push_back(o - a * 1.0 - b * 1.0);
    pts.push_back(o + a * 1.0 - b * 1.0);
    pts.push_back(o - a * 1.0 + b * 1.0);
    const auto thin = vsi::convexHull(pts, 0.0);
    for (const Vec3 &p : pts) ASSERT_TRUE(vsi::insideAll(thin, p, 1e-9));
    EXPECT_FALSE(vsi::insideAll(thin, o + w * 1e-3));
    const auto hull = vsi::convexHull(pts, 0.05);
    for (const Vec3 &p : pts) ASSERT_TRUE(vsi::insideAll(hull, p));
    EXPECT_TRUE(vsi::insideAll(hull, o + w * 0.04));
    EXPECT_TRUE(vsi::insideAll(hull, o - w * 0.04 + a * 0.9));
    EXPECT_FALSE(vsi::insideAll(hull, o + w * 0.06));
    EXPECT_FALSE(vsi::insideAll(hull, o + a * 1.1));
    EXPECT_FALSE(vsi::insideAll(hull, o + (a + b) * 0.5 * 2.2));
}

TEST(Hull, CollinearAndSinglePoint)
{
    std::vector<Vec3> line;
    for (int i = 0; i <= 10; ++i) line.push_back(Vec3(1, 1, 1) * (0.1 * i));
    const auto hull = vsi::convexHull(line, 0.1);
    for (const Vec3 &p : line) EXPECT_TRUE(vsi::insideAll(hull, p));
    Vec3 perp(1, -1, 0);
    perp.normalize();
    EXPECT_TRUE(vsi::insideAll(hull, Vec3(0.5, 0.5, 0.5) + perp * 0.09));
    EXPECT_FALSE(vsi::insideAll(hull, Vec3(0.5, 0.5, 0.5) + perp * 0.2));
    EXPECT_FALSE(vsi::insideAll(hull, Vec3(1.2, 1.2, 1.2)));
    const auto dot = vsi::convexHull({Vec3(2, 3, 4), Vec3(2, 3, 4)}, 0.5);
    EXPECT_TRUE(vsi::insideAll(dot, Vec3(2.4, 2.6, 4.4)));
    EXPECT_FALSE(vsi::insideAll(dot, Vec3(2.6, 3, 4)));
    EXPECT_TRUE(vsi::convexHull({}, 1.0).empty());
}

TEST(Hull, NearlyPlanarPatchAndPadding)
{
    // A gently curved window: z = 0.01 (x^2 + y^2), sagitta far below a voxel.
    std::vector<Vec3> pts;
    for (int i = -5; i <= 5; ++i)
        for (int j = -5; j <= 5; ++j) {
            const double x = 0.1 * i, y = 0.1 * j;
            pts.emplace_back(x, y, 0.01 * (x * x + y * y));
        }
    const auto raw = vsi::convexHull(pts, 0.0);
    for (const Vec3 &p : pts) ASSERT_TRUE(vsi::insideAll(raw, p, 1e-12));
    const vsi::PointSpread s = vsi::pointSpread(pts);
    EXPECT_NEAR(std::fabs(s.axis[2].z()), 1.0, 1e-6);
    EXPECT_LT(s.extent[2], 0.01);
    const auto padded = vsi::padThinDirections(pts, 0.3, 0.15);
    EXPECT_EQ(padded.size(), 3 * pts.size());
    const auto hull = vsi::convexHull(padded, 0.05);
    EXPECT_TRUE(vsi::insideAll(hull, Vec3(0.2, -0.3, 0.18)));
    EXPECT_TRUE(vsi::insideAll(hull, Vec3(0.2, -0.3, -0.18)));
    EXPECT_FALSE(vsi::insideAll(hull, Vec3(0.2, -0.3, 0.3)));
    EXPECT_FALSE(vsi::insideAll(hull, Vec3(0.6, 0, 0)));
    EXPECT_EQ(vsi::padThinDirections(padded, 0.3, 0.15).size(), padded.size()); // no longer thin
}

// ======================================================================
// .vdb
// ======================================================================

TEST(Vdb, RoundTripKeepsGridAndMetadata)
{
    ResultPtr r = sphereResult();
    const std::string path = out("round.vdb");
    ASSERT_EQ(vsi_result_write_vdb(r.get(), path.c_str()), VSI_OK) << vsi_last_error();
    EXPECT_EQ(countTemporaries(tempDir()), 0);

    // Raw OpenVDB view of the file.
    openvdb::io::File file(path);
    file.open(false);
    openvdb::GridPtrVecPtr grids = file.getGrids();
    file.close();
    ASSERT_EQ(grids->size(), 1u);
    auto g = openvdb::gridPtrCast<openvdb::FloatGrid>((*grids)[0]);
    ASSERT_TRUE(g);
    EXPECT_EQ(g->getName(), "surface");
    EXPECT_EQ(g->getGridClass(), openvdb::GRID_LEVEL_SET);
    EXPECT_TRUE(g->transform().isLinear());
    EXPECT_NEAR(g->voxelSize()[0], 0.05, 1e-12);
    EXPECT_EQ(g->activeVoxelCount(), r->grid->activeVoxelCount());
    const std::string comp = g->metaValue<std::string>("file_compression");
    if (openvdb::io::Archive::hasBloscCompression()) {
        EXPECT_NE(comp.find("blosc"), std::string::npos) << comp;
    }
    EXPECT_EQ(g->metaValue<std::string>("vsi_version"), VSI_VERSION_STRING);
    EXPECT_EQ(g->metaValue<std::string>("vsi_stop_reason"), "converged");
    EXPECT_EQ(g->metaValue<int32_t>("vsi_iterations"), 123);
    EXPECT_EQ(g->metaValue<int32_t>("vsi_param_resolution"), 50);
    EXPECT_DOUBLE_EQ(g->metaValue<double>("vsi_param_alpha"), 0.7);
    EXPECT_DOUBLE_EQ(g->metaValue<double>("vsi_e_total"), 12.5);
    for (int k = 0; k < VSI_PARAM_COUNT_; ++k)
        EXPECT_TRUE((*g)[std::string("vsi_param_") + vsi::paramSpec(vsi_param(k)).name])
            << vsi::paramSpec(vsi_param(k)).name;
    for (const char *key : {"vsi_converged", "vsi_init_used", "vsi_smoothing_used", "vsi_e_normal",
                            "vsi_e_point", "vsi_area", "vsi_volume", "vsi_max_point_residual_voxels",
                            "vsi_mean_angle_deg", "vsi_max_angle_deg", "vsi_rays_hit", "vsi_rays_total"})
        EXPECT_TRUE((*g)[key]) << key;

    // Through the C API.
    vsi_result *back = nullptr;
    ASSERT_EQ(vsi_result_read_vdb(path.c_str(), nullptr, &back), VSI_OK) << vsi_last_error();
    ResultPtr b(back);
    vsi_summary s;
    ASSERT_EQ(vsi_result_summary(back, &s), VSI_OK);
    EXPECT_EQ(s.stop_reason, VSI_STOP_CONVERGED);
    EXPECT_EQ(s.converged, 1);
    EXPECT_EQ(s.iterations, 123);
    EXPECT_EQ(s.init_iterations, 45);
    EXPECT_EQ(s.init_used, VSI_INIT_ZHAO);
    EXPECT_EQ(s.smoothing_used, VSI_SMOOTH_VOLUME);
    EXPECT_DOUBLE_EQ(s.e_total, 12.5);
    EXPECT_DOUBLE_EQ(s.mean_angle_deg, 3.5);
    EXPECT_EQ(s.rays_hit, 2);
    EXPECT_EQ(s.rays_total, 3);
    EXPECT_NEAR(s.voxel_size, 0.05, 1e-12);
    EXPECT_EQ(s.active_voxels, r->grid->activeVoxelCount());
    EXPECT_DOUBLE_EQ(s.domain_min[0], r->summary.domain_min[0]);
    EXPECT_DOUBLE_EQ(back->params[VSI_PARAM_ALPHA], 0.7);
    EXPECT_EQ(back->residuals.size(), 0u);
    // Same values where it matters.
    const double xyz[3] = {1.1, 0.2, -0.1};
    double phi = 1;
    ASSERT_EQ(vsi_result_sample(back, xyz, &phi), VSI_OK);
    EXPECT_NEAR(phi, 0.0, 0.01);
}

TEST(Vdb, FogGridIsADensityBesideTheUnchangedSurface)
{
    const Sphere sp;
    ResultPtr r = sphereResult(sp);
    const std::string plain = out("nofog.vdb"), fog = out("fog.vdb");
    ASSERT_EQ(vsi_result_write_vdb_ex(r.get(), plain.c_str(), 0), VSI_OK) << vsi_last_error();
    ASSERT_EQ(vsi_result_write_vdb_ex(r.get(), fog.c_str(), VSI_WRITE_FOG), VSI_OK)
        << vsi_last_error();
    auto read = [](const std::string &p) {
        openvdb::io::File f(p);
        f.open(false);
        openvdb::GridPtrVecPtr g = f.getGrids();
        f.close();
        return g;
    };
    openvdb::GridPtrVecPtr a = read(plain), b = read(fog);
    ASSERT_EQ(a->size(), 1u);
    ASSERT_EQ(b->size(), 2u);
    auto s0 = openvdb::gridPtrCast<openvdb::FloatGrid>((*a)[0]);
    auto s1 = openvdb::gridPtrCast<openvdb::FloatGrid>(openvdb::findGridByName(*b, "surface"));
    auto d = openvdb::gridPtrCast<openvdb::FloatGrid>(openvdb::findGridByName(*b, "density"));
    ASSERT_TRUE(s0 && s1 && d);
    // The level set is the same grid, voxel for voxel.
    EXPECT_EQ(s1->getName(), "surface");
    EXPECT_EQ(s1->getGridClass(), openvdb::GRID_LEVEL_SET);
    EXPECT_EQ(s1->activeVoxelCount(), s0->activeVoxelCount());
    auto acc0 = s0->getConstAccessor();
    for (auto it = s1->cbeginValueOn(); it; ++it) ASSERT_EQ(*it, acc0.getValue(it.getCoord()));
    // The fog: 0..1, 0 outside and on the zero set, 1 deep inside.
    EXPECT_EQ(d->getName(), "density");
    EXPECT_EQ(d->getGridClass(), openvdb::GRID_FOG_VOLUME);
    EXPECT_EQ(d->background(), 0.0f);
    EXPECT_EQ(d->transform(), s1->transform());
    for (auto it = d->cbeginValueOn(); it; ++it) ASSERT_TRUE(*it > 0.0f && *it <= 1.0f) << *it;
    const openvdb::tools::GridSampler<openvdb::FloatGrid, openvdb::tools::BoxSampler> fs(*d);
    EXPECT_EQ(fs.wsSample(openvdb::Vec3d(sp.c)), 1.0f);                         // centre
    EXPECT_EQ(fs.wsSample(openvdb::Vec3d(sp.c) + openvdb::Vec3d(sp.R + 0.3, 0, 0)), 0.0f); // outside
    EXPECT_NEAR(fs.wsSample(openvdb::Vec3d(sp.c) + openvdb::Vec3d(sp.R, 0, 0)), 0.0, 0.05);
    // Halfway into the band (2 of its 4 voxels): about half.
    EXPECT_NEAR(fs.wsSample(openvdb::Vec3d(sp.c) + openvdb::Vec3d(sp.R - 2 * sp.h, 0, 0)), 0.5,
                0.1);
}

TEST(Vdb, OpenSurfaceHasNoVolume)
{
    // The sphere in a domain smaller than itself: its zero set runs out of
    // the domain's faces, as an open surface's does, and encloses nothing.
    const Sphere sp;
    ResultPtr closed = sphereResult(sp), open = sphereResult(sp);
    for (int k = 0; k < 3; ++k) {
        open->summary.domain_min[k] = sp.c[k] - 0.8;
        open->summary.domain_max[k] = sp.c[k] + 0.8;
    }
    for (auto *r : {closed.get(), open.get()})
        r->summary.volume = vsi::enclosedVolume(
            *r->grid, vsi::domainIndexBox(r->summary.domain_min, r->summary.domain_max, sp.h));
    EXPECT_NEAR(closed->summary.volume, 4.0 / 3.0 * M_PI, 1e-2);
    EXPECT_TRUE(std::isnan(open->summary.volume));
    for (auto *r : {closed.get(), open.get()}) {
        const bool isOpen = r == open.get();
        const std::string vdb = out(isOpen ? "open.vdb" : "closed.vdb");
        const std::string json = out(isOpen ? "open.json" : "closed.json");
        ASSERT_EQ(vsi_result_write_vdb_ex(r, vdb.c_str(), 0), VSI_OK) << vsi_last_error();
        ASSERT_EQ(vsi_result_write_report_ex(r, json.c_str(), nullptr, 0), VSI_OK);
        openvdb::io::File f(vdb);
        f.open(false);
        openvdb::GridBase::Ptr g = f.readGrid("surface");
        f.close();
        EXPECT_EQ(bool((*g)["vsi_volume"]), !isOpen);
        EXPECT_EQ(slurp(json).find("\"volume\": null") != std::string::npos, isOpen);
        // Read back, the absent volume is measured again: still none when open.
        vsi_result *back = nullptr;
        ASSERT_EQ(vsi_result_read_vdb(vdb.c_str(), nullptr, &back), VSI_OK);
        ResultPtr b(back);
        vsi_summary s;
        ASSERT_EQ(vsi_result_summary(back, &s), VSI_OK);
        EXPECT_EQ(std::isnan(s.volume), isOpen);
    }
}

TEST(Vdb, VdbPrintListsIt)
{
    if (std::system("command -v vdb_print >/dev/null 2>&1") != 0) GTEST_SKIP() << "no vdb_print";
    ResultPtr r = sphereResult();
    const std::string path = out("print.vdb"), txt = out("print.txt");
    ASSERT_EQ(vsi_result_write_vdb(r.get(), path.c_str()), VSI_OK) << vsi_last_error();
    ASSERT_EQ(std::system(("vdb_print -l '" + path + "' > '" + txt + "' 2>&1").c_str()), 0);
    const std::string s = slurp(txt);
    EXPECT_NE(s.find("Name: surface"), std::string::npos) << s;
    EXPECT_NE(s.find("class: level set"), std::string::npos) << s;
    EXPECT_NE(s.find("voxel size: 0.05"), std::string::npos) << s;
    EXPECT_NE(s.find("vsi_param_alpha: 0.7"), std::string::npos) << s;
    EXPECT_NE(s.find("vsi_stop_reason: converged"), std::string::npos) << s;
}

TEST(Vdb, DescribeListsGridAndMetadata)
{
    ResultPtr r = sphereResult();
    const std::string path = out("describe.vdb");
    ASSERT_EQ(vsi_result_write_vdb(r.get(), path.c_str()), VSI_OK) << vsi_last_error();
    char *text = nullptr;
    ASSERT_EQ(vsi_vdb_describe(path.c_str(), &text), VSI_OK) << vsi_last_error();
    ASSERT_TRUE(text);
    const std::string s(text);
    vsi_free(text);
    EXPECT_NE(s.find("grid 0 'surface'"), std::string::npos) << s;
    EXPECT_NE(s.find("class level set"), std::string::npos) << s;
    EXPECT_NE(s.find("voxel size: 0.05 (uniform)"), std::string::npos) << s;
    EXPECT_NE(s.find("active voxels: " + std::to_string(r->grid->activeVoxelCount())), std::string::npos) << s;
    EXPECT_NE(s.find("index bounds: ["), std::string::npos) << s;
    EXPECT_NE(s.find("world bounds: ["), std::string::npos) << s;
    EXPECT_NE(s.find("memory: "), std::string::npos) << s;
    EXPECT_NE(s.find("vsi_iterations (int32) = 123"), std::string::npos) << s;
    vsi_free(nullptr);
    char *none = reinterpret_cast<char *>(1);
    EXPECT_EQ(vsi_vdb_describe(out("nope.vdb").c_str(), &none), VSI_ERR_IO);
    EXPECT_EQ(none, nullptr);
}

TEST(Vdb, ReadRefusesBadFiles)
{
    vsi_result *r = nullptr;
    // Missing.
    const std::string missing = out("missing.vdb");
    EXPECT_EQ(vsi_result_read_vdb(missing.c_str(), nullptr, &r), VSI_ERR_IO);
    EXPECT_NE(std::string(vsi_last_error()).find(missing), std::string::npos) << vsi_last_error();
    EXPECT_NE(std::string(vsi_last_error()).find("No such file"), std::string::npos) << vsi_last_error();
    EXPECT_EQ(r, nullptr);
    // Not a vdb.
    const std::string text = out("text.vdb");
    { std::ofstream(text) << "point 0 0 0\n"; }
    EXPECT_EQ(vsi_result_read_vdb(text.c_str(), nullptr, &r), VSI_ERR_IO);
    EXPECT_NE(std::string(vsi_last_error()).find("not a valid .vdb"), std::string::npos) << vsi_last_error();
    // Truncated.
    ResultPtr good = sphereResult();
    const std::string full = out("full.vdb"), cut = out("cut.vdb");
    ASSERT_EQ(vsi_result_write_vdb(good.get(), full.c_str()), VSI_OK);
    const std::string bytes = slurp(full);
    for (size_t keep : {size_t(20), bytes.size() / 3, bytes.size() - 100}) {
        { std::ofstream(cut, std::ios::binary) << bytes.substr(0, keep); }
        EXPECT_EQ(vsi_result_read_vdb(cut.c_str(), nullptr, &r), VSI_ERR_IO) << "kept " << keep;
        EXPECT_NE(std::string(vsi_last_error()).find(cut), std::string::npos) << vsi_last_error();
        EXPECT_EQ(r, nullptr);
    }
    // No float level set in it.
    const std::string fog = out("fog.vdb");
    {
        auto g = openvdb::FloatGrid::create(0.0f);
        g->setName("density");
        g->setGridClass(openvdb::GRID_FOG_VOLUME);
        g->tree().setValue(openvdb::Coord(1, 2, 3), 1.0f);
        openvdb::io::File(fog).write(openvdb::GridCPtrVec{g});
    }
    EXPECT_EQ(vsi_result_read_vdb(fog.c_str(), nullptr, &r), VSI_ERR_IO);
    EXPECT_NE(std::string(vsi_last_error()).find("no float level-set grid"), std::string::npos) << vsi_last_error();
    EXPECT_NE(std::string(vsi_last_error()).find("density"), std::string::npos) << vsi_last_error();
    EXPECT_EQ(vsi_result_read_vdb(nullptr, nullptr, &r), VSI_ERR_INVALID_ARGUMENT);
}

TEST(Vdb, ReadPicksSurfaceElseFirstLevelSetAndComputesResiduals)
{
    const std::string path = out("two.vdb");
    {
        auto a = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(0.5f, openvdb::Vec3f(0.f), 0.05f, 3.f);
        a->setName("other");
        auto b = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(1.0f, openvdb::Vec3f(0.f), 0.05f, 3.f);
        b->setName("surface");
        openvdb::io::File(path).write(openvdb::GridCPtrVec{a, b});
    }
    vsi_problem *p = vsi_problem_new();
    const double pt[3] = {1, 0, 0}, o[3] = {0, 0, 4}, d[3] = {0, 0, -1}, n[3] = {0, 0, 1};
    ASSERT_EQ(vsi_add_point(p, pt, nullptr), VSI_OK);
    ASSERT_EQ(vsi_add_normal(p, o, d, n, nullptr), VSI_OK);
    vsi_result *r = nullptr;
    ASSERT_EQ(vsi_result_read_vdb(path.c_str(), p, &r), VSI_OK) << vsi_last_error();
    ResultPtr rr(r);
    ASSERT_EQ(vsi_result_residual_count(r), 2u);
    vsi_residual res;
    ASSERT_EQ(vsi_result_residual(r, 0, &res), VSI_OK);
    EXPECT_NEAR(res.phi_voxels, 0.0, 0.2); // on the radius-1 sphere, not the 0.5 one
    ASSERT_EQ(vsi_result_residual(r, 1, &res), VSI_OK);
    EXPECT_TRUE(res.hit);
    EXPECT_NEAR(res.hit_position[2], 1.0, 0.02);
    vsi_summary s;
    vsi_result_summary(r, &s);
    EXPECT_EQ(s.rays_total, 1);
    EXPECT_EQ(s.rays_hit, 1);
    EXPECT_EQ(s.init_used, VSI_INIT_USER); // a foreign file: no vsi metadata
    EXPECT_EQ(s.converged, 0);
    EXPECT_NEAR(s.area, 4 * M_PI, 0.1);
    EXPECT_NEAR(s.volume, 4.0 / 3.0 * M_PI, 0.05);
    vsi_problem_free(p);

    // Without a "surface": the first level set.
    const std::string path2 = out("first.vdb");
    {
        auto fog = openvdb::FloatGrid::create(0.0f);
        fog->setName("density");
        auto a = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(0.5f, openvdb::Vec3f(0.f), 0.05f, 3.f);
        a->setName("ball");
        openvdb::io::File(path2).write(openvdb::GridCPtrVec{fog, a});
    }
    ASSERT_EQ(vsi_result_read_vdb(path2.c_str(), nullptr, &r), VSI_OK) << vsi_last_error();
    ResultPtr r2(r);
    const double c[3] = {0.5, 0, 0};
    double phi = 1;
    vsi_result_sample(r, c, &phi);
    EXPECT_NEAR(phi, 0.0, 0.01);
}

TEST(Vdb, SetInitVdb)
{
    ResultPtr r = sphereResult();
    const std::string path = out("init.vdb");
    ASSERT_EQ(vsi_result_write_vdb(r.get(), path.c_str()), VSI_OK);
    vsi_problem *p = vsi_problem_new();
    EXPECT_EQ(vsi_init_vdb_voxel_size(p), 0.0);
    ASSERT_EQ(vsi_set_init_vdb(p, path.c_str()), VSI_OK) << vsi_last_error();
    EXPECT_DOUBLE_EQ(vsi_init_vdb_voxel_size(p), 0.05);
    EXPECT_EQ(vsi_get_param(p, VSI_PARAM_INIT), double(VSI_INIT_USER));
    ASSERT_TRUE(p->initGrid);
    EXPECT_EQ(p->initGrid->activeVoxelCount(), r->grid->activeVoxelCount());

    // Errors: missing, not a level set, non-uniform voxels. The old grid stays.
    EXPECT_EQ(vsi_set_init_vdb(p, out("absent.vdb").c_str()), VSI_ERR_IO);
    EXPECT_NE(std::string(vsi_last_error()).find("absent.vdb"), std::string::npos);
    const std::string stretched = out("stretched.vdb");
    {
        auto g = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(1.0f, openvdb::Vec3f(0.f), 0.05f, 3.f);
        g->setTransform(openvdb::math::Transform::createLinearTransform(
            openvdb::math::Mat4d(0.05, 0., 0., 0., 0., 0.1, 0., 0., 0., 0., 0.05, 0., 0., 0., 0., 1.)));
        openvdb::io::File(stretched).write(openvdb::GridCPtrVec{g});
    }
    EXPECT_EQ(vsi_set_init_vdb(p, stretched.c_str()), VSI_ERR_IO);
    EXPECT_NE(std::string(vsi_last_error()).find("non-uniform"), std::string::npos) << vsi_last_error();
    EXPECT_NEAR(vsi_init_vdb_voxel_size(p), 0.05, 1e-12);
    EXPECT_EQ(vsi_set_init_vdb(nullptr, path.c_str()), VSI_ERR_INVALID_ARGUMENT);
    vsi_problem_free(p);
}

// ======================================================================
// Mesh
// ======================================================================

TEST(Mesh, PlyIsClosedOrientedAndOnTheSphere)
{
    Sphere sp;
    ResultPtr r = sphereResult(sp);
    const std::string path = out("sphere.ply");
    ASSERT_EQ(vsi_result_write_mesh(r.get(), path.c_str(), VSI_CLIP_NONE), VSI_OK) << vsi_last_error();
    MeshData m;
    std::string err;
    ASSERT_TRUE(readPly(path, m, err)) << err;
    ASSERT_GT(m.f.size(), 1000u);
    size_t bad = 0;
    EXPECT_TRUE(closedAndOriented(m, bad)) << bad << " bad edges";
    // Euler characteristic of a sphere: V - E + F = 2, E = 3F/2.
    EXPECT_EQ(long(m.v.size()) - long(3 * m.f.size() / 2) + long(m.f.size()), 2);
    for (size_t i = 0; i < m.v.size(); ++i) {
        Vec3 radial = m.v[i] - sp.c;
        EXPECT_NEAR(radial.length(), sp.R, 0.2 * sp.h);
        radial.normalize();
        EXPECT_GT(m.n[i].dot(radial), 0.995);
        EXPECT_NEAR(m.n[i].length(), 1.0, 1e-5);
    }
    for (const auto &t : m.f) {
        const Vec3 a = m.v[t[0]], b = m.v[t[1]], c = m.v[t[2]];
        EXPECT_GT((b - a).cross(c - a).dot((a + b + c) / 3.0 - sp.c), 0.0); // CCW from outside
    }
}

TEST(Mesh, ObjMatchesPly)
{
    ResultPtr r = sphereResult();
    const std::string ply = out("m.ply"), obj = out("m.OBJ");
    ASSERT_EQ(vsi_result_write_mesh(r.get(), ply.c_str(), VSI_CLIP_NONE), VSI_OK) << vsi_last_error();
    ASSERT_EQ(vsi_result_write_mesh(r.get(), obj.c_str(), VSI_CLIP_NONE), VSI_OK) << vsi_last_error();
    MeshData a, b;
    std::string err;
    ASSERT_TRUE(readPly(ply, a, err)) << err;
    ASSERT_TRUE(readObj(obj, b, err)) << err;
    ASSERT_EQ(a.v.size(), b.v.size());
    ASSERT_EQ(a.f.size(), b.f.size());
    for (size_t i = 0; i < a.v.size(); ++i) EXPECT_NEAR((a.v[i] - b.v[i]).length(), 0.0, 1e-6);
    EXPECT_EQ(a.f, b.f);
    size_t bad = 0;
    EXPECT_TRUE(closedAndOriented(b, bad)) << bad;
}

TEST(Mesh, HullClipKeepsOnlyTheInside)
{
    Sphere sp;
    // Points on the cap z - cz > R/2, and two rays: one hits it, one misses.
    std::vector<vsi::Constraint> cs;
    for (int i = 0; i < 6; ++i) {
        const double a = 2 * M_PI * i / 6, z = 0.5;
        const double rr = std::sqrt(1 - z * z);
        cs.push_back(pointC(sp.c + Vec3(rr * std::cos(a), rr * std::sin(a), z) * sp.R));
    }
    cs.push_back(rayC(sp.c + Vec3(0.1, 0.05, 5), Vec3(0, 0, -1), Vec3(0, 0, 1)));
    cs.push_back(rayC(sp.c + Vec3(-5, -5, -5), Vec3(-1, 0, 0), Vec3(1, 0, 0))); // a miss: not in the hull
    ResultPtr r = sphereResult(sp, cs);
    ASSERT_TRUE(r->residuals[6].hit);
    ASSERT_FALSE(r->residuals[7].hit);
    const std::string full = out("full.ply"), clipped = out("clipped.ply");
    ASSERT_EQ(vsi_result_write_mesh(r.get(), full.c_str(), VSI_CLIP_NONE), VSI_OK);
    ASSERT_EQ(vsi_result_write_mesh(r.get(), clipped.c_str(), VSI_CLIP_HULL), VSI_OK) << vsi_last_error();
    MeshData a, b;
    std::string err;
    ASSERT_TRUE(readPly(full, a, err)) << err;
    ASSERT_TRUE(readPly(clipped, b, err)) << err;
    ASSERT_GT(b.f.size(), 50u);
    EXPECT_LT(b.f.size(), a.f.size() / 4);
    // The region as documented: the hull of the points and the hit, grown by
    // a voxel (the set is 0.5 R thick: no padding applies).
    std::vector<Vec3> pos;
    for (size_t i = 0; i < 6; ++i) pos.push_back(cs[i].position);
    pos.emplace_back(r->residuals[6].hit_position[0], r->residuals[6].hit_position[1],
                     r->residuals[6].hit_position[2]);
    ASSERT_EQ(vsi::padThinDirections(pos, 6 * sp.h, 3 * sp.h).size(), pos.size());
    const auto hull = vsi::convexHull(pos, sp.h);
    std::vector<char> used(b.v.size(), 0);
    for (const auto &t : b.f) {
        const Vec3 c = (b.v[t[0]] + b.v[t[1]] + b.v[t[2]]) / 3.0;
        EXPECT_TRUE(vsi::insideAll(hull, c, 1e-5));
        EXPECT_GT(c.z() - sp.c.z(), 0.5 * sp.R - 2 * sp.h);
        for (int k : t) used[k] = 1;
    }
    size_t unused = 0;
    for (char u : used) unused += !u;
    EXPECT_EQ(unused, 0u); // vertices compacted
    // ... and every triangle of the full mesh inside it was kept.
    size_t inside = 0;
    for (const auto &t : a.f)
        inside += vsi::insideAll(hull, (a.v[t[0]] + a.v[t[1]] + a.v[t[2]]) / 3.0, 0.0);
    EXPECT_NEAR(double(b.f.size()), double(inside), 0.002 * inside + 2); // float rounding at the faces
}

TEST(Mesh, HullClipOnANearlyPlanarWindow)
{
    // A big sphere seen from above: two corner points and 30 ray hits on a
    // 1 x 1 window near its top, sagitta ~0.04 < one voxel.
    Sphere sp;
    sp.c = Vec3(0, 0, 0);
    sp.R = 3.0;
    sp.h = 0.05;
    std::vector<vsi::Constraint> cs;
    auto onTop = [&](double x, double y) { return Vec3(x, y, std::sqrt(sp.R * sp.R - x * x - y * y)); };
    cs.push_back(pointC(onTop(-0.5, -0.5)));
    cs.push_back(pointC(onTop(0.5, 0.5)));
    std::mt19937 rng(5);
    std::uniform_real_distribution<double> u(-0.5, 0.5);
    for (int i = 0; i < 28; ++i) {
        const Vec3 target = onTop(u(rng), u(rng));
        cs.push_back(rayC(Vec3(0, 0, 10), target - Vec3(0, 0, 10), target));
    }
    cs.push_back(rayC(Vec3(0, 0, 10), onTop(0.5, -0.5) - Vec3(0, 0, 10), Vec3(0, 0, 1)));
    cs.push_back(rayC(Vec3(0, 0, 10), onTop(-0.5, 0.5) - Vec3(0, 0, 10), Vec3(0, 0, 1)));
    ResultPtr r = sphereResult(sp, cs);
    const std::string path = out("window.obj");
    ASSERT_EQ(vsi_result_write_mesh(r.get(), path.c_str(), VSI_CLIP_HULL), VSI_OK) << vsi_last_error();
    MeshData m;
    std::string err;
    ASSERT_TRUE(readObj(path, m, err)) << err;
    double area = 0;
    for (const auto &t : m.f) {
        const Vec3 c = (m.v[t[0]] + m.v[t[1]] + m.v[t[2]]) / 3.0;
        EXPECT_LE(std::fabs(c.x()), 0.5 + 2 * sp.h);
        EXPECT_LE(std::fabs(c.y()), 0.5 + 2 * sp.h);
        EXPECT_GT(c.z(), sp.R - 0.2); // the top only, never the bottom of the sphere
        area += 0.5 * (m.v[t[1]] - m.v[t[0]]).cross(m.v[t[2]] - m.v[t[0]]).length();
    }
    // The window (hull of the corners) has area ~1, grown by a voxel.
    EXPECT_GT(area, 0.9);
    EXPECT_LT(area, 1.35);
}

TEST(Mesh, RefusesWhatItCannotDo)
{
    // Two distinct positions cannot define a hull.
    std::vector<vsi::Constraint> cs{pointC(Vec3(1.1, 0.2, -0.1)), pointC(Vec3(0.1, 1.2, -0.1)),
                                    pointC(Vec3(1.1, 0.2, -0.1))};
    ResultPtr r = sphereResult(Sphere(), cs);
    const std::string path = out("two.ply");
    EXPECT_EQ(vsi_result_write_mesh(r.get(), path.c_str(), VSI_CLIP_HULL), VSI_ERR_INVALID_ARGUMENT);
    EXPECT_NE(std::string(vsi_last_error()).find("only 2 distinct"), std::string::npos) << vsi_last_error();
    EXPECT_FALSE(exists(path));
    EXPECT_EQ(vsi_result_write_mesh(r.get(), path.c_str(), VSI_CLIP_NONE), VSI_OK);
    EXPECT_EQ(vsi_result_write_mesh(r.get(), out("x.stl").c_str(), VSI_CLIP_NONE), VSI_ERR_INVALID_ARGUMENT);
    EXPECT_FALSE(exists(out("x.stl")));
    EXPECT_EQ(vsi_result_write_mesh(r.get(), out("y.ply").c_str(), vsi_clip(7)), VSI_ERR_INVALID_ARGUMENT);
    EXPECT_EQ(vsi_result_write_mesh(nullptr, out("y.ply").c_str(), VSI_CLIP_NONE), VSI_ERR_INVALID_ARGUMENT);
    // An empty surface: nothing to mesh.
    ResultPtr e = sphereResult();
    e->grid = openvdb::FloatGrid::create(0.2f);
    e->grid->setTransform(openvdb::math::Transform::createLinearTransform(0.05));
    e->grid->setGridClass(openvdb::GRID_LEVEL_SET);
    EXPECT_EQ(vsi_result_write_mesh(e.get(), out("empty.ply").c_str(), VSI_CLIP_NONE), VSI_ERR_INVALID_ARGUMENT);
    EXPECT_FALSE(exists(out("empty.ply")));
}

// ======================================================================
// Render
// ======================================================================

TEST(Render, PngAndExrHaveTheSizeAndShowTheSurface)
{
    ResultPtr r = sphereResult();
    vsi_render_options o;
    vsi_render_options_default(&o);
    EXPECT_EQ(o.width, 640);
    EXPECT_EQ(o.height, 480);
    EXPECT_EQ(o.draw_constraints, 1);
    EXPECT_DOUBLE_EQ(o.fov_deg, 35.0);
    o.width = 161;
    o.height = 121;
    const std::string png = out("s.png"), exr = out("s.exr");
    ASSERT_EQ(vsi_result_render(r.get(), png.c_str(), &o), VSI_OK) << vsi_last_error();
    uint32_t w = 0, h = 0;
    int depth = 0, colour = 0;
    ASSERT_TRUE(pngSize(png, w, h, depth, colour));
    EXPECT_EQ(w, 161u);
    EXPECT_EQ(h, 121u);
    EXPECT_EQ(depth, 8);
    EXPECT_EQ(colour, 6); // RGBA

    o.draw_constraints = 0;
    ASSERT_EQ(vsi_result_render(r.get(), exr.c_str(), &o), VSI_OK) << vsi_last_error();
    int ew, eh;
    std::vector<Imf::Rgba> px = readExr(exr, ew, eh);
    ASSERT_EQ(ew, 161);
    ASSERT_EQ(eh, 121);
    const Imf::Rgba centre = px[60 * 161 + 80], edge = px[60 * 161 + 0], corner = px[0];
    EXPECT_GT(maxChannelDiff(centre, edge), 0.1); // the sphere, not the background
    EXPECT_GT(float(centre.r), 0.3f);             // lit by the headlight
    EXPECT_FLOAT_EQ(float(centre.a), 1.0f);
    EXPECT_GT(float(corner.b), float(px[120 * 161].b)); // background gradient

    // Looking away from the sphere: the centre is background.
    o.has_camera = 1;
    const double eye[3] = {0, 0, 5}, target[3] = {0, 0, 10}, up[3] = {0, 1, 0};
    std::memcpy(o.eye, eye, sizeof eye);
    std::memcpy(o.target, target, sizeof target);
    std::memcpy(o.up, up, sizeof up);
    ASSERT_EQ(vsi_result_render(r.get(), exr.c_str(), &o), VSI_OK) << vsi_last_error();
    px = readExr(exr, ew, eh);
    EXPECT_LT(maxChannelDiff(px[60 * 161 + 80], px[60 * 161 + 0]), 1e-3);
    // And a camera looking at it from -z, close: the centre is surface.
    const double eye2[3] = {0.1, 0.2, -4}, target2[3] = {0.1, 0.2, -0.1};
    std::memcpy(o.eye, eye2, sizeof eye2);
    std::memcpy(o.target, target2, sizeof target2);
    ASSERT_EQ(vsi_result_render(r.get(), exr.c_str(), &o), VSI_OK) << vsi_last_error();
    px = readExr(exr, ew, eh);
    EXPECT_GT(maxChannelDiff(px[60 * 161 + 80], px[60 * 161 + 0]), 0.1);
    // Bad cameras.
    std::memcpy(o.target, o.eye, sizeof o.eye);
    EXPECT_EQ(vsi_result_render(r.get(), exr.c_str(), &o), VSI_ERR_INVALID_ARGUMENT);
    o.width = 0;
    EXPECT_EQ(vsi_result_render(r.get(), exr.c_str(), &o), VSI_ERR_INVALID_ARGUMENT);
    EXPECT_EQ(vsi_result_render(r.get(), out("s.jpg").c_str(), nullptr), VSI_ERR_INVALID_ARGUMENT);
}

TEST(Render, MarkersAreDrawn)
{
    ResultPtr r = sphereResult();
    vsi_render_options o;
    vsi_render_options_default(&o);
    o.width = 200;
    o.height = 150;
    const std::string a = out("mk1.exr"), b = out("mk0.exr");
    ASSERT_EQ(vsi_result_render(r.get(), a.c_str(), &o), VSI_OK) << vsi_last_error();
    o.draw_constraints = 0;
    ASSERT_EQ(vsi_result_render(r.get(), b.c_str(), &o), VSI_OK) << vsi_last_error();
    int w, h;
    const auto pa = readExr(a, w, h), pb = readExr(b, w, h);
    auto count = [](const std::vector<Imf::Rgba> &p, int which) {
        int n = 0;
        for (const auto &q : p) {
            const float R = q.r, G = q.g, B = q.b;
            if (which == 0 && R > 0.4f && R > 3 * G && R > 3 * B) ++n;  // red discs
            if (which == 1 && G > 0.4f && G > 2.5f * R && G > 2.5f * B) ++n; // green
            if (which == 2 && R > 0.5f && G > 0.2f && G < 0.7f * R && B < 0.15f) ++n; // orange
        }
        return n;
    };
    EXPECT_GT(count(pa, 0), 20);
    EXPECT_GT(count(pa, 1), 10);
    EXPECT_GT(count(pa, 2), 5);
    EXPECT_EQ(count(pb, 0), 0);
    EXPECT_EQ(count(pb, 1), 0);
    EXPECT_EQ(count(pb, 2), 0);
}

TEST(Render, IndependentOfThreadCount)
{
    ResultPtr r = sphereResult();
    vsi_render_options o;
    vsi_render_options_default(&o);
    o.width = 240;
    o.height = 180;
    const std::string one = out("t1.png"), two = out("t2.png");
    {
        tbb::global_control c(tbb::global_control::max_allowed_parallelism, 1);
        ASSERT_EQ(vsi_result_render(r.get(), one.c_str(), &o), VSI_OK) << vsi_last_error();
    }
    {
        tbb::global_control c(tbb::global_control::max_allowed_parallelism, 2);
        ASSERT_EQ(vsi_result_render(r.get(), two.c_str(), &o), VSI_OK) << vsi_last_error();
    }
    const std::string a = slurp(one), b = slurp(two);
    ASSERT_GT(a.size(), 1000u);
    EXPECT_TRUE(a == b);
}

// ======================================================================
// Report
// ======================================================================

TEST(Report, IsValidJsonWithOneResidualPerConstraint)
{
    ResultPtr r = sphereResult();
    r->summary.max_angle_deg = NAN;
    r->summary.fault[0] = '\0';
    std::strcpy(r->summary.fault, "quote \" backslash \\ tab \t newline \n bell \x07 and \xff!");
    const std::string path = out("report.json");
    ASSERT_EQ(vsi_result_write_report(r.get(), path.c_str(), "  {\"argv\": [\"vsi\", \"-o\"], \"n\": 2}\n"),
              VSI_OK)
        << vsi_last_error();
    const std::string s = slurp(path);
    EXPECT_EQ(s.find("nan"), std::string::npos);
    EXPECT_EQ(s.find("inf"), std::string::npos);
    if (!havePython()) GTEST_SKIP() << "python3 not found: cannot parse the JSON";
    const std::string script = out("check.py");
    {
        std::ofstream py(script);
        py << "import json, sys\n"
              "d = json.load(open(sys.argv[1], encoding='utf-8'))\n"
              "assert d['vsi_version'] == '" VSI_VERSION_STRING "'\n"
              "assert d['openvdb_version'].startswith('10.')\n"
              "cs = d['inputs']['constraints']\n"
              "assert len(cs) == 6, len(cs)\n"
              "assert len(d['residuals']) == len(cs)\n"
              "assert [c['index'] for c in cs] == list(range(6))\n"
              "assert cs[0]['kind'] == 'point' and len(cs[0]['position']) == 3\n"
              "assert cs[3]['kind'] == 'normal' and 'origin' in cs[3] and 'direction' in cs[3]\n"
              "res = d['residuals']\n"
              "assert abs(res[0]['phi_voxels']) < 1e-6\n"
              "assert res[3]['hit'] is True and len(res[3]['hit_position']) == 3\n"
              "assert res[5]['hit'] is False and res[5]['hit_position'] is None\n"
              "assert d['parameters']['alpha'] == 0.7 and d['parameters']['resolution'] == 50\n"
              "assert len(d['parameters']) == " << VSI_PARAM_COUNT_ << "\n"
              "s = d['summary']\n"
              "assert s['stop_reason'] == 'converged' and s['converged'] is True\n"
              "assert s['iterations'] == 123 and s['init_used'] == 'zhao'\n"
              "assert s['smoothing_used'] == 'volume'\n"
              "assert s['max_angle_deg'] is None and s['mean_angle_deg'] == 3.5\n"
              "assert s['fault'].startswith('quote \" backslash \\\\ tab \\t newline \\n bell \\x07')\n"
              "assert '\\ufffd' in s['fault']\n"
              "g = d['grid']\n"
              "assert g['voxel_size'] == 0.05 and g['active_voxels'] > 0 and g['grid_bytes'] > 0\n"
              "assert len(g['domain_min']) == 3\n"
              "e = d['energies']\n"
              "assert len(e) == 3 and e[0]['max_speed'] is None and e[2]['iteration'] == 20\n"
              "assert d['run'] == {'argv': ['vsi', '-o'], 'n': 2}\n";
    }
    EXPECT_EQ(std::system(("python3 '" + script + "' '" + path + "'").c_str()), 0);
    EXPECT_EQ(std::system(("python3 -m json.tool '" + path + "' >/dev/null").c_str()), 0);
}

TEST(Report, RefusesBadExtraJson)
{
    ResultPtr r = sphereResult();
    const std::string path = out("bad.json");
    for (const char *bad : {"[1, 2]", "{", "{\"a\": }", "{\"a\": 1} {}", "{'a': 1}", "{\"a\": 01}",
                            "{\"a\": \"\x01\"}", "{\"a\": tru}", "not json", ""}) {
        EXPECT_EQ(vsi_result_write_report(r.get(), path.c_str(), bad), VSI_ERR_INVALID_ARGUMENT) << bad;
        EXPECT_FALSE(exists(path)) << bad;
    }
    EXPECT_EQ(vsi_result_write_report(r.get(), path.c_str(), "{\"a\": [1.5e-3, -0, true, null, {\"b\": \"\\u00e9\"}]}"),
              VSI_OK)
        << vsi_last_error();
    EXPECT_EQ(vsi_result_write_report(r.get(), out("norun.json").c_str(), nullptr), VSI_OK);
    EXPECT_EQ(slurp(out("norun.json")).find("\"run\""), std::string::npos);
}

// ======================================================================
// Failure paths shared by every writer
// ======================================================================

TEST(Writers, MissingDirectoryLeavesNothingAndNamesThePath)
{
    ResultPtr r = sphereResult();
    const std::string dir = out("no/such/dir");
    struct Case {
        const char *name;
        std::function<vsi_status(const char *)> write;
    };
    const Case cases[] = {
        {"x.vdb", [&](const char *p) { return vsi_result_write_vdb(r.get(), p); }},
        {"x.ply", [&](const char *p) { return vsi_result_write_mesh(r.get(), p, VSI_CLIP_NONE); }},
        {"x.obj", [&](const char *p) { return vsi_result_write_mesh(r.get(), p, VSI_CLIP_HULL); }},
        {"x.png", [&](const char *p) { return vsi_result_render(r.get(), p, nullptr); }},
        {"x.exr", [&](const char *p) { return vsi_result_render(r.get(), p, nullptr); }},
        {"x.json", [&](const char *p) { return vsi_result_write_report(r.get(), p, nullptr); }},
    };
    for (const Case &c : cases) {
        const std::string p = dir + "/" + c.name;
        EXPECT_EQ(c.write(p.c_str()), VSI_ERR_IO) << c.name;
        const std::string msg = vsi_last_error();
        EXPECT_NE(msg.find("cannot write '" + p + "'"), std::string::npos) << msg;
        EXPECT_NE(msg.find("No such file or directory"), std::string::npos) << msg;
        EXPECT_FALSE(exists(p));
    }
    // A target that is an existing directory: the rename fails after the
    // whole file was written; the temporary must be gone.
    const std::string sub = out("is_a_dir.ply");
    ASSERT_EQ(::mkdir(sub.c_str(), 0755), 0);
    const int before = countTemporaries(tempDir());
    EXPECT_EQ(vsi_result_write_mesh(r.get(), sub.c_str(), VSI_CLIP_NONE), VSI_ERR_IO);
    EXPECT_NE(std::string(vsi_last_error()).find(sub), std::string::npos) << vsi_last_error();
    EXPECT_EQ(countTemporaries(tempDir()), before);
    const std::string subj = out("is_a_dir.json");
    ASSERT_EQ(::mkdir(subj.c_str(), 0755), 0);
    EXPECT_EQ(vsi_result_write_report(r.get(), subj.c_str(), nullptr), VSI_ERR_IO);
    const std::string subv = out("is_a_dir.vdb");
    ASSERT_EQ(::mkdir(subv.c_str(), 0755), 0);
    EXPECT_EQ(vsi_result_write_vdb(r.get(), subv.c_str()), VSI_ERR_IO);
    EXPECT_EQ(countTemporaries(tempDir()), before);
    // Overwriting an existing file works and replaces it whole.
    const std::string rep = out("again.json");
    { std::ofstream(rep) << "old content that is longer than nothing"; }
    ASSERT_EQ(vsi_result_write_report(r.get(), rep.c_str(), nullptr), VSI_OK);
    EXPECT_EQ(slurp(rep).compare(0, 1, "{"), 0);
}
