// PNG encoding (libpng) for the io/ writers and the scene generator
// (io_internal.hpp) and the highlight previews (image.h): 8-bit grey, RGB or
// RGBA rows, tagged sRGB or not; the sRGB encoding.
#include "io_internal.hpp"

#include <png.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <csetjmp>
#include <cstdio>
#include <cstring>
#include <vector>

namespace vsi {
namespace {

struct PngError {
    char msg[200];
};
void pngErrorFn(png_structp png, png_const_charp m) {
    PngError *e = static_cast<PngError *>(png_get_error_ptr(png));
    std::snprintf(e->msg, sizeof(e->msg), "%s", m ? m : "libpng error");
    png_longjmp(png, 1);
}
void pngWarningFn(png_structp, png_const_charp) {}

// The libpng calls, under setjmp: only trivially destructible locals here.
bool pngEncode(std::FILE *f, int w, int h, int colorType, bool srgb, png_bytep *rows,
               PngError *err) {
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, err, pngErrorFn, pngWarningFn);
    if (!png) {
        std::snprintf(err->msg, sizeof(err->msg), "libpng: out of memory");
        return false;
    }
    png_infop info = png_create_info_struct(png);
    if (!info) {
        png_destroy_write_struct(&png, nullptr);
        std::snprintf(err->msg, sizeof(err->msg), "libpng: out of memory");
        return false;
    }
    if (setjmp(png_jmpbuf(png))) {
        png_destroy_write_struct(&png, &info);
        return false;
    }
    png_init_io(png, f);
    png_set_IHDR(png, info, png_uint_32(w), png_uint_32(h), 8, colorType, PNG_INTERLACE_NONE,
                 PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    if (srgb) png_set_sRGB_gAMA_and_cHRM(png, info, PNG_sRGB_INTENT_PERCEPTUAL);
    png_write_info(png, info);
    png_write_image(png, rows);
    png_write_end(png, info);
    png_destroy_write_struct(&png, &info);
    return true;
}

} // namespace

double toSRGB(double v) {
    v = std::min(1.0, std::max(0.0, v));
    return v <= 0.0031308 ? 12.92 * v : 1.055 * std::pow(v, 1.0 / 2.4) - 0.055;
}

std::string writePng8(const std::string &path, int w, int h, int channels,
                      const unsigned char *pixels, bool srgb) {
    if (w < 1 || h < 1 || channels < 1 || channels == 2 || channels > 4)
        return "bad image size or channels";
    std::vector<png_bytep> rows(static_cast<size_t>(h));
    for (int y = 0; y < h; ++y)
        rows[size_t(y)] = const_cast<png_bytep>(pixels) + size_t(y) * size_t(w) * size_t(channels);
    std::FILE *f = std::fopen(path.c_str(), "wb");
    if (!f) return std::strerror(errno);
    PngError err{};
    const int colorType = channels == 1   ? PNG_COLOR_TYPE_GRAY
                          : channels == 3 ? PNG_COLOR_TYPE_RGB
                                          : PNG_COLOR_TYPE_RGB_ALPHA;
    const bool ok = pngEncode(f, w, h, colorType, srgb, rows.data(), &err);
    const bool bad = std::ferror(f) != 0;
    const int e = errno;
    const bool closed = std::fclose(f) == 0;
    if (!ok) return err.msg;
    if (bad) return std::strerror(e);
    if (!closed) return std::strerror(errno);
    return "";
}

} // namespace vsi
