// vsi_scene: synthetic scenes for the accuracy experiments (issue 4).
//
// An analytic shape, virtual cameras around it and a light (the sun, a
// flash at each camera, or both) give a constraint file for `vsi
// reconstruct`: points on the surface, the specular highlights each camera
// sees (the ray through every visible point where the normal bisects the
// directions to the camera and to the light, eq. 1), apparent-contour rays
// grazing the true silhouette (eq. 2); optional noise. The ground truth is
// written beside it (a one-line shape record), and on request as a level set
// and a mesh. Everything is a function of the command line and --seed.
// With --colmap, --images, --masks and --highlights the cameras are also
// photographs (photo.hpp): a COLMAP model, rendered images and masks, and the
// true highlight pixels, from which `vsi import colmap` gives the same records.
#include "observe.hpp"
#include "options.hpp"
#include "photo.hpp"
#include "rng.hpp"
#include "shapes.hpp"
#include "truth_surface.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

using namespace vsi_acc;

namespace {

constexpr double kPi = 3.14159265358979323846;

const char *kUsage =
    "Usage: vsi_scene --shape SPEC -o SCENE.txt [--truth TRUTH.txt] [options]\n"
    "\n"
    "Writes a constraint file of an analytic shape seen by virtual cameras, and its\n"
    "ground truth. SPEC: sphere:CX,CY,CZ,R | ellipsoid:CX,CY,CZ,A,B,C |\n"
    "cylpatch:CX,CY,CZ,R,HX,HY (the top of a cylinder with axis along y, cut to\n"
    "|x-CX|<=HX, |y-CY|<=HY: a car window) | torus:CX,CY,CZ,R,r (axis z).\n"
    "Camera layouts: ring:N:RADIUS:HEIGHT (a circle about the vertical through the\n"
    "shape's centre, HEIGHT above it), sphere:N:RADIUS (a Fibonacci sphere about\n"
    "the centre), wave:N:X0:X1:Y:AMP:PERIODS:Z (a path from x = X0 to X1 at height Z,\n"
    "y = Y + AMP sin(2 pi PERIODS s)). Noise: points get N(0, S^2) per coordinate;\n"
    "a direction is turned by a Gaussian of DEG degrees along each of two axes\n"
    "perpendicular to it (its mean angle is DEG * 1.2533).\n"
    "Photographs: every camera is also an image (view_NN.png, looking at the shape's\n"
    "centre, one PINHOLE or OPENCV camera whose focal length frames the shape in\n"
    "every view): --colmap writes their COLMAP model (with the points and their\n"
    "tracks), --highlights the pixels of the specular records, --images and --masks\n"
    "rendered pictures (glossy, lit by the scene's lights) and silhouettes.";

std::vector<Option> table() {
    return {
        {"--shape", nullptr, "SPEC", "the true surface (required)"},
        {"--output", "-o", "SCENE.txt", "the constraint file (required)"},
        {"--truth", nullptr, "TRUTH.txt", "the ground truth: one shape record"},
        {"--truth-vdb", nullptr, "FILE.vdb", "the true surface as a level set over the domain"},
        {"--truth-obj", nullptr, "FILE.obj", "the true surface as a mesh"},
        {"--resolution", nullptr, "N", "voxels across the domain's longest side for --truth-vdb (default 96)"},
        {"--points", nullptr, "N", "N random points, uniform by area (default 0)"},
        {"--point-box", nullptr, "X0,Y0,Z0,X1,Y1,Z1", "keep the random points inside this box"},
        {"--point", nullptr, "X,Y,Z", "a point, moved to the closest point of the surface (repeatable)", true},
        {"--cameras", nullptr, "LAYOUT", "cameras (see above; repeatable)", true},
        {"--camera", nullptr, "X,Y,Z", "one camera centre (repeatable)", true},
        {"--sun", nullptr, "LX,LY,LZ", "a directional light (towards the sun): specular records"},
        {"--flash", nullptr, nullptr, "a light at every camera: specular records with L = -D"},
        {"--contours", nullptr, "K", "K apparent-contour records per camera, evenly spaced (default 0)"},
        {"--max-incidence", nullptr, "DEG", "drop highlights seen more than DEG from the normal (default 80)"},
        {"--max-per-camera", nullptr, "N", "keep at most N highlights per camera and light, nearest first (default all)"},
        {"--point-noise", nullptr, "S", "Gaussian noise on the points, world units (default 0)"},
        {"--ray-noise", nullptr, "DEG", "noise on the ray directions, degrees (default 0)"},
        {"--light-noise", nullptr, "DEG", "noise on the sun's direction, per record, degrees (default 0)"},
        {"--seed", nullptr, "N", "random seed (default 1)"},
        {"--digits", nullptr, "N", "significant digits of the records' numbers, 6..17 (default 12; 17: exact)"},
        {"--domain", nullptr, "auto|none|X0,Y0,Z0,X1,Y1,Z1",
         "domain record: the shape's box grown by --margin (auto, the default), none, or a box"},
        {"--margin", nullptr, "F", "margin of the auto domain, fraction of the object size (default 0.25)"},
        {"--colmap", nullptr, "DIR", "a COLMAP sparse model of the cameras and points: cameras, images, points3D .txt"},
        {"--colmap-binary", nullptr, nullptr, "with --colmap: the .bin files instead of .txt"},
        {"--highlights", nullptr, "FILE", "with --colmap: the specular records' pixels (vsi import colmap --highlights)"},
        {"--images", nullptr, "DIR", "a rendered 8-bit grey PNG per camera"},
        {"--masks", nullptr, "DIR", "a silhouette mask PNG per camera (255 inside, the pixel's coverage on the edge)"},
        {"--image-size", nullptr, "WxH", "the photographs' size in pixels (default 160x120)"},
        {"--distortion", nullptr, "opencv[:K1,K2,P1,P2]",
         "an OPENCV camera with this distortion (default none: PINHOLE; opencv alone: -0.12,0.04,0.001,-0.0007)"},
        {"--samples", nullptr, "N", "rays per pixel along each axis for --images and --masks (default 4)"},
    };
}

V3 vec3(const std::string &s, const char *what) {
    const std::vector<double> v = parseList(s, 3, what);
    return V3(v[0], v[1], v[2]);
}

std::vector<V3> layout(const Shape &s, const std::string &spec) {
    std::vector<std::string> f;
    std::string tok;
    for (char c : spec + ":") {
        if (c == ':') f.push_back(tok), tok.clear();
        else tok += c;
    }
    auto num = [&](size_t i) {
        char *end = nullptr;
        const double x = std::strtod(f[i].c_str(), &end);
        if (f[i].empty() || *end) throw std::runtime_error("--cameras '" + spec + "': '" + f[i] + "' is not a number");
        return x;
    };
    const V3 c = s.centre();
    std::vector<V3> out;
    if (f[0] == "ring" && f.size() == 4) {
        const int n = int(num(1));
        for (int k = 0; k < n; ++k) {
            const double a = 2 * kPi * (k + 0.5) / n;
            out.push_back(c + V3(num(2) * std::cos(a), num(2) * std::sin(a), num(3)));
        }
    } else if (f[0] == "sphere" && f.size() == 3) {
        const int n = int(num(1));
        for (int k = 0; k < n; ++k) { // Fibonacci sphere
            const double z = 1 - 2 * (k + 0.5) / n, r = std::sqrt(1 - z * z), a = k * 2.399963229728653;
            out.push_back(c + num(2) * V3(r * std::cos(a), r * std::sin(a), z));
        }
    } else if (f[0] == "wave" && f.size() == 8) {
        const int n = int(num(1));
        for (int k = 0; k < n; ++k) {
            const double t = n > 1 ? double(k) / (n - 1) : 0.5;
            out.push_back(V3(num(2) + (num(3) - num(2)) * t, num(4) + num(5) * std::sin(2 * kPi * num(6) * t), num(7)));
        }
    } else {
        throw std::runtime_error("--cameras '" + spec +
                                 "': expected ring:N:RADIUS:HEIGHT, sphere:N:RADIUS or "
                                 "wave:N:X0:X1:Y:AMP:PERIODS:Z");
    }
    return out;
}

// Turns unit d by a Gaussian of sigma radians along two perpendicular axes.
V3 perturb(const V3 &d, double sigma, Rng &rng) {
    if (sigma <= 0) return d;
    V3 t1, t2;
    tangentFrame(d, t1, t2);
    const double a = sigma * rng.normal(), b = sigma * rng.normal();
    return (d + std::tan(std::hypot(a, b)) * (a * t1 + b * t2).unitSafe()).unitSafe();
}

// Numbers of comments: 12 significant digits; of records: --digits (12 by
// default, which rounds away last-bit differences between maths libraries;
// 17 writes the doubles exactly).
int gDigits = 12;
std::string v3s(const V3 &v, int digits = 12) {
    char b[128];
    std::snprintf(b, sizeof b, "%.*g %.*g %.*g", digits, v[0], digits, v[1], digits, v[2]);
    return b;
}
std::string v3r(const V3 &v) { return v3s(v, gDigits); }

double deg(double rad) { return rad * 180 / kPi; }

// The photographs' camera and views (photo.hpp), from the options; before
// anything is written, so that a bad option writes nothing.
struct Photos {
    PhotoCamera cam;
    std::vector<PhotoView> views;
    int samples = 4; // rays a pixel along each axis
};

Photos photoSetup(const Options &o, const Shape &S, const std::vector<V3> &cams) {
    if (o.has("--highlights") && !o.has("--colmap"))
        throw std::runtime_error("--highlights needs --colmap (the model its image names refer to)");
    if (o.has("--colmap-binary") && !o.has("--colmap")) throw std::runtime_error("--colmap-binary needs --colmap");
    if (!o.has("--colmap") && !o.has("--images") && !o.has("--masks"))
        throw std::runtime_error("--image-size, --distortion and --samples need --colmap, --images or --masks");
    if (cams.empty()) throw std::runtime_error("--colmap, --images and --masks need cameras");
    Photos p;
    PhotoCamera &cam = p.cam;
    const std::string size = o.get("--image-size", "160x120");
    const size_t x = size.find('x');
    char *e1 = nullptr, *e2 = nullptr;
    const long w = x == std::string::npos ? 0 : std::strtol(size.c_str(), &e1, 10);
    const long h = x == std::string::npos ? 0 : std::strtol(size.c_str() + x + 1, &e2, 10);
    if (x == std::string::npos || e1 != size.c_str() + x || *e2 || w < 8 || h < 8 || w > 8192 || h > 8192)
        throw std::runtime_error("--image-size '" + size + "': expected WxH, 8..8192 pixels each");
    cam.width = int(w), cam.height = int(h);
    cam.cx = 0.5 * cam.width, cam.cy = 0.5 * cam.height;
    p.samples = int(o.number("--samples", 4, 1, 64));
    if (o.has("--distortion")) {
        const std::string d = o.get("--distortion");
        cam.opencv = true;
        if (d == "opencv") {
            cam.k1 = -0.12, cam.k2 = 0.04, cam.p1 = 0.001, cam.p2 = -0.0007;
        } else if (d.rfind("opencv:", 0) == 0) {
            const std::vector<double> k = parseList(d.substr(7), 4, "--distortion");
            cam.k1 = k[0], cam.k2 = k[1], cam.p1 = k[2], cam.p2 = k[3];
        } else {
            throw std::runtime_error("--distortion '" + d + "': expected opencv or opencv:K1,K2,P1,P2");
        }
    }
    const int digits = cams.size() > 100 ? int(std::to_string(cams.size() - 1).size()) : 2;
    for (size_t k = 0; k < cams.size(); ++k) {
        char name[64];
        std::snprintf(name, sizeof name, "view_%0*zu.png", digits, k);
        p.views.push_back(lookAt(name, cams[k], S.centre()));
    }
    cam.f = fitFocal(S, p.views, cam, 0.85);
    if (cam.opencv && (o.has("--images") || o.has("--masks")))
        for (int j = 0; j <= cam.height; ++j)
            for (int i = 0; i <= cam.width; ++i) {
                double xn, yn;
                if (!cam.normalised(i, j, xn, yn))
                    throw std::runtime_error("--distortion: the camera's distortion cannot be inverted at pixel (" +
                                             std::to_string(i) + ", " + std::to_string(j) + ") (too strong)");
            }
    return p;
}

// Writes what was asked for of the photographs.
void photoWrite(const Options &o, const Photos &p, const Shape &S, const std::vector<Light> &lights,
                const std::vector<PhotoPoint> &points, const std::vector<PhotoHighlight> &highlights,
                const std::string &hlText) {
    std::string made;
    if (o.has("--colmap")) {
        const ColmapStats st = writeColmap(o.get("--colmap"), o.has("--colmap-binary"), S, p.cam, p.views, points);
        made += " model " + o.get("--colmap") + " (" + std::to_string(st.observations) + " observations";
        if (st.shortTracks) made += ", " + std::to_string(st.shortTracks) + " points seen by fewer than 3 images";
        made += ")";
    }
    if (o.has("--highlights")) {
        writeText(o.get("--highlights"), hlText);
        made += " highlights " + o.get("--highlights") + " (" + std::to_string(highlights.size()) + ")";
    }
    if (o.has("--images") || o.has("--masks")) {
        renderPhotos(o.get("--images"), o.get("--masks"), S, p.cam, p.views, lights, p.samples);
        if (o.has("--images")) made += " images " + o.get("--images");
        if (o.has("--masks")) made += " masks " + o.get("--masks");
    }
    std::fprintf(stderr, "vsi_scene: %zu photographs %dx%d (focal %.4g px%s):%s\n", p.views.size(), p.cam.width,
                 p.cam.height, p.cam.f, p.cam.opencv ? ", OPENCV" : "", made.c_str());
}

int run(int argc, char **argv) {
    Options o(kUsage, table());
    if (!o.parse(argc, argv)) return 0;
    if (!o.positional().empty()) throw std::runtime_error("unexpected argument '" + o.positional()[0] + "'");
    if (!o.has("--shape")) throw std::runtime_error("--shape is required");
    if (!o.has("--output")) throw std::runtime_error("-o SCENE.txt is required");
    const std::unique_ptr<Shape> shape = parseShape(o.get("--shape"));
    const Shape &S = *shape;
    const double size = S.size();
    const int nPoints = int(o.number("--points", 0, 0, 1e6));
    const int contours = int(o.number("--contours", 0, 0, 1e4));
    const double maxInc = o.number("--max-incidence", 80, 0, 90);
    const int maxPer = int(o.number("--max-per-camera", 0, 0, 1e6));
    const double pNoise = o.number("--point-noise", 0, 0, 1e6);
    const double rNoise = o.number("--ray-noise", 0, 0, 90) * kPi / 180;
    const double lNoise = o.number("--light-noise", 0, 0, 90) * kPi / 180;
    const double margin = o.number("--margin", 0.25, 0, 10);
    const uint64_t seed = uint64_t(o.number("--seed", 1, 0, 1e15));
    gDigits = int(o.number("--digits", 12, 6, 17));
    if (contours && !S.closed()) throw std::runtime_error("--contours needs a closed shape (a patch's outline is its cut, not a contour)");
    // Separate streams: the same seed gives the same points and cameras
    // whatever noise is asked for.
    Rng rng(seed), pointRng(seed ^ 0x9e3779b97f4a7c15ULL), dirRng(seed ^ 0xbf58476d1ce4e5b9ULL);

    // Domain.
    std::string domain = o.get("--domain", "auto");
    V3 dlo, dhi;
    S.bounds(dlo, dhi);
    bool hasDomain = true;
    if (domain == "auto") {
        dlo -= V3(margin * size);
        dhi += V3(margin * size);
    } else if (domain == "none") {
        hasDomain = false;
    } else {
        const std::vector<double> v = parseList(domain, 6, "--domain");
        dlo = V3(v[0], v[1], v[2]);
        dhi = V3(v[3], v[4], v[5]);
    }

    std::vector<std::string> lines;
    char buf[1024];
    // Points: given ones moved onto the surface, then random ones.
    std::vector<V3> points;
    for (const std::string &p : o.all("--point")) {
        const V3 y = S.closest(vec3(p, "--point"));
        if (!S.inPatch(y)) throw std::runtime_error("--point " + p + " falls off the patch");
        points.push_back(y);
    }
    if (nPoints > 0) {
        bool box = o.has("--point-box");
        V3 blo(0.0), bhi(0.0);
        if (box) {
            const std::vector<double> v = parseList(o.get("--point-box"), 6, "--point-box");
            blo = V3(v[0], v[1], v[2]);
            bhi = V3(v[3], v[4], v[5]);
        }
        double amax = 0; // largest area element, for rejection sampling
        for (int i = 0; i <= 64; ++i)
            for (int j = 0; j <= 64; ++j) {
                V3 xu, xv;
                S.param(i / 64.0, j / 64.0, &xu, &xv);
                amax = std::max(amax, xu.cross(xv).length());
            }
        amax *= 1.05;
        int got = 0;
        for (long tries = 0; got < nPoints; ++tries) {
            if (tries > 100000000L) throw std::runtime_error("--point-box holds (almost) none of the surface");
            const double u = rng.uniform(), v = rng.uniform(), acc = rng.uniform();
            V3 xu, xv;
            const V3 x = S.param(u, v, &xu, &xv);
            if (acc * amax > xu.cross(xv).length()) continue;
            if (box && !(x[0] >= blo[0] && x[1] >= blo[1] && x[2] >= blo[2] && x[0] <= bhi[0] &&
                         x[1] <= bhi[1] && x[2] <= bhi[2]))
                continue;
            points.push_back(x);
            ++got;
        }
    }
    std::vector<PhotoPoint> photoPoints;
    for (const V3 &y : points) {
        V3 q = y;
        if (pNoise > 0) q += pNoise * V3(pointRng.normal(), pointRng.normal(), pointRng.normal());
        photoPoints.push_back(PhotoPoint{y, q});
        if (pNoise > 0) std::snprintf(buf, sizeof buf, "point    %s   # true %s", v3r(q).c_str(), v3s(y).c_str());
        else std::snprintf(buf, sizeof buf, "point    %s", v3r(q).c_str());
        lines.push_back(buf);
    }

    // Cameras.
    std::vector<V3> cams;
    for (const std::string &l : o.all("--cameras"))
        for (const V3 &c : layout(S, l)) cams.push_back(c);
    for (const std::string &c : o.all("--camera")) cams.push_back(vec3(c, "--camera"));
    std::vector<Light> lights;
    if (o.has("--sun")) {
        Light l;
        l.dir = vec3(o.get("--sun"), "--sun").unitSafe();
        if (l.dir.length() < 0.5) throw std::runtime_error("--sun: zero direction");
        lights.push_back(l);
    }
    if (o.has("--flash")) {
        Light l;
        l.flash = true;
        lights.push_back(l);
    }
    if (!cams.empty() && lights.empty() && !contours)
        throw std::runtime_error("cameras but no --sun, --flash or --contours: they would record nothing");
    std::unique_ptr<Photos> photos;
    for (const char *opt : {"--colmap", "--colmap-binary", "--highlights", "--images", "--masks", "--image-size",
                            "--distortion", "--samples"})
        if (o.has(opt) && !photos) photos = std::make_unique<Photos>(photoSetup(o, S, cams));
    std::vector<PhotoHighlight> photoHighlights;
    int nSpec = 0, nCont = 0, camsSeeing = 0;
    double worstSpec = 0, worstCont = 0;
    for (size_t ci = 0; ci < cams.size(); ++ci) {
        const V3 &C = cams[ci];
        bool saw = false;
        for (const Light &L : lights) {
            std::vector<Highlight> hs = findHighlights(S, C, L, maxInc);
            std::sort(hs.begin(), hs.end(), [&](const Highlight &a, const Highlight &b) {
                return (a.x - C).length() < (b.x - C).length();
            });
            if (maxPer > 0 && int(hs.size()) > maxPer) hs.resize(size_t(maxPer));
            for (const Highlight &h : hs) {
                const V3 r = perturb((h.x - C).unitSafe(), rNoise, dirRng);
                const V3 l = L.flash ? -r : perturb(L.dir, lNoise, dirRng);
                std::snprintf(buf, sizeof buf,
                              "specular %s  %s  %s   # camera %zu %s: highlight %s, normal %s, incidence %.1f deg",
                              v3r(C).c_str(), v3r(r).c_str(), v3r(l).c_str(), ci, L.flash ? "flash" : "sun",
                              v3s(h.x).c_str(), v3s(h.normal).c_str(), h.incidenceDeg);
                lines.push_back(buf);
                photoHighlights.push_back(PhotoHighlight{ci, r, L.flash, l});
                worstSpec = std::max(worstSpec, h.residualRad);
                ++nSpec;
                saw = true;
            }
        }
        for (int k = 0; k < contours; ++k) {
            ContourPoint cp;
            if (!findContour(S, C, 2 * kPi * (k + 0.5) / contours, cp)) continue;
            const V3 r0 = (cp.x - C).unitSafe();
            const V3 n = (cp.normal - cp.normal.dot(r0) * r0).unitSafe();
            const V3 r = perturb(r0, rNoise, dirRng);
            const V3 t = r0.cross(n); // t x r0 = n: outward
            std::snprintf(buf, sizeof buf, "contour  %s  %s  %s   # camera %zu: grazes %s, normal %s",
                          v3r(C).c_str(), v3r(r).c_str(), v3r(t).c_str(), ci, v3s(cp.x).c_str(),
                          v3s(cp.normal).c_str());
            lines.push_back(buf);
            worstCont = std::max(worstCont, cp.residualRad);
            ++nCont;
            saw = true;
        }
        camsSeeing += saw;
    }

    // The highlights' pixels before anything is written: one outside its
    // image is an error.
    std::string hlText;
    if (photos && o.has("--highlights")) {
        hlText = "# the specular records' pixels, written by vsi_scene:";
        for (int i = 1; i < argc; ++i) hlText += std::string(" ") + argv[i];
        hlText += "\n# IMAGE_NAME U V [LIGHT]: COLMAP pixels (the top-left pixel's centre is 0.5 0.5);"
                  " no light: the camera's flash (vsi import colmap --light flash)\n";
        hlText += highlightLines(photos->cam, photos->views, photoHighlights);
    }

    const std::string out = o.get("--output");
    std::FILE *f = std::fopen(out.c_str(), "w");
    if (!f) throw std::runtime_error(out + ": cannot write");
    std::fprintf(f, "# written by vsi_scene:");
    for (int i = 1; i < argc; ++i) std::fprintf(f, " %s", argv[i]);
    std::fprintf(f, "\n# truth: %s\n", S.record().c_str());
    std::fprintf(f, "# %zu points, %d specular, %d contour records from %zu cameras (%d see something)\n",
                 points.size(), nSpec, nCont, cams.size(), camsSeeing);
    if (hasDomain) std::fprintf(f, "domain   %s   %s\n", v3r(dlo).c_str(), v3r(dhi).c_str());
    for (const std::string &l : lines) std::fprintf(f, "%s\n", l.c_str());
    if (std::fclose(f) != 0) throw std::runtime_error(out + ": write failed");

    if (o.has("--truth")) {
        const std::string p = o.get("--truth");
        std::FILE *t = std::fopen(p.c_str(), "w");
        if (!t) throw std::runtime_error(p + ": cannot write");
        std::fprintf(t, "# ground truth of %s (vsi_scene)\n%s\n", out.c_str(), S.record().c_str());
        if (std::fclose(t) != 0) throw std::runtime_error(p + ": write failed");
    }
    if (o.has("--truth-vdb")) {
        const V3 e = dhi - dlo;
        const double L = std::max(e[0], std::max(e[1], e[2]));
        const double h = L / o.number("--resolution", 96, 8, 4096);
        openvdb::initialize();
        writeVdb(truthLevelSet(S, h, 4, dlo, dhi), o.get("--truth-vdb"));
    }
    if (o.has("--truth-obj")) writeTruthObj(S, o.get("--truth-obj"), 256);
    if (photos) photoWrite(o, *photos, S, lights, photoPoints, photoHighlights, hlText);
    std::fprintf(stderr, "vsi_scene: %s: %zu points, %d specular (worst %.2g deg), %d contour (worst %.2g deg)\n",
                 out.c_str(), points.size(), nSpec, deg(worstSpec), nCont, deg(worstCont));
    return 0;
}

} // namespace

int main(int argc, char **argv) {
    try {
        return run(argc, argv);
    } catch (const std::exception &e) {
        std::fprintf(stderr, "vsi_scene: error: %s\n", e.what());
        return 2;
    }
}
