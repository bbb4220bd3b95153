// Photographs of a scene (issue 15): the generator's virtual cameras as a
// COLMAP sparse model (text or binary, as COLMAP writes it), the true
// highlight pixels, and rendered images and silhouette masks.
//
// Conventions are COLMAP's (docs/photographs.md): a pose is world to camera,
// x_cam = R X + t, the camera looks along +z with x to the right and y down;
// the centre of the top-left pixel is (0.5, 0.5). The camera model here is
// the truth the importer is tested against, so it is written out in full
// rather than taken from io/colmap.c.
#pragma once

#include "observe.hpp"
#include "shapes.hpp"

#include <string>
#include <vector>

namespace vsi_acc {

/// One camera shared by every view: COLMAP's PINHOLE (fx = fy = f), or
/// OPENCV with the distortion k1, k2 (radial), p1, p2 (tangential).
struct PhotoCamera {
    int width = 160, height = 120;
    double f = 0, cx = 80, cy = 60;
    bool opencv = false;
    double k1 = 0, k2 = 0, p1 = 0, p2 = 0;

    /// The pixel of the normalised camera point (x, y) = (X/Z, Y/Z).
    void pixel(double x, double y, double &u, double &v) const;
    /// Its inverse (undistortion by fixed-point iteration), for rendering;
    /// false if it does not converge to 1e-12 px.
    bool normalised(double u, double v, double &x, double &y) const;
};

/// One image: its name, centre and world-to-camera rotation (rows: the
/// camera's x, y, z axes in the world), the quaternion and translation as
/// COLMAP writes them.
struct PhotoView {
    std::string name;
    V3 centre;
    V3 axis[3];
    double q[4]; // qw, qx, qy, qz of R, qw >= 0
    V3 t;        // -R centre
};

/// A camera at c looking at target, the image's top edge towards +z (+y when
/// it looks along z).
PhotoView lookAt(const std::string &name, const V3 &c, const V3 &target);

/// The pixel where the ray from the view's centre along d appears; false if
/// d does not point in front of the camera.
bool projectDir(const PhotoCamera &cam, const PhotoView &view, const V3 &d, double &u, double &v);

/// The focal length (pixels) at which the shape fills `fill` of the narrower
/// half-frame in the view that sees it largest. Throws if a view has part of
/// the shape behind it.
double fitFocal(const Shape &s, const std::vector<PhotoView> &views, const PhotoCamera &cam,
                double fill);

/// A scene point: where it is (seen by the cameras) and the position written
/// for it (with the scene's point noise).
struct PhotoPoint {
    V3 seen, written;
};

/// What writeColmap found: observations, and points seen by fewer than three
/// images (vsi import colmap's default --min-track).
struct ColmapStats {
    size_t observations = 0, shortTracks = 0;
};

/// Writes DIR/cameras, images, points3D (.txt, or .bin if binary): one camera,
/// the views in order (ids from 1), the points in order (ids from 1). A
/// point's track is every view that sees it (in front, not hidden, inside
/// the frame), its 2D points the projections of `seen`, its error the mean
/// distance in pixels between those and the projections of `written` (-1
/// for an empty track, COLMAP's "unknown").
ColmapStats writeColmap(const std::string &dir, bool binary, const Shape &s, const PhotoCamera &cam,
                        const std::vector<PhotoView> &views, const std::vector<PhotoPoint> &points);

/// A specular record as seen in its image: the view, the ray's direction
/// and the light (a flash, or the direction towards the sun).
struct PhotoHighlight {
    size_t view;
    V3 dir;
    bool flash;
    V3 light;
};

/// The lines of vsi import colmap's highlights file (IMAGE_NAME U V [LIGHT]):
/// a flash highlight without a light (import with --light flash), a sun's
/// with sun:X,Y,Z. Throws if a pixel falls outside its image.
std::string highlightLines(const PhotoCamera &cam, const std::vector<PhotoView> &views,
                           const std::vector<PhotoHighlight> &hs);

/// Writes text to path; throws on failure.
void writeText(const std::string &path, const std::string &text);

/// Renders every view as an 8-bit grey PNG into imagesDir (unless empty) and
/// its silhouette mask into masksDir (unless empty), both named as the view.
/// The image: Lambert plus a sharp Blinn-Phong lobe for each light (a flash
/// at the camera if none), black background, samples x samples rays a
/// pixel, sRGB. The mask: the share of a pixel's rays that meet the shape,
/// 0..255 (255 inside, 0 outside).
void renderPhotos(const std::string &imagesDir, const std::string &masksDir, const Shape &s,
                  const PhotoCamera &cam, const std::vector<PhotoView> &views,
                  const std::vector<Light> &lights, int samples);

} // namespace vsi_acc
