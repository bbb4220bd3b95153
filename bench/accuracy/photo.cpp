// Photographs of a scene: COLMAP model, highlight pixels, images, masks
// (photo.hpp).
#include "photo.hpp"

#include "io_internal.hpp" // vsi::writePng8, vsi::toSRGB

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <stdexcept>

namespace vsi_acc {
namespace {

// The shading of the rendered images (renderPhotos).
constexpr double kDiffuse = 0.6;    // Lambert albedo (shared by the lights)
constexpr double kSpecular = 1.0;   // peak of the specular lobe
constexpr double kShininess = 500;  // Blinn-Phong exponent: a lobe of about 3 degrees

V3 rotate(const PhotoView &v, const V3 &d) { return V3(v.axis[0].dot(d), v.axis[1].dot(d), v.axis[2].dot(d)); }

std::FILE *openOut(const std::string &path, const char *mode) {
    std::FILE *f = std::fopen(path.c_str(), mode);
    if (!f) throw std::runtime_error(path + ": cannot write");
    return f;
}
void closeOut(std::FILE *f, const std::string &path) {
    const bool bad = std::ferror(f) != 0;
    if (std::fclose(f) != 0 || bad) throw std::runtime_error(path + ": write failed");
}
void makeDir(const std::string &dir) {
    std::error_code ec;
    std::filesystem::create_directories(dir, ec);
    if (ec) throw std::runtime_error(dir + ": cannot create the directory (" + ec.message() + ")");
}

// Little-endian binary output, as COLMAP's .bin files.
struct Bin {
    std::FILE *f;
    void u(uint64_t v, int bytes) {
        unsigned char b[8];
        for (int i = 0; i < bytes; ++i) b[i] = static_cast<unsigned char>(v >> (8 * i));
        std::fwrite(b, 1, size_t(bytes), f);
    }
    void d(double x) {
        uint64_t bits;
        std::memcpy(&bits, &x, 8);
        u(bits, 8);
    }
};

// A view's 2D point: its pixel and its point's index.
struct Obs {
    double u, v;
    size_t point;
};

} // namespace

void PhotoCamera::pixel(double x, double y, double &u, double &v) const {
    double xd = x, yd = y;
    if (opencv) {
        const double r2 = x * x + y * y, radial = k1 * r2 + k2 * r2 * r2;
        xd = x + x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x);
        yd = y + y * radial + 2 * p2 * x * y + p1 * (r2 + 2 * y * y);
    }
    u = f * xd + cx;
    v = f * yd + cy;
}

bool PhotoCamera::normalised(double u, double v, double &x, double &y) const {
    const double xd = (u - cx) / f, yd = (v - cy) / f;
    x = xd, y = yd;
    if (!opencv) return true;
    for (int it = 0; it < 200; ++it) { // x = (xd - tangential) / (1 + radial)
        const double r2 = x * x + y * y, radial = 1 + k1 * r2 + k2 * r2 * r2;
        x = (xd - 2 * p1 * x * y - p2 * (r2 + 2 * x * x)) / radial;
        y = (yd - 2 * p2 * x * y - p1 * (r2 + 2 * y * y)) / radial;
        double pu, pv;
        pixel(x, y, pu, pv);
        if (std::hypot(pu - u, pv - v) < 1e-12 * std::max(1.0, f)) return true;
    }
    return false;
}

PhotoView lookAt(const std::string &name, const V3 &c, const V3 &target) {
    PhotoView v;
    v.name = name;
    v.centre = c;
    const V3 z = (target - c).unitSafe();
    const V3 up = std::fabs(z[2]) < 0.999 ? V3(0, 0, 1) : V3(0, 1, 0);
    const V3 x = z.cross(up).unitSafe(), y = z.cross(x); // x right, y down
    v.axis[0] = x, v.axis[1] = y, v.axis[2] = z;
    // The quaternion of R (rows x, y, z), Shepperd's method; qw >= 0.
    const double R[9] = {x[0], x[1], x[2], y[0], y[1], y[2], z[0], z[1], z[2]};
    double *q = v.q;
    const double tr = R[0] + R[4] + R[8];
    if (tr > 0) {
        const double s = 2 * std::sqrt(tr + 1);
        q[0] = 0.25 * s, q[1] = (R[7] - R[5]) / s, q[2] = (R[2] - R[6]) / s, q[3] = (R[3] - R[1]) / s;
    } else if (R[0] > R[4] && R[0] > R[8]) {
        const double s = 2 * std::sqrt(1 + R[0] - R[4] - R[8]);
        q[0] = (R[7] - R[5]) / s, q[1] = 0.25 * s, q[2] = (R[1] + R[3]) / s, q[3] = (R[2] + R[6]) / s;
    } else if (R[4] > R[8]) {
        const double s = 2 * std::sqrt(1 + R[4] - R[0] - R[8]);
        q[0] = (R[2] - R[6]) / s, q[1] = (R[1] + R[3]) / s, q[2] = 0.25 * s, q[3] = (R[5] + R[7]) / s;
    } else {
        const double s = 2 * std::sqrt(1 + R[8] - R[0] - R[4]);
        q[0] = (R[3] - R[1]) / s, q[1] = (R[2] + R[6]) / s, q[2] = (R[5] + R[7]) / s, q[3] = 0.25 * s;
    }
    const double n = (q[0] < 0 ? -1 : 1) * std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    for (int k = 0; k < 4; ++k) q[k] /= n;
    v.t = -rotate(v, c);
    return v;
}

bool projectDir(const PhotoCamera &cam, const PhotoView &view, const V3 &d, double &u, double &v) {
    const V3 p = rotate(view, d);
    if (!(p[2] > 0)) return false;
    cam.pixel(p[0] / p[2], p[1] / p[2], u, v);
    return true;
}

double fitFocal(const Shape &s, const std::vector<PhotoView> &views, const PhotoCamera &cam,
                double fill) {
    double f = 1e300;
    const int n = 64;
    for (size_t k = 0; k < views.size(); ++k)
        for (int i = 0; i <= n; ++i)
            for (int j = 0; j <= n; ++j) {
                const V3 p = rotate(views[k], s.param(double(i) / n, double(j) / n) - views[k].centre);
                if (!(p[2] > 1e-9 * s.size()))
                    throw std::runtime_error("camera " + std::to_string(k) +
                                             " has part of the shape beside or behind it: a "
                                             "photograph needs the shape in front of the camera");
                const double ax = std::fabs(p[0] / p[2]), ay = std::fabs(p[1] / p[2]);
                if (ax > 0) f = std::min(f, fill * 0.5 * cam.width / ax);
                if (ay > 0) f = std::min(f, fill * 0.5 * cam.height / ay);
            }
    return f;
}

ColmapStats writeColmap(const std::string &dir, bool binary, const Shape &s, const PhotoCamera &cam,
                        const std::vector<PhotoView> &views, const std::vector<PhotoPoint> &points) {
    makeDir(dir);
    ColmapStats st;
    // Tracks: every view that sees the point inside its frame.
    std::vector<std::vector<Obs>> obs(views.size());
    std::vector<std::vector<std::pair<size_t, size_t>>> track(points.size()); // (view, 2D index)
    std::vector<double> error(points.size(), -1.0);
    for (size_t i = 0; i < points.size(); ++i) {
        double sum = 0;
        for (size_t k = 0; k < views.size(); ++k) {
            const PhotoView &v = views[k];
            double u, w, uw, ww;
            if (!visible(s, v.centre, points[i].seen) || !projectDir(cam, v, points[i].seen - v.centre, u, w) ||
                !(u >= 0 && u <= cam.width && w >= 0 && w <= cam.height))
                continue;
            track[i].push_back({k, obs[k].size()});
            obs[k].push_back(Obs{u, w, i});
            if (projectDir(cam, v, points[i].written - v.centre, uw, ww)) sum += std::hypot(uw - u, ww - w);
        }
        if (!track[i].empty()) error[i] = sum / double(track[i].size());
        st.observations += track[i].size();
        st.shortTracks += track[i].size() < 3;
    }
    const int model = cam.opencv ? 4 : 1;
    std::vector<double> params = {cam.f, cam.f, cam.cx, cam.cy};
    if (cam.opencv) params.insert(params.end(), {cam.k1, cam.k2, cam.p1, cam.p2});
    const unsigned char grey = 200; // points3D's colour

    if (binary) {
        const std::string pc = dir + "/cameras.bin", pi = dir + "/images.bin", pp = dir + "/points3D.bin";
        Bin b{openOut(pc, "wb")};
        b.u(1, 8);
        b.u(1, 4), b.u(uint64_t(model), 4), b.u(uint64_t(cam.width), 8), b.u(uint64_t(cam.height), 8);
        for (double x : params) b.d(x);
        closeOut(b.f, pc);
        b.f = openOut(pi, "wb");
        b.u(views.size(), 8);
        for (size_t k = 0; k < views.size(); ++k) {
            const PhotoView &v = views[k];
            b.u(k + 1, 4);
            for (double x : v.q) b.d(x);
            for (int a = 0; a < 3; ++a) b.d(v.t[a]);
            b.u(1, 4);
            std::fwrite(v.name.c_str(), 1, v.name.size() + 1, b.f);
            b.u(obs[k].size(), 8);
            for (const Obs &o : obs[k]) b.d(o.u), b.d(o.v), b.u(o.point + 1, 8);
        }
        closeOut(b.f, pi);
        b.f = openOut(pp, "wb");
        b.u(points.size(), 8);
        for (size_t i = 0; i < points.size(); ++i) {
            b.u(i + 1, 8);
            for (int a = 0; a < 3; ++a) b.d(points[i].written[a]);
            b.u(grey, 1), b.u(grey, 1), b.u(grey, 1);
            b.d(error[i]);
            b.u(track[i].size(), 8);
            for (const auto &t : track[i]) b.u(t.first + 1, 4), b.u(t.second, 4);
        }
        closeOut(b.f, pp);
        return st;
    }

    // Text, with COLMAP's header comments and 17 significant digits.
    const std::string pc = dir + "/cameras.txt", pi = dir + "/images.txt", pp = dir + "/points3D.txt";
    std::FILE *f = openOut(pc, "w");
    std::fprintf(f, "# Camera list with one line of data per camera:\n"
                    "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n# Number of cameras: 1\n");
    std::fprintf(f, "1 %s %d %d", cam.opencv ? "OPENCV" : "PINHOLE", cam.width, cam.height);
    for (double x : params) std::fprintf(f, " %.17g", x);
    std::fprintf(f, "\n");
    closeOut(f, pc);
    f = openOut(pi, "w");
    std::fprintf(f, "# Image list with two lines of data per image:\n"
                    "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n"
                    "#   POINTS2D[] as (X, Y, POINT3D_ID)\n");
    std::fprintf(f, "# Number of images: %zu, mean observations per image: %.17g\n", views.size(),
                 views.empty() ? 0.0 : double(st.observations) / double(views.size()));
    for (size_t k = 0; k < views.size(); ++k) {
        const PhotoView &v = views[k];
        std::fprintf(f, "%zu %.17g %.17g %.17g %.17g %.17g %.17g %.17g 1 %s\n", k + 1, v.q[0], v.q[1], v.q[2],
                     v.q[3], v.t[0], v.t[1], v.t[2], v.name.c_str());
        for (size_t j = 0; j < obs[k].size(); ++j)
            std::fprintf(f, "%s%.17g %.17g %zu", j ? " " : "", obs[k][j].u, obs[k][j].v, obs[k][j].point + 1);
        std::fprintf(f, "\n");
    }
    closeOut(f, pi);
    f = openOut(pp, "w");
    std::fprintf(f, "# 3D point list with one line of data per point:\n"
                    "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n");
    std::fprintf(f, "# Number of points: %zu, mean track length: %.17g\n", points.size(),
                 points.empty() ? 0.0 : double(st.observations) / double(points.size()));
    for (size_t i = 0; i < points.size(); ++i) {
        const V3 &x = points[i].written;
        std::fprintf(f, "%zu %.17g %.17g %.17g %d %d %d %.17g", i + 1, x[0], x[1], x[2], grey, grey, grey,
                     error[i]);
        for (const auto &t : track[i]) std::fprintf(f, " %zu %zu", t.first + 1, t.second);
        std::fprintf(f, "\n");
    }
    closeOut(f, pp);
    return st;
}

std::string highlightLines(const PhotoCamera &cam, const std::vector<PhotoView> &views,
                           const std::vector<PhotoHighlight> &hs) {
    std::string text;
    char b[512];
    for (const PhotoHighlight &h : hs) {
        const PhotoView &v = views[h.view];
        double u, w;
        if (!projectDir(cam, v, h.dir, u, w) || !(u >= 0 && u <= cam.width && w >= 0 && w <= cam.height))
            throw std::runtime_error("a highlight of camera " + std::to_string(h.view) + " falls outside its " +
                                     std::to_string(cam.width) + "x" + std::to_string(cam.height) + " image");
        if (h.flash) std::snprintf(b, sizeof b, "%s %.17g %.17g\n", v.name.c_str(), u, w);
        else
            std::snprintf(b, sizeof b, "%s %.17g %.17g sun:%.17g,%.17g,%.17g\n", v.name.c_str(), u, w, h.light[0],
                          h.light[1], h.light[2]);
        text += b;
    }
    return text;
}

void writeText(const std::string &path, const std::string &text) {
    std::FILE *f = openOut(path, "w");
    std::fputs(text.c_str(), f);
    closeOut(f, path);
}

void renderPhotos(const std::string &imagesDir, const std::string &masksDir, const Shape &s,
                  const PhotoCamera &cam, const std::vector<PhotoView> &views,
                  const std::vector<Light> &lights, int samples) {
    std::vector<Light> ls = lights;
    if (ls.empty()) ls.push_back(Light{true, V3(0, 0, 1)});
    if (!imagesDir.empty()) makeDir(imagesDir);
    if (!masksDir.empty()) makeDir(masksDir);
    const double eps = 1e-9 * s.size();
    const size_t W = size_t(cam.width), H = size_t(cam.height);
    for (const PhotoView &view : views) {
        std::vector<unsigned char> img(W * H), mask(W * H);
        std::atomic<bool> failed{false};
        tbb::parallel_for(tbb::blocked_range<size_t>(0, H), [&](const tbb::blocked_range<size_t> &rows) {
            for (size_t j = rows.begin(); j < rows.end(); ++j)
                for (size_t i = 0; i < W; ++i) {
                    double light = 0;
                    int hits = 0;
                    for (int a = 0; a < samples; ++a)
                        for (int b = 0; b < samples; ++b) {
                            double x, y;
                            if (!cam.normalised(double(i) + (a + 0.5) / samples, double(j) + (b + 0.5) / samples,
                                                x, y)) {
                                failed = true;
                                continue;
                            }
                            const V3 d = (x * view.axis[0] + y * view.axis[1] + view.axis[2]).unitSafe();
                            double t;
                            if (!s.intersect(view.centre, d, 0.0, t)) continue;
                            ++hits;
                            const V3 p = view.centre + t * d, n = s.normal(p), e = -d;
                            for (const Light &L : ls) {
                                const V3 l = L.flash ? e : L.dir;
                                double tt;
                                if (!L.flash && s.intersect(p + eps * n, l, eps, tt)) continue; // shadow
                                const V3 h = (e + l).unitSafe();
                                light += kDiffuse / double(ls.size()) * std::max(0.0, n.dot(l)) +
                                         kSpecular * std::pow(std::max(0.0, n.dot(h)), kShininess);
                            }
                        }
                    const double k = 1.0 / (samples * samples);
                    img[j * W + i] = static_cast<unsigned char>(std::lround(255.0 * vsi::toSRGB(light * k)));
                    mask[j * W + i] = static_cast<unsigned char>(std::lround(255.0 * hits * k));
                }
        });
        if (failed) throw std::runtime_error(view.name + ": the distortion cannot be inverted across the image");
        for (int m = 0; m < 2; ++m) {
            const std::string &dir = m ? masksDir : imagesDir;
            if (dir.empty()) continue;
            const std::string path = dir + "/" + view.name;
            const std::string e = vsi::writePng8(path, cam.width, cam.height, 1, m ? mask.data() : img.data());
            if (!e.empty()) throw std::runtime_error(path + ": " + e);
        }
    }
}

} // namespace vsi_acc
