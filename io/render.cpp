// vsi_result_render: a shaded picture of the zero set, EXR (half RGBA) or PNG.
//
// Rays meet the zero set where the residuals find it (nb::firstCrossing:
// sphere-traced through trilinear phi, bisected at the first sign change),
// with its normal, the gradient of trilinear phi. Shading
// is Lambert with a headlight and a key light from the upper left, a little
// Blinn specular from the key, on a vertical background gradient. Pixels on a
// silhouette (hit/miss differs from a neighbour, or a depth jump) get four
// more samples. Each pixel depends on nothing but its own rays, so the image
// does not depend on the thread count (rows run in a tbb::parallel_for).
//
// Markers (drawn after, over a depth buffer; hidden parts drawn dimmer):
//   point       red disc with a dark rim;
//   ray, hit    green dot at the hit, a short green line along N_i, and a
//               faint line along the ray;
//   ray, miss   orange cross at the ray's closest approach to the centre of
//               the surface's bounding box, and a faint line along the ray.
// Default camera: looks at the centre of the box holding the surface and the
// constraint positions from direction (1, 0.8, 1.3), y up, at the distance
// where that box's bounding sphere fills the narrower field of view.
#include "error.hpp"
#include "internal.hpp"
#include "io_internal.hpp"
#include "narrowband/narrowband.hpp"

#include <ImfRgbaFile.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>

namespace vsi {
namespace {

using V3 = openvdb::Vec3d;

struct RGB {
    double r, g, b;
};
RGB operator*(const RGB &a, double s) { return {a.r * s, a.g * s, a.b * s}; }
RGB operator+(const RGB &a, const RGB &b) { return {a.r + b.r, a.g + b.g, a.b + b.b}; }

struct Camera {
    V3 eye, fwd, right, up;
    double tanV, tanH;
    int width, height;
    // Unit world direction through continuous pixel position (px, py), pixel
    // (i, j) covering [i, i+1) x [j, j+1), row 0 at the top.
    V3 ray(double px, double py) const {
        const double sx = (2.0 * px / width - 1.0) * tanH;
        const double sy = (1.0 - 2.0 * py / height) * tanV;
        V3 d = fwd + right * sx + up * sy;
        d.normalize();
        return d;
    }
    // Camera-space depth along fwd, and pixel position; false behind the eye.
    bool project(const V3 &p, double near, double &px, double &py) const {
        const V3 q = p - eye;
        const double z = q.dot(fwd);
        if (!(z > near)) return false;
        px = (q.dot(right) / z / tanH + 1.0) * 0.5 * width;
        py = (1.0 - q.dot(up) / z / tanV) * 0.5 * height;
        return true;
    }
};

struct Scene {
    const openvdb::FloatGrid *grid;
    const openvdb::math::Transform *xf;
    double h;
    openvdb::BBoxd gridBox; // the active voxels grown by a voxel, index * h (trace)
    bool hasBox;
    Camera cam;
    V3 keyLight;
};

RGB background(const Scene &s, double py) {
    const double t = std::min(1.0, std::max(0.0, py / s.cam.height));
    const RGB top{0.30, 0.33, 0.38}, bottom{0.07, 0.075, 0.085};
    return top * (1 - t) + bottom * t;
}

// First zero crossing of phi along o + t d (d unit); t and the outward normal
// there. It is nb::firstCrossing, the residuals' own intersection, run in the
// grid's frame (index coordinates times h: the world for vsi's grids, a rigid
// motion of it for any other linear transform with cubic voxels), so that a
// picture shows the hits the residuals count.
bool trace(const Scene &s, const V3 &o, const V3 &d, double &tHit, V3 &normal) {
    if (!s.hasBox) return false;
    const bool world = s.xf->mapType() == openvdb::math::UniformScaleMap::mapType();
    const V3 og = world ? o : s.xf->worldToIndex(o) * s.h;
    const V3 dg = world ? d : (s.xf->worldToIndex(o + d) * s.h - og).unitSafe();
    const vsi::nb::RayHit hit = vsi::nb::firstCrossing(*s.grid, og, dg, s.gridBox);
    if (!hit.hit) return false;
    tHit = hit.t;
    V3 n = hit.normal;
    if (!world) {
        const V3 i = hit.position / s.h;
        n = s.xf->indexToWorld(i + n) - s.xf->indexToWorld(i);
    }
    const double len = n.length();
    normal = len > 0 ? n / len : -d;
    return true;
}

RGB shade(const Scene &s, const V3 &d, V3 n) {
    const V3 v = -d;
    RGB albedo{0.72, 0.74, 0.80};
    if (n.dot(v) < 0) { // the inside of an open surface
        n = -n;
        albedo = RGB{0.80, 0.58, 0.42};
    }
    const V3 &l = s.keyLight;
    V3 hv = l + v;
    hv.normalize();
    const double head = std::max(0.0, n.dot(v)), key = std::max(0.0, n.dot(l));
    const double spec = key > 0 ? 0.22 * std::pow(std::max(0.0, n.dot(hv)), 48.0) : 0.0;
    const double lit = 0.07 + 0.45 * head + 0.55 * key;
    const RGB c = albedo * lit;
    return RGB{c.r + spec, c.g + spec, c.b + spec};
}

struct Image {
    int w, h;
    std::vector<RGB> c;
    std::vector<double> depth; // Euclidean distance to the surface, +inf for background
    std::vector<char> hit;
};

// One sample: its colour, and whether/where it hit.
RGB sample(const Scene &s, double px, double py, bool &hit, double &depth) {
    const V3 d = s.cam.ray(px, py);
    V3 n;
    double t;
    hit = trace(s, s.cam.eye, d, t, n);
    depth = hit ? t : std::numeric_limits<double>::infinity();
    return hit ? shade(s, d, n) : background(s, py);
}

void renderSurface(const Scene &s, Image &img) {
    const int W = img.w, H = img.h;
    img.c.assign(size_t(W) * H, RGB{0, 0, 0});
    img.depth.assign(size_t(W) * H, std::numeric_limits<double>::infinity());
    img.hit.assign(size_t(W) * H, 0);
    // Pass 1: one ray through each pixel centre.
    tbb::parallel_for(tbb::blocked_range<int>(0, H), [&](const tbb::blocked_range<int> &rows) {
        for (int y = rows.begin(); y != rows.end(); ++y)
            for (int x = 0; x < W; ++x) {
                const size_t i = size_t(y) * W + x;
                bool hit;
                img.c[i] = sample(s, x + 0.5, y + 0.5, hit, img.depth[i]);
                img.hit[i] = hit;
            }
    });
    // Pass 2: four more samples on silhouettes and creases (reads pass 1 only).
    std::vector<RGB> out(img.c);
    const double jump = 3.0 * s.h;
    tbb::parallel_for(tbb::blocked_range<int>(0, H), [&](const tbb::blocked_range<int> &rows) {
        for (int y = rows.begin(); y != rows.end(); ++y)
            for (int x = 0; x < W; ++x) {
                const size_t i = size_t(y) * W + x;
                bool edge = false;
                const int nb[4][2] = {{1, 0}, {-1, 0}, {0, 1}, {0, -1}};
                for (const auto &o : nb) {
                    const int xx = x + o[0], yy = y + o[1];
                    if (xx < 0 || yy < 0 || xx >= W || yy >= H) continue;
                    const size_t j = size_t(yy) * W + xx;
                    if (img.hit[i] != img.hit[j] ||
                        (img.hit[i] && std::fabs(img.depth[i] - img.depth[j]) > jump))
                        edge = true;
                }
                if (!edge) continue;
                RGB acc4 = img.c[i];
                const double off[4][2] = {{0.25, 0.25}, {0.75, 0.25}, {0.25, 0.75}, {0.75, 0.75}};
                for (const auto &o : off) {
                    bool hit;
                    double depth;
                    acc4 = acc4 + sample(s, x + o[0], y + o[1], hit, depth);
                }
                out[i] = acc4 * 0.2;
            }
    });
    img.c.swap(out);
}

// ---- markers -------------------------------------------------------------------

struct Painter {
    Image &img;
    const Camera &cam;
    double near, tol;

    void blend(int x, int y, const RGB &c, double a) {
        if (x < 0 || y < 0 || x >= img.w || y >= img.h || !(a > 0)) return;
        RGB &p = img.c[size_t(y) * img.w + x];
        a = std::min(1.0, a);
        p = p * (1 - a) + c * a;
    }
    double zbuf(double px, double py) const {
        const int x = int(std::floor(px)), y = int(std::floor(py));
        if (x < 0 || y < 0 || x >= img.w || y >= img.h)
            return std::numeric_limits<double>::infinity();
        return img.depth[size_t(y) * img.w + x];
    }
    // A filled disc at world point p, visible or dimmed as a whole.
    void disc(const V3 &p, double radius, const RGB &c, const RGB &rim) {
        double px, py;
        if (!cam.project(p, near, px, py)) return;
        const double depth = (p - cam.eye).length();
        const double a = depth <= zbuf(px, py) + tol ? 1.0 : 0.35;
        const double R = radius + 1.5;
        for (int y = int(std::floor(py - R)); y <= int(std::ceil(py + R)); ++y)
            for (int x = int(std::floor(px - R)); x <= int(std::ceil(px + R)); ++x) {
                const double r = std::hypot(x + 0.5 - px, y + 0.5 - py);
                const double outer = std::min(1.0, std::max(0.0, radius + 1.2 - r));
                const double inner = std::min(1.0, std::max(0.0, radius - r + 0.5));
                blend(x, y, rim, a * outer * 0.8);
                blend(x, y, c, a * inner);
            }
    }
    // An anti-aliased segment p0-p1 (world), depth-tested per pixel.
    void segment(V3 p0, V3 p1, double width, const RGB &c, double alpha) {
        // Clip to the near plane.
        const double z0 = (p0 - cam.eye).dot(cam.fwd), z1 = (p1 - cam.eye).dot(cam.fwd);
        const double zn = 2 * near;
        if (z0 < zn && z1 < zn) return;
        if (z0 < zn) p0 = p0 + (p1 - p0) * ((zn - z0) / (z1 - z0));
        if (z1 < zn) p1 = p1 + (p0 - p1) * ((zn - z1) / (z0 - z1));
        double x0, y0, x1, y1;
        if (!cam.project(p0, near, x0, y0) || !cam.project(p1, near, x1, y1)) return;
        const double za = (p0 - cam.eye).dot(cam.fwd), zb = (p1 - cam.eye).dot(cam.fwd);
        const double R = 0.5 * width + 1.0;
        const int xa = std::max(0, int(std::floor(std::min(x0, x1) - R)));
        const int xb = std::min(img.w - 1, int(std::ceil(std::max(x0, x1) + R)));
        const int ya = std::max(0, int(std::floor(std::min(y0, y1) - R)));
        const int yb = std::min(img.h - 1, int(std::ceil(std::max(y0, y1) + R)));
        const double dx = x1 - x0, dy = y1 - y0, len2 = dx * dx + dy * dy;
        for (int y = ya; y <= yb; ++y)
            for (int x = xa; x <= xb; ++x) {
                const double qx = x + 0.5 - x0, qy = y + 0.5 - y0;
                const double s =
                    len2 > 0 ? std::min(1.0, std::max(0.0, (qx * dx + qy * dy) / len2)) : 0.0;
                const double dist = std::hypot(qx - s * dx, qy - s * dy);
                const double cov = std::min(1.0, std::max(0.0, 0.5 * width + 0.5 - dist));
                if (cov <= 0) continue;
                // Perspective-correct parameter along the world segment.
                const double t = (s / zb) / ((1 - s) / za + s / zb);
                const double depth = (p0 + (p1 - p0) * t - cam.eye).length();
                const double vis = depth <= img.depth[size_t(y) * img.w + x] + tol ? 1.0 : 0.3;
                blend(x, y, c, alpha * cov * vis);
            }
    }
};

// Where a missing ray's cross goes: its closest approach to `centre`.
V3 missMarker(const Constraint &c, const V3 &centre) {
    const double t = std::max(0.0, (centre - c.position).dot(c.direction));
    return c.position + c.direction * t;
}

void drawMarkers(const vsi_result_s &r, const Scene &s, const V3 &centre, double radius,
                 Image &img) {
    const double k = std::max(1.0, img.h / 480.0);
    Painter paint{img, s.cam, 1e-6 * (centre - s.cam.eye).length(), 2.0 * s.h + 1e-4 * radius};
    const RGB red{0.90, 0.04, 0.03}, green{0.10, 0.80, 0.15}, orange{1.0, 0.42, 0.0},
        dark{0.02, 0.02, 0.02}, paleGreen{0.55, 0.95, 0.60}, paleOrange{1.0, 0.75, 0.45};
    const double normalLength = 0.15 * radius;
    // Rays first, then the dots on top of them.
    for (size_t i = 0; i < r.constraints.size(); ++i) {
        const Constraint &c = r.constraints[i];
        if (c.kind == VSI_POINT || i >= r.residuals.size()) continue;
        const vsi_residual &res = r.residuals[i];
        if (res.hit) {
            const V3 hp(res.hit_position[0], res.hit_position[1], res.hit_position[2]);
            paint.segment(c.position, hp, 1.0 * k, paleGreen, 0.35);
            paint.segment(hp, hp + c.normal * normalLength, 2.5 * k, green, 1.0);
        } else {
            const V3 q = missMarker(c, centre);
            paint.segment(c.position, q, 1.0 * k, paleOrange, 0.35);
            double px, py;
            if (s.cam.project(q, paint.near, px, py)) {
                // The cross is drawn in the image plane at q's depth.
                const double arm = 6.0 * k;
                const double zq = (q - s.cam.eye).dot(s.cam.fwd);
                const double scale = arm * 2.0 * s.cam.tanV * zq / img.h;
                const V3 a = s.cam.right + s.cam.up, b = s.cam.right - s.cam.up;
                paint.segment(q - a * scale, q + a * scale, 2.5 * k, orange, 1.0);
                paint.segment(q - b * scale, q + b * scale, 2.5 * k, orange, 1.0);
            }
        }
    }
    for (size_t i = 0; i < r.constraints.size(); ++i) {
        const Constraint &c = r.constraints[i];
        if (c.kind == VSI_POINT) {
            paint.disc(c.position, 4.0 * k, red, dark);
        } else if (i < r.residuals.size() && r.residuals[i].hit) {
            const double *h = r.residuals[i].hit_position;
            paint.disc(V3(h[0], h[1], h[2]), 3.0 * k, green, dark);
        }
    }
}

// ---- files ---------------------------------------------------------------------

std::string writeExr(const std::string &tmp, const Image &img) {
    std::vector<Imf::Rgba> px(size_t(img.w) * img.h);
    for (size_t i = 0; i < px.size(); ++i)
        px[i] = Imf::Rgba(half(float(img.c[i].r)), half(float(img.c[i].g)), half(float(img.c[i].b)),
                          half(1.0f));
    Imf::RgbaOutputFile file(tmp.c_str(), img.w, img.h, Imf::WRITE_RGBA);
    file.setFrameBuffer(px.data(), 1, size_t(img.w));
    file.writePixels(img.h);
    return "";
}

std::string writePng(const std::string &tmp, const Image &img) {
    std::vector<unsigned char> data(size_t(img.w) * img.h * 4);
    for (size_t i = 0; i < size_t(img.w) * img.h; ++i) {
        data[4 * i + 0] = static_cast<unsigned char>(std::lround(255.0 * toSRGB(img.c[i].r)));
        data[4 * i + 1] = static_cast<unsigned char>(std::lround(255.0 * toSRGB(img.c[i].g)));
        data[4 * i + 2] = static_cast<unsigned char>(std::lround(255.0 * toSRGB(img.c[i].b)));
        data[4 * i + 3] = 255;
    }
    return writePng8(tmp, img.w, img.h, 4, data.data());
}

bool finite3(const double v[3]) {
    return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]);
}

} // namespace
} // namespace vsi

using namespace vsi;

extern "C" {

void vsi_render_options_default(vsi_render_options *o) {
    if (!o) return;
    std::memset(o, 0, sizeof(*o));
    o->width = 640;
    o->height = 480;
    o->draw_constraints = 1;
    o->has_camera = 0;
    o->up[1] = 1.0;
    o->fov_deg = 35.0;
}

vsi_status vsi_result_render(const vsi_result *r, const char *path,
                             const vsi_render_options *opts) {
    return guarded("vsi_result_render", [&]() -> vsi_status {
        if (!r) return setError(VSI_ERR_INVALID_ARGUMENT, "vsi_result_render: result is NULL");
        if (!path) return setError(VSI_ERR_INVALID_ARGUMENT, "vsi_result_render: path is NULL");
        if (!r->grid)
            return setError(VSI_ERR_INVALID_ARGUMENT, "vsi_result_render: the result has no grid");
        const std::string ext = fileExtension(path);
        if (ext != ".exr" && ext != ".png")
            return setError(VSI_ERR_INVALID_ARGUMENT,
                            "cannot write '" + std::string(path) +
                                "': the image format is chosen by extension, .exr or .png");
        vsi_render_options o;
        vsi_render_options_default(&o);
        if (opts) o = *opts;
        if (o.width < 1 || o.height < 1 || o.width > 16384 || o.height > 16384 ||
            double(o.width) * o.height > 8192.0 * 8192.0)
            return setError(VSI_ERR_INVALID_ARGUMENT,
                            "vsi_result_render: image size " + std::to_string(o.width) + " x " +
                                std::to_string(o.height) +
                                " is outside 1..16384 per side or above 8192 x 8192 pixels");
        if (!(o.fov_deg >= 1.0 && o.fov_deg <= 170.0))
            return setError(VSI_ERR_INVALID_ARGUMENT,
                            "vsi_result_render: fov_deg must be within [1, 170] degrees");

        const openvdb::FloatGrid &grid = *r->grid;
        if (!grid.hasUniformVoxels())
            return setError(VSI_ERR_INVALID_ARGUMENT,
                            "vsi_result_render: the grid's voxels are not cubic");
        Scene s;
        s.grid = &grid;
        s.xf = &grid.transform();
        s.h = grid.voxelSize()[0];

        // Ray-marching box, and the box to frame (surface + constraints).
        const openvdb::CoordBBox ib = grid.evalActiveVoxelBoundingBox();
        s.hasBox = !ib.empty();
        V3 fmin(std::numeric_limits<double>::infinity()),
            fmax(-std::numeric_limits<double>::infinity());
        auto grow = [&](const V3 &p) {
            for (int k = 0; k < 3; ++k) {
                fmin[k] = std::min(fmin[k], p[k]);
                fmax[k] = std::max(fmax[k], p[k]);
            }
        };
        if (s.hasBox) {
            s.gridBox = openvdb::BBoxd((ib.min().asVec3d() - V3(1.0)) * s.h,
                                       (ib.max().asVec3d() + V3(1.0)) * s.h);
            openvdb::CoordBBox sb;
            for (auto it = grid.cbeginValueOn(); it; ++it)
                if (std::fabs(*it) < s.h) sb.expand(it.getCoord());
            if (!sb.empty()) {
                grow(s.xf->indexToWorld(sb.min().asVec3d()));
                grow(s.xf->indexToWorld(sb.max().asVec3d()));
            }
        }
        // Points and hits; the surface's centre is that of the surface alone
        // (or of the points and hits without a surface).
        const bool hasSurface = fmin.x() <= fmax.x();
        V3 surfMin = fmin, surfMax = fmax;
        for (size_t i = 0; i < r->constraints.size(); ++i) {
            if (r->constraints[i].kind == VSI_POINT)
                grow(r->constraints[i].position);
            else if (i < r->residuals.size() && r->residuals[i].hit &&
                     finite3(r->residuals[i].hit_position))
                grow(V3(r->residuals[i].hit_position[0], r->residuals[i].hit_position[1],
                        r->residuals[i].hit_position[2]));
        }
        if (!(fmin.x() <= fmax.x())) { // nothing to frame
            fmin = V3(-1.0);
            fmax = V3(1.0);
        }
        if (!hasSurface) {
            surfMin = fmin;
            surfMax = fmax;
        }
        const V3 surfCentre = (surfMin + surfMax) * 0.5;
        // The misses' markers are framed too, so that one sees where they went.
        if (o.draw_constraints)
            for (size_t i = 0; i < r->constraints.size() && i < r->residuals.size(); ++i)
                if (r->constraints[i].kind != VSI_POINT && !r->residuals[i].hit)
                    grow(missMarker(r->constraints[i], surfCentre));
        const V3 centre = (fmin + fmax) * 0.5;
        const double radius = std::max({0.5 * (fmax - fmin).length(), 2.0 * s.h, 1e-12});

        Camera &cam = s.cam;
        cam.width = o.width;
        cam.height = o.height;
        cam.tanV = std::tan(0.5 * o.fov_deg * M_PI / 180.0);
        cam.tanH = cam.tanV * double(o.width) / o.height;
        V3 eye, target, up;
        if (o.has_camera) {
            if (!finite3(o.eye) || !finite3(o.target) || !finite3(o.up))
                return setError(VSI_ERR_INVALID_ARGUMENT,
                                "vsi_result_render: the camera has a non-finite value");
            eye = V3(o.eye[0], o.eye[1], o.eye[2]);
            target = V3(o.target[0], o.target[1], o.target[2]);
            up = V3(o.up[0], o.up[1], o.up[2]);
        } else {
            V3 dir(1.0, 0.8, 1.3);
            dir.normalize();
            const double half = std::atan(std::min(cam.tanV, cam.tanH));
            const double dist = 1.05 * radius / std::sin(half);
            eye = centre + dir * dist;
            target = centre;
            up = V3(0, 1, 0);
        }
        cam.eye = eye;
        cam.fwd = target - eye;
        if (!(cam.fwd.length() > 0))
            return setError(VSI_ERR_INVALID_ARGUMENT,
                            "vsi_result_render: the camera's eye and target coincide");
        cam.fwd.normalize();
        cam.right = cam.fwd.cross(up);
        if (!(cam.right.length() > 1e-9 * up.length()) || !(up.length() > 0))
            return setError(
                VSI_ERR_INVALID_ARGUMENT,
                "vsi_result_render: the camera's up vector is zero or along the view direction");
        cam.right.normalize();
        cam.up = cam.right.cross(cam.fwd);
        s.keyLight = cam.right * -0.5 + cam.up * 0.8 + (-cam.fwd) * 0.6;
        s.keyLight.normalize();

        // Rendered once the temporary exists: an unwritable path fails fast.
        return writeThroughTemp(path, [&](const std::string &tmp) {
            Image img{o.width, o.height, {}, {}, {}};
            renderSurface(s, img);
            if (o.draw_constraints) drawMarkers(*r, s, surfCentre, radius, img);
            return ext == ".exr" ? writeExr(tmp, img) : writePng(tmp, img);
        });
    });
}

} // extern "C"
