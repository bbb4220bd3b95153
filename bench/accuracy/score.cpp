// vsi_score: how close a reconstruction is to the analytic ground truth
// (issue 4).
//
// Inputs: the truth (vsi_scene --truth), the constraint file, and
// optionally a result (.vdb as vsi writes it, or a .ply / .obj mesh).
//
// The region of interest, as in the paper's figures, is the part of the
// true surface inside the convex hull of the constraint positions (the
// points and the rays' true hits). A convex surface bulges out of the hull
// of points lying on it, so "inside" is taken along the surface's inward
// direction: a true point x belongs to the region when the segment from x to
// the shape's core (centre; axis of a cylinder; core circle of a torus)
// meets the hull.
//
// Scores (world units, voxels of the result's grid, units of object size
// = the largest extent of the true surface's bounding box):
//   - accuracy: the distance to the true surface of the result's surface
//     (its triangles, by area; a .vdb is meshed at phi = 0), over the part
//     whose closest true point is in the region: RMS, 95th percentile, max,
//     mean signed distance (negative = inside the truth);
//   - completeness: the fraction of the region's area where the result's
//     surface passes within --cover voxels;
//   - per point: phi or distance at the point, and the angle between the
//     result's normal there and the true normal;
//   - per ray: the result's first crossing, the angle of its normal to the
//     record's N_i (the constraint residual) and to the true normal at the
//     ray's true hit, and the distance between the two hits;
//   - per record, against the truth alone: the point's distance to the true
//     surface, and the angle between the record's normal (recomputed by the
//     library from the record: eq. 1 for specular, eq. 2 for contour) and
//     the true normal at the ray's true hit (its first crossing; for a
//     contour, where it grazes).
#include "options.hpp"
#include "result_surface.hpp"
#include "shapes.hpp"

#include "hull.hpp"
#include "vsi.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

using namespace vsi_acc;

namespace {

constexpr double kPi = 3.14159265358979323846;
const double kNaN = std::numeric_limits<double>::quiet_NaN();

const char *kUsage =
    "Usage: vsi_score --truth TRUTH.txt --constraints SCENE.txt [RESULT.vdb|.ply|.obj] [options]\n"
    "\n"
    "Scores a reconstruction against the analytic ground truth inside the region\n"
    "of interest (the true surface within the convex hull of the constraint\n"
    "positions), and every constraint record against the truth. Prints 'key value'\n"
    "lines; --expect 'key<value' or 'key>value' makes the exit status 1 when a value\n"
    "is not as expected (a check for tests). Without a result only the records are\n"
    "scored.";

std::vector<Option> table() {
    return {
        {"--truth", nullptr, "TRUTH.txt", "the ground truth (vsi_scene --truth) (required)"},
        {"--constraints", nullptr, "SCENE.txt", "the constraint file the result was made from (required)"},
        {"--roi", nullptr, "SCENE.txt", "take the region of interest from this file's positions instead"},
        {"--voxel-size", nullptr, "H", "voxel size for 'voxels' (default: the .vdb's; needed for a mesh)"},
        {"--cover", nullptr, "V", "covered = the result passes within V voxels (default 1.5)"},
        {"--cover-size", nullptr, "F", "for coverage_size: within F times the object size (default 0.01)"},
        {"--spacing", nullptr, "V", "spacing of the samples of the true surface, voxels (default 0.5)"},
        {"--json", nullptr, "FILE", "also write every score and every constraint's line as JSON"},
        {"--list", nullptr, nullptr, "also print one line per constraint"},
        {"--expect", nullptr, "EXPR", "check a value: 'key<x' or 'key>x' (repeatable)", true},
        {"--oracle", nullptr, "FILE",
         "write the oracle's constraints for vsi_rbf: every point at its closest true point with the true "
         "normal, every ray at its true hit with its record's N_i"},
    };
}

double deg(double rad) { return rad * 180 / kPi; }
double angleDeg(const V3 &a, const V3 &b) {
    const double c = a.unitSafe().dot(b.unitSafe());
    return deg(std::acos(std::max(-1.0, std::min(1.0, c))));
}

// The segment [c, x] meets the intersection of the half-spaces.
bool segmentMeetsHull(const std::vector<vsi::HalfSpace> &hull, const V3 &c, const V3 &x, double tol) {
    double s0 = 0, s1 = 1;
    const V3 d = x - c;
    for (const vsi::HalfSpace &H : hull) {
        const double a = H.n.dot(d), b = H.d + tol - H.n.dot(c);
        if (std::fabs(a) < 1e-300) {
            if (b < 0) return false;
            continue;
        }
        if (a > 0) s1 = std::min(s1, b / a);
        else s0 = std::max(s0, b / a);
        if (s0 > s1) return false;
    }
    return true;
}

struct Record {
    vsi_constraint_info c{};
    size_t line = 0;
    // truth
    bool trueHit = false;
    V3 truePos{0.0}, trueNormal{0.0};
    double trueDist = kNaN;    // points: distance to the truth; contours: graze distance
    double recordAngle = kNaN; // rays: N_i against the true normal
    // result
    double resPhi = kNaN, resNormalAngle = kNaN;
    bool resHit = false;
    V3 resPos{0.0};
    double resAngle = kNaN, resTruthAngle = kNaN, resOffset = kNaN;
};

struct Problem {
    std::unique_ptr<vsi_problem, void (*)(vsi_problem *)> p{nullptr, vsi_problem_free};
    std::vector<Record> recs;
};

Problem readConstraints(const std::string &path) {
    Problem P;
    P.p.reset(vsi_problem_new());
    if (!P.p) throw std::runtime_error("out of memory");
    vsi_parse_info info{};
    char err[1024];
    if (vsi_parse_file_ex(path.c_str(), VSI_PARSE_ALLOW_NO_POINTS, P.p.get(), &info, err, sizeof err) != VSI_OK)
        throw std::runtime_error(err);
    for (size_t i = 0; i < vsi_constraint_count(P.p.get()); ++i) {
        Record r;
        vsi_get_constraint(P.p.get(), i, &r.c);
        r.line = i >= info.first_index && i - info.first_index < info.count ? info.lines[i - info.first_index] : 0;
        P.recs.push_back(r);
    }
    vsi_parse_info_free(&info);
    return P;
}

V3 v3(const double *a) { return V3(a[0], a[1], a[2]); }

// The true normal as the central-difference gradient of the exact signed
// distance: a different computation from the shapes' analytic normals,
// which the generator uses.
V3 trueNormal(const Shape &S, const V3 &x) {
    const double e = 1e-6 * S.size();
    const V3 g(S.sdf(x + V3(e, 0, 0)) - S.sdf(x - V3(e, 0, 0)), S.sdf(x + V3(0, e, 0)) - S.sdf(x - V3(0, e, 0)),
               S.sdf(x + V3(0, 0, e)) - S.sdf(x - V3(0, 0, e)));
    return g.unitSafe();
}

// Where a ray meets the truth: its first crossing, or for a contour that
// misses, its closest approach (the graze point), projected onto the surface.
void trueHit(const Shape &S, Record &r) {
    const V3 o = v3(r.c.position), d = v3(r.c.direction);
    double t;
    if (S.intersect(o, d, 0.0, t)) {
        r.trueHit = true;
        r.truePos = o + t * d;
        r.trueDist = 0;
    } else if (r.c.kind == VSI_CONTOUR) {
        // closest approach inside the bounding sphere: coarse scan, then
        // golden-section search on the distance
        V3 lo, hi;
        S.bounds(lo, hi);
        const V3 c = S.centre();
        const double rho = 0.5 * (hi - lo).length();
        const double tc = (c - o).dot(d);
        double a = std::max(0.0, tc - rho), b = tc + rho, best = a, fb = 1e300;
        const int n = 4000;
        for (int k = 0; k <= n; ++k) {
            const double s = a + (b - a) * k / n, f = S.sdf(o + s * d);
            if (f < fb) fb = f, best = s;
        }
        double l = best - (b - a) / n, u = best + (b - a) / n;
        const double g = 0.5 * (std::sqrt(5.0) - 1);
        for (int k = 0; k < 200; ++k) {
            const double m1 = u - g * (u - l), m2 = l + g * (u - l);
            if (S.sdf(o + m1 * d) < S.sdf(o + m2 * d)) u = m2;
            else l = m1;
        }
        const V3 p = o + 0.5 * (l + u) * d;
        r.trueDist = S.sdf(p);
        r.truePos = S.closest(p);
        r.trueHit = r.trueDist < 1e-6 * S.size() && S.inPatch(r.truePos);
    }
    if (r.trueHit) {
        r.trueNormal = trueNormal(S, r.truePos);
        r.recordAngle = angleDeg(v3(r.c.normal), r.trueNormal);
    }
}

struct Stats {
    double rms = kNaN, p95 = kNaN, max = kNaN, meanSigned = kNaN, area = 0;
    size_t n = 0;
};

Stats weighted(std::vector<std::pair<double, double>> &dw, double maxAll) {
    Stats s;
    s.n = dw.size();
    if (dw.empty()) return s;
    double sw = 0, s2 = 0;
    for (auto &p : dw) {
        sw += p.second;
        s2 += p.second * p.first * p.first;
    }
    s.area = sw;
    s.rms = std::sqrt(s2 / sw);
    std::sort(dw.begin(), dw.end());
    double acc = 0;
    for (auto &p : dw) {
        acc += p.second;
        if (acc >= 0.95 * sw) {
            s.p95 = p.first;
            break;
        }
    }
    s.max = maxAll;
    return s;
}

class Report {
public:
    void set(const std::string &k, double v) {
        if (!vals_.count(k)) order_.push_back(k);
        vals_[k] = v;
    }
    bool get(const std::string &k, double &v) const {
        auto it = vals_.find(k);
        if (it == vals_.end()) return false;
        v = it->second;
        return true;
    }
    const std::vector<std::string> &keys() const { return order_; }

private:
    std::map<std::string, double> vals_;
    std::vector<std::string> order_;
};

std::string num(double x) {
    if (!std::isfinite(x)) return "null";
    char b[40];
    std::snprintf(b, sizeof b, "%.9g", x);
    return b;
}
std::string vecJson(const V3 &v) { return "[" + num(v[0]) + ", " + num(v[1]) + ", " + num(v[2]) + "]"; }

const char *kindName(vsi_constraint_kind k) {
    const char *n = vsi_constraint_kind_name(k);
    return n ? n : "?";
}

int run(int argc, char **argv) {
    Options o(kUsage, table());
    if (!o.parse(argc, argv)) return 0;
    if (!o.has("--truth")) throw std::runtime_error("--truth is required");
    if (!o.has("--constraints")) throw std::runtime_error("--constraints is required");
    if (o.positional().size() > 1) throw std::runtime_error("more than one result given");
    const std::unique_ptr<Shape> shape = readTruth(o.get("--truth"));
    const Shape &S = *shape;
    const double size = S.size();
    const double cover = o.number("--cover", 1.5, 0, 100);
    const double coverSize = o.number("--cover-size", 0.01, 0, 1);
    const double spacing = o.number("--spacing", 0.5, 0.01, 100);
    Problem P = readConstraints(o.get("--constraints"));
    for (Record &r : P.recs) {
        if (r.c.kind == VSI_POINT) {
            r.truePos = S.closest(v3(r.c.position));
            r.trueDist = std::fabs(S.sdf(v3(r.c.position)));
            r.trueNormal = trueNormal(S, r.truePos);
        } else {
            trueHit(S, r);
        }
    }
    // Region of interest.
    std::vector<V3> pos;
    {
        Problem R = o.has("--roi") ? readConstraints(o.get("--roi")) : Problem();
        std::vector<Record> &src = o.has("--roi") ? R.recs : P.recs;
        for (Record &r : src) {
            if (r.c.kind == VSI_POINT) pos.push_back(v3(r.c.position));
            else {
                if (o.has("--roi")) trueHit(S, r);
                if (r.trueHit) pos.push_back(r.truePos);
            }
        }
    }
    const std::vector<vsi::HalfSpace> hull = vsi::convexHull(pos, 0.0);
    const double tol = 1e-9 * size;
    auto inRoi = [&](const V3 &x) { // x on the truth
        return S.inPatch(x) && (hull.empty() || segmentMeetsHull(hull, S.core(x), x, tol));
    };

    std::unique_ptr<ResultSurface> res;
    double h = o.number("--voxel-size", 0, 0, 1e12);
    if (!o.positional().empty()) {
        res.reset(new ResultSurface(o.positional()[0], h, std::max(3.0, cover + 1)));
        h = res->voxelSize();
    }
    if (!(h > 0)) h = size / 96; // records only: "voxels" of a 96-across grid
    Report rep;
    rep.set("voxel_size", h);
    rep.set("object_size", size);

    // The true surface's samples: area and the covered part of the region.
    double maxU = 0, maxV = 0;
    for (int i = 0; i <= 16; ++i)
        for (int j = 0; j <= 16; ++j) {
            V3 xu, xv;
            S.param(i / 16.0, j / 16.0, &xu, &xv);
            maxU = std::max(maxU, xu.length());
            maxV = std::max(maxV, xv.length());
        }
    const int nu = std::min(4000, std::max(8, int(std::ceil(maxU / (spacing * h)))));
    const int nv = std::min(8000, std::max(8, int(std::ceil(maxV / (spacing * h)))));
    double areaAll = 0, areaRoi = 0, areaCov = 0, areaCovSize = 0;
    for (int i = 0; i < nu; ++i)
        for (int j = 0; j < nv; ++j) {
            V3 xu, xv;
            const V3 x = S.param((i + 0.5) / nu, (j + 0.5) / nv, &xu, &xv);
            const double w = xu.cross(xv).length() / (double(nu) * nv);
            areaAll += w;
            if (!inRoi(x)) continue;
            areaRoi += w;
            if (!res) continue;
            const double d = res->distance(x);
            if (d <= cover * h) areaCov += w;
            if (d <= coverSize * size) areaCovSize += w;
        }
    rep.set("roi_area", areaRoi);
    rep.set("roi_fraction", areaAll > 0 ? areaRoi / areaAll : kNaN);
    rep.set("roi_positions", double(pos.size()));

    if (res) {
        // Accuracy: the result's triangles whose closest true point is in the region.
        std::vector<std::pair<double, double>> dw;
        std::vector<std::pair<double, double>> sw; // signed, for the mean
        double mx = 0, sSum = 0;
        const auto &pts = res->points();
        for (const openvdb::Vec3I &t : res->triangles()) {
            const V3 a(pts[t[0]][0], pts[t[0]][1], pts[t[0]][2]);
            const V3 b(pts[t[1]][0], pts[t[1]][1], pts[t[1]][2]);
            const V3 c(pts[t[2]][0], pts[t[2]][1], pts[t[2]][2]);
            const V3 m = (a + b + c) / 3.0;
            if (!inRoi(S.closest(m))) continue;
            const double A = 0.5 * (b - a).cross(c - a).length();
            const double sd = S.sdf(m);
            dw.emplace_back(std::fabs(sd), A);
            sSum += sd * A;
            mx = std::max(mx, std::fabs(sd));
            for (const V3 &v : {a, b, c}) mx = std::max(mx, std::fabs(S.sdf(v)));
        }
        Stats st = weighted(dw, mx);
        rep.set("samples", double(st.n));
        rep.set("rms_voxels", st.rms / h);
        rep.set("p95_voxels", st.p95 / h);
        rep.set("max_voxels", st.max / h);
        rep.set("mean_signed_voxels", st.area > 0 ? sSum / st.area / h : kNaN);
        rep.set("rms_size", st.rms / size);
        rep.set("p95_size", st.p95 / size);
        rep.set("max_size", st.max / size);
        rep.set("completeness", areaRoi > 0 ? areaCov / areaRoi : kNaN);
        rep.set("coverage_size", areaRoi > 0 ? areaCovSize / areaRoi : kNaN);
        // Constraints against the result.
        for (Record &r : P.recs) {
            if (r.c.kind == VSI_POINT) {
                const V3 y = v3(r.c.position);
                r.resPhi = res->isGrid() ? res->phi(y) / h : res->distance(y) / h;
                r.resNormalAngle = angleDeg(res->normalAt(y), r.trueNormal);
                continue;
            }
            V3 x, n;
            r.resHit = res->firstHit(v3(r.c.position), v3(r.c.direction), x, n);
            if (!r.resHit) continue;
            r.resPos = x;
            r.resAngle = angleDeg(n, v3(r.c.normal));
            if (r.trueHit) {
                r.resTruthAngle = angleDeg(n, r.trueNormal);
                r.resOffset = (x - r.truePos).length() / h;
            }
        }
    }

    // Summaries over the records.
    int nPts = 0, nRays = 0, nSpec = 0, nCont = 0, tHit = 0, rHit = 0;
    double pTrueMax = 0, recMax = 0, recSum = 0, specMax = 0, contMax = 0, grazeMax = 0;
    double pResMax = 0, pRes2 = 0, pnMax = 0, pnSum = 0, aMax = 0, aSum = 0, taMax = 0, taSum = 0;
    double offMax = 0, offSum = 0;
    int nRec = 0, nA = 0, nTA = 0;
    for (const Record &r : P.recs) {
        if (r.c.kind == VSI_POINT) {
            ++nPts;
            pTrueMax = std::max(pTrueMax, r.trueDist);
            if (res) {
                pResMax = std::max(pResMax, std::fabs(r.resPhi));
                pRes2 += r.resPhi * r.resPhi;
                pnMax = std::max(pnMax, r.resNormalAngle);
                pnSum += r.resNormalAngle;
            }
            continue;
        }
        ++nRays;
        nSpec += r.c.kind == VSI_SPECULAR;
        nCont += r.c.kind == VSI_CONTOUR;
        if (r.c.kind == VSI_CONTOUR && std::isfinite(r.trueDist)) grazeMax = std::max(grazeMax, std::fabs(r.trueDist));
        if (r.trueHit) {
            ++tHit;
            ++nRec;
            recMax = std::max(recMax, r.recordAngle);
            recSum += r.recordAngle;
            if (r.c.kind == VSI_SPECULAR) specMax = std::max(specMax, r.recordAngle);
            if (r.c.kind == VSI_CONTOUR) contMax = std::max(contMax, r.recordAngle);
        }
        if (r.resHit) {
            ++rHit;
            ++nA;
            aMax = std::max(aMax, r.resAngle);
            aSum += r.resAngle;
            if (std::isfinite(r.resTruthAngle)) {
                ++nTA;
                taMax = std::max(taMax, r.resTruthAngle);
                taSum += r.resTruthAngle;
                offMax = std::max(offMax, r.resOffset);
                offSum += r.resOffset;
            }
        }
    }
    rep.set("points", nPts);
    rep.set("rays", nRays);
    rep.set("specular", nSpec);
    rep.set("contour", nCont);
    rep.set("records_point_truth_max_voxels", pTrueMax / h);
    rep.set("records_rays_true_hit", tHit);
    rep.set("records_rays_true_missed", nRays - tHit);
    rep.set("records_angle_max_deg", nRec ? recMax : kNaN);
    rep.set("records_angle_mean_deg", nRec ? recSum / nRec : kNaN);
    rep.set("records_specular_angle_max_deg", nSpec ? specMax : kNaN);
    rep.set("records_contour_angle_max_deg", nCont ? contMax : kNaN);
    rep.set("records_contour_graze_max_voxels", nCont ? grazeMax / h : kNaN);
    if (res) {
        rep.set("points_max_voxels", nPts ? pResMax : kNaN);
        rep.set("points_rms_voxels", nPts ? std::sqrt(pRes2 / nPts) : kNaN);
        rep.set("points_normal_mean_deg", nPts ? pnSum / nPts : kNaN);
        rep.set("points_normal_max_deg", nPts ? pnMax : kNaN);
        rep.set("rays_hit", rHit);
        rep.set("rays_missed", nRays - rHit);
        rep.set("rays_angle_mean_deg", nA ? aSum / nA : kNaN);
        rep.set("rays_angle_max_deg", nA ? aMax : kNaN);
        rep.set("rays_truth_angle_mean_deg", nTA ? taSum / nTA : kNaN);
        rep.set("rays_truth_angle_max_deg", nTA ? taMax : kNaN);
        rep.set("rays_offset_mean_voxels", nTA ? offSum / nTA : kNaN);
        rep.set("rays_offset_max_voxels", nTA ? offMax : kNaN);
    }

    for (const std::string &k : rep.keys()) {
        double v = 0;
        rep.get(k, v);
        std::printf("%-34s %s\n", k.c_str(), num(v).c_str());
    }
    if (o.has("--list")) {
        for (size_t i = 0; i < P.recs.size(); ++i) {
            const Record &r = P.recs[i];
            if (r.c.kind == VSI_POINT)
                std::printf("# %3zu line %-4zu point    truth %.3g vox  result phi %s vox  normal %s deg\n", i, r.line,
                            r.trueDist / h, num(r.resPhi).c_str(), num(r.resNormalAngle).c_str());
            else
                std::printf("# %3zu line %-4zu %-8s true hit %s  record angle %s deg  result hit %s  angle %s deg "
                            "(to truth %s deg)  offset %s vox\n",
                            i, r.line, kindName(r.c.kind), r.trueHit ? "yes" : "no", num(r.recordAngle).c_str(),
                            res ? (r.resHit ? "yes" : "no") : "-", num(r.resAngle).c_str(),
                            num(r.resTruthAngle).c_str(), num(r.resOffset).c_str());
        }
    }
    if (o.has("--json")) {
        const std::string p = o.get("--json");
        std::FILE *f = std::fopen(p.c_str(), "w");
        if (!f) throw std::runtime_error(p + ": cannot write");
        std::fprintf(f, "{\n  \"truth\": \"%s\",\n  \"summary\": {", S.record().c_str());
        bool first = true;
        for (const std::string &k : rep.keys()) {
            double v = 0;
            rep.get(k, v);
            std::fprintf(f, "%s\n    \"%s\": %s", first ? "" : ",", k.c_str(), num(v).c_str());
            first = false;
        }
        std::fprintf(f, "\n  },\n  \"constraints\": [");
        for (size_t i = 0; i < P.recs.size(); ++i) {
            const Record &r = P.recs[i];
            std::fprintf(f, "%s\n    {\"index\": %zu, \"line\": %zu, \"kind\": \"%s\"", i ? "," : "", i, r.line,
                         kindName(r.c.kind));
            if (r.c.kind == VSI_POINT) {
                std::fprintf(f, ", \"position\": %s, \"truth_distance_voxels\": %s, \"result_phi_voxels\": %s, "
                                "\"result_normal_vs_truth_deg\": %s}",
                             vecJson(v3(r.c.position)).c_str(), num(r.trueDist / h).c_str(), num(r.resPhi).c_str(),
                             num(r.resNormalAngle).c_str());
            } else {
                std::fprintf(f, ", \"origin\": %s, \"direction\": %s, \"normal\": %s, \"true_hit\": %s, "
                                "\"record_vs_truth_deg\": %s, \"result_hit\": %s, \"result_angle_deg\": %s, "
                                "\"result_vs_truth_deg\": %s, \"hit_offset_voxels\": %s}",
                             vecJson(v3(r.c.position)).c_str(), vecJson(v3(r.c.direction)).c_str(),
                             vecJson(v3(r.c.normal)).c_str(), r.trueHit ? vecJson(r.truePos).c_str() : "null",
                             num(r.recordAngle).c_str(), r.resHit ? vecJson(r.resPos).c_str() : "null",
                             num(r.resAngle).c_str(), num(r.resTruthAngle).c_str(), num(r.resOffset).c_str());
            }
        }
        std::fprintf(f, "\n  ]\n}\n");
        if (std::fclose(f) != 0) throw std::runtime_error(p + ": write failed");
    }

    if (o.has("--oracle")) {
        const std::string p = o.get("--oracle");
        std::FILE *f = std::fopen(p.c_str(), "w");
        if (!f) throw std::runtime_error(p + ": cannot write");
        std::fprintf(f, "# the oracle's constraints of %s (vsi_score --oracle): kind, position, unit normal\n",
                     o.get("--constraints").c_str());
        for (const Record &r : P.recs) {
            if (r.c.kind != VSI_POINT && !r.trueHit) continue; // a ray that misses the truth
            const V3 n = r.c.kind == VSI_POINT ? r.trueNormal : v3(r.c.normal).unitSafe();
            std::fprintf(f, "%s %.17g %.17g %.17g %.17g %.17g %.17g\n", r.c.kind == VSI_POINT ? "point" : "ray",
                         r.truePos[0], r.truePos[1], r.truePos[2], n[0], n[1], n[2]);
        }
        if (std::fclose(f) != 0) throw std::runtime_error(p + ": write failed");
    }

    int failed = 0;
    for (const std::string &e : o.all("--expect")) {
        const size_t k = e.find_first_of("<>");
        if (k == std::string::npos || k == 0) throw std::runtime_error("--expect '" + e + "': expected key<x or key>x");
        const std::string key = e.substr(0, k);
        char *end = nullptr;
        const double x = std::strtod(e.c_str() + k + 1, &end);
        if (*end || end == e.c_str() + k + 1) throw std::runtime_error("--expect '" + e + "': bad number");
        double v = 0;
        if (!rep.get(key, v)) throw std::runtime_error("--expect '" + e + "': no value '" + key + "'");
        const bool ok = e[k] == '<' ? v < x : v > x;
        if (!ok) {
            std::fprintf(stderr, "vsi_score: expectation failed: %s = %s, expected %s\n", key.c_str(),
                         num(v).c_str(), e.c_str() + k);
            ++failed;
        }
    }
    return failed ? 1 : 0;
}

} // namespace

int main(int argc, char **argv) {
    try {
        return run(argc, argv);
    } catch (const std::exception &e) {
        std::fprintf(stderr, "vsi_score: error: %s\n", e.what());
        return 2;
    }
}
