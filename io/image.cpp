// image.cpp — the one image reader of the library (PNG via libpng, JPEG via
// libjpeg, EXR via OpenEXR) into a float channel, and the 8-bit RGB PNG
// writer of `vsi highlights --preview` (io/image.h). Every decoder reads
// from memory with bounds checks, its errors caught: a corrupt file is a
// message, never a crash.
#include "io/image.h"
#include "io/message.h"
#include "io/io_internal.hpp"

#include <ImfIO.h>
#include <ImfRgbaFile.h>
#include <cerrno>
#include <cmath>
#include <csetjmp>
#include <cstdarg>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <new>
#include <stdexcept>
#include <string>
#include <sys/stat.h>
#include <vector>

#include <jpeglib.h>
#include <png.h>

namespace {

float luminance(double r, double g, double b) {
    return float(0.2126 * r + 0.7152 * g + 0.0722 * b);
}

// Size checks shared by the decoders (before any allocation for the pixels).
bool sizeOk(const char *name, long long w, long long h, char *err, size_t errlen) {
    if (w < 1 || h < 1 || w > VSIIMG_MAX_SIDE || h > VSIIMG_MAX_SIDE ||
        w * h > (long long)VSIIMG_MAX_PIXELS) {
        vsiio_set_err(err, errlen,
                      "%s: image size %lldx%lld is not within 1..%d a side and %d pixels", name, w,
                      h, VSIIMG_MAX_SIDE, VSIIMG_MAX_PIXELS);
        return false;
    }
    return true;
}

// ---- PNG ----------------------------------------------------------------------

struct PngIn {
    const unsigned char *data;
    size_t len, pos;
    char msg[200];
    bool truncated;
    png_bytepp rows; // here, not a local: it changes between setjmp and longjmp
};

void pngRead(png_structp png, png_bytep out, png_size_t n) {
    PngIn *in = static_cast<PngIn *>(png_get_io_ptr(png));
    if (in->len - in->pos < n) {
        in->truncated = true;
        png_error(png, "truncated");
    }
    std::memcpy(out, in->data + in->pos, n);
    in->pos += n;
}
void pngErr(png_structp png, png_const_charp m) {
    PngIn *in = static_cast<PngIn *>(png_get_error_ptr(png));
    std::snprintf(in->msg, sizeof in->msg, "%s", m ? m : "libpng error");
    png_longjmp(png, 1);
}
void pngWarn(png_structp, png_const_charp) {}

// Under setjmp: only trivially destructible locals; pixels go to *rows_out
// (malloc'd, freed by the caller).
int pngDecode(PngIn *in, const char *name, int what, vsiimg *out, unsigned char **buf_out,
              char *err, size_t errlen) {
    png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, in, pngErr, pngWarn);
    if (!png) return -2;
    png_infop info = png_create_info_struct(png);
    if (!info) {
        png_destroy_read_struct(&png, nullptr, nullptr);
        return -2;
    }
    in->rows = nullptr;
    if (setjmp(png_jmpbuf(png))) {
        png_destroy_read_struct(&png, &info, nullptr);
        std::free(in->rows);
        in->rows = nullptr;
        if (in->truncated)
            vsiio_set_err(err, errlen, "%s: truncated PNG (the file ends at byte %zu)", name,
                          in->len);
        else if (!err || !err[0])
            vsiio_set_err(err, errlen, "%s: corrupt PNG: %s", name, in->msg);
        return -1;
    }
    png_set_user_limits(png, VSIIMG_MAX_SIDE, VSIIMG_MAX_SIDE);
    png_set_read_fn(png, in, pngRead);
    png_read_info(png, info);
    png_uint_32 w = 0, h = 0;
    int depth = 0, ctype = 0, interlace = 0;
    png_get_IHDR(png, info, &w, &h, &depth, &ctype, &interlace, nullptr, nullptr);
    if (!sizeOk(name, w, h, err, errlen)) png_longjmp(png, 1);
    const bool hasAlpha =
        (ctype & PNG_COLOR_MASK_ALPHA) != 0 || png_get_valid(png, info, PNG_INFO_tRNS) != 0;
    png_set_expand(png); // palette -> RGB, grey < 8 bits -> 8, tRNS -> alpha
    if (depth == 16) png_set_swap(png);
    png_set_interlace_handling(png);
    png_read_update_info(png, info);
    const int channels = png_get_channels(png, info);
    const int bits = png_get_bit_depth(png, info);
    const size_t rowbytes = png_get_rowbytes(png, info);
    // deflate cannot expand data by more than about 1032:1: a shorter file is truncated
    if ((double)in->len * 1100.0 < (double)h * (double)(rowbytes + 1)) {
        vsiio_set_err(err, errlen, "%s: truncated PNG (%zu bytes cannot hold %ux%u pixels)", name,
                      in->len, w, h);
        png_longjmp(png, 1);
    }
    unsigned char *buf = static_cast<unsigned char *>(std::malloc(rowbytes * h));
    png_bytepp rows = static_cast<png_bytepp>(std::malloc(sizeof(png_bytep) * h));
    in->rows = rows;
    *buf_out = buf;
    if (!buf || !rows) {
        vsiio_set_err(err, errlen, "%s: out of memory (%ux%u pixels)", name, w, h);
        png_longjmp(png, 1);
    }
    for (png_uint_32 y = 0; y < h; ++y) rows[y] = buf + y * rowbytes;
    png_read_image(png, rows);
    png_read_end(png, nullptr);
    png_destroy_read_struct(&png, &info, nullptr);
    std::free(rows);
    in->rows = nullptr;
    out->w = int(w);
    out->h = int(h);
    out->bits = bits;
    out->format = "PNG";
    out->channel = what == VSIIMG_MASK && hasAlpha ? VSIIMG_ALPHA : VSIIMG_LUMINANCE;
    out->v = static_cast<float *>(std::malloc(sizeof(float) * size_t(w) * h));
    if (!out->v) return -2;
    const double scale = bits == 16 ? 1.0 / 65535.0 : 1.0 / 255.0;
    const bool color = channels >= 3;
    for (png_uint_32 y = 0; y < h; ++y) {
        const unsigned char *r = buf + y * rowbytes;
        for (png_uint_32 x = 0; x < w; ++x) {
            double c[4];
            for (int k = 0; k < channels; ++k)
                c[k] = bits == 16 ? double(r[(x * channels + k) * 2] |
                                           (unsigned(r[(x * channels + k) * 2 + 1]) << 8))
                                  : double(r[x * channels + k]);
            float v;
            if (out->channel == VSIIMG_ALPHA)
                v = float(c[channels - 1] * scale);
            else
                v = color ? luminance(c[0] * scale, c[1] * scale, c[2] * scale)
                          : float(c[0] * scale);
            out->v[size_t(y) * w + x] = v;
        }
    }
    return 0;
}

int readPng(const char *name, const void *data, size_t len, int what, vsiimg *out, char *err,
            size_t errlen) {
    PngIn in{static_cast<const unsigned char *>(data), len, 0, {0}, false, nullptr};
    unsigned char *buf = nullptr;
    if (err && errlen) err[0] = '\0';
    int rc = pngDecode(&in, name, what, out, &buf, err, errlen);
    std::free(buf);
    if (rc == -2) vsiio_set_err(err, errlen, "%s: out of memory", name);
    return rc;
}

// ---- JPEG ---------------------------------------------------------------------

struct JpegErr {
    jpeg_error_mgr mgr;
    std::jmp_buf jump;
    char msg[JMSG_LENGTH_MAX];
};
void jpegExit(j_common_ptr c) {
    JpegErr *e = reinterpret_cast<JpegErr *>(c->err);
    (*c->err->format_message)(c, e->msg);
    std::longjmp(e->jump, 1);
}
// A warning (a truncated or corrupt stream, which libjpeg would fill with
// grey) is an error here: a highlight must not come from invented pixels.
void jpegMessage(j_common_ptr c, int level) {
    if (level < 0) jpegExit(c);
}

// Under setjmp: only trivially destructible locals.
int jpegDecode(const char *name, const unsigned char *data, size_t len, vsiimg *out,
               unsigned char **row_out, JpegErr *je, char *err, size_t errlen) {
    jpeg_decompress_struct cinfo;
    cinfo.err = jpeg_std_error(&je->mgr);
    je->mgr.error_exit = jpegExit;
    je->mgr.emit_message = jpegMessage;
    je->msg[0] = '\0';
    if (setjmp(je->jump)) {
        jpeg_destroy_decompress(&cinfo);
        if (!err || !err[0]) {
            const bool eof = std::strstr(je->msg, "Premature end") != nullptr;
            vsiio_set_err(err, errlen, "%s: %s JPEG: %s", name, eof ? "truncated" : "corrupt",
                          je->msg);
        }
        return -1;
    }
    jpeg_create_decompress(&cinfo);
    jpeg_mem_src(&cinfo, data, (unsigned long)len);
    jpeg_read_header(&cinfo, TRUE);
    if (!sizeOk(name, cinfo.image_width, cinfo.image_height, err, errlen))
        std::longjmp(je->jump, 1);
    // a plausibility bound before allocating: even flat images need some bytes
    if ((double)cinfo.image_width * cinfo.image_height > 65536.0 + (double)len * 4096.0) {
        vsiio_set_err(err, errlen, "%s: truncated JPEG (%zu bytes cannot hold %ux%u pixels)", name,
                      len, cinfo.image_width, cinfo.image_height);
        std::longjmp(je->jump, 1);
    }
    if (cinfo.jpeg_color_space == JCS_CMYK || cinfo.jpeg_color_space == JCS_YCCK) {
        vsiio_set_err(err, errlen, "%s: CMYK JPEG is not supported (grey or colour only)", name);
        std::longjmp(je->jump, 1);
    }
    cinfo.out_color_space = cinfo.num_components == 1 ? JCS_GRAYSCALE : JCS_RGB;
    jpeg_start_decompress(&cinfo);
    const unsigned w = cinfo.output_width, h = cinfo.output_height;
    const int nc = cinfo.output_components;
    out->v = static_cast<float *>(std::malloc(sizeof(float) * size_t(w) * h));
    unsigned char *row = static_cast<unsigned char *>(std::malloc(size_t(w) * nc));
    *row_out = row;
    if (!out->v || !row) {
        vsiio_set_err(err, errlen, "%s: out of memory (%ux%u pixels)", name, w, h);
        std::longjmp(je->jump, 1);
    }
    while (cinfo.output_scanline < h) {
        const unsigned y = cinfo.output_scanline;
        JSAMPROW rp = row;
        jpeg_read_scanlines(&cinfo, &rp, 1);
        for (unsigned x = 0; x < w; ++x)
            out->v[size_t(y) * w + x] =
                nc >= 3
                    ? luminance(row[3 * x] / 255.0, row[3 * x + 1] / 255.0, row[3 * x + 2] / 255.0)
                    : float(row[x] / 255.0);
    }
    jpeg_finish_decompress(&cinfo);
    jpeg_destroy_decompress(&cinfo);
    out->w = int(w);
    out->h = int(h);
    out->bits = 8;
    out->format = "JPEG";
    out->channel = VSIIMG_LUMINANCE;
    return 0;
}

int readJpeg(const char *name, const void *data, size_t len, vsiimg *out, char *err,
             size_t errlen) {
    JpegErr je;
    unsigned char *row = nullptr;
    if (err && errlen) err[0] = '\0';
    int rc = jpegDecode(name, static_cast<const unsigned char *>(data), len, out, &row, &je, err,
                        errlen);
    std::free(row);
    return rc;
}

// ---- EXR ----------------------------------------------------------------------

class MemStream : public Imf::IStream {
public:
    MemStream(const char *name, const char *d, size_t n) : Imf::IStream(name), d_(d), n_(n) {}
    bool read(char c[], int n) override {
        if (n < 0 || size_t(n) > n_ - pos_) throw std::runtime_error("truncated EXR");
        std::memcpy(c, d_ + pos_, size_t(n));
        pos_ += size_t(n);
        return pos_ < n_;
    }
    uint64_t tellg() override { return pos_; }
    void seekg(uint64_t p) override {
        if (p > n_) throw std::runtime_error("truncated EXR (a seek past the end)");
        pos_ = size_t(p);
    }
    void clear() override {}

private:
    const char *d_;
    size_t n_, pos_ = 0;
};

int readExr(const char *name, const void *data, size_t len, int what, vsiimg *out, char *err,
            size_t errlen) {
    try {
        MemStream s(name, static_cast<const char *>(data), len);
        Imf::RgbaInputFile file(s);
        const Imath::Box2i dw = file.dataWindow();
        const long long w = (long long)dw.max.x - dw.min.x + 1,
                        h = (long long)dw.max.y - dw.min.y + 1;
        if (!sizeOk(name, w, h, err, errlen)) return -1;
        if ((double)w * h > 65536.0 + (double)len * 4096.0) {
            vsiio_set_err(err, errlen, "%s: truncated EXR (%zu bytes cannot hold %lldx%lld pixels)",
                          name, len, w, h);
            return -1;
        }
        std::vector<Imf::Rgba> px(size_t(w) * size_t(h));
        file.setFrameBuffer(px.data() - dw.min.x - dw.min.y * w, 1, size_t(w));
        file.readPixels(dw.min.y, dw.max.y);
        const bool alpha = (file.channels() & Imf::WRITE_A) != 0;
        out->v = static_cast<float *>(std::malloc(sizeof(float) * px.size()));
        if (!out->v) return -2;
        out->w = int(w);
        out->h = int(h);
        out->bits = 16;
        out->format = "EXR";
        out->channel = what == VSIIMG_MASK && alpha ? VSIIMG_ALPHA : VSIIMG_LUMINANCE;
        for (size_t i = 0; i < px.size(); ++i) {
            const float v = out->channel == VSIIMG_ALPHA
                                ? float(px[i].a)
                                : luminance(float(px[i].r), float(px[i].g), float(px[i].b));
            out->v[i] = std::isfinite(v) ? v : 0.0f;
        }
        return 0;
    } catch (const std::bad_alloc &) {
        std::free(out->v);
        out->v = nullptr;
        vsiio_set_err(err, errlen, "%s: out of memory", name);
        return -2;
    } catch (const std::exception &e) {
        std::free(out->v);
        out->v = nullptr;
        const bool trunc = std::strstr(e.what(), "truncated") != nullptr ||
                           std::strstr(e.what(), "Early end") != nullptr;
        vsiio_set_err(err, errlen, "%s: %s EXR: %s", name, trunc ? "truncated" : "corrupt",
                      e.what());
        return -1;
    } catch (...) {
        vsiio_set_err(err, errlen, "%s: corrupt EXR", name);
        return -1;
    }
}

} // namespace

extern "C" {

int vsiimg_read_memory(const char *name, const void *data, size_t len, int what, vsiimg *out,
                       char *err, size_t errlen) {
    std::memset(out, 0, sizeof *out);
    if (!name) name = "<image>";
    const unsigned char *b = static_cast<const unsigned char *>(data);
    int rc;
    if (len >= 8 && std::memcmp(b, "\x89PNG\r\n\x1a\n", 8) == 0)
        rc = readPng(name, data, len, what, out, err, errlen);
    else if (len >= 3 && b[0] == 0xFF && b[1] == 0xD8 && b[2] == 0xFF)
        rc = readJpeg(name, data, len, out, err, errlen);
    else if (len >= 4 && std::memcmp(b, "\x76\x2f\x31\x01", 4) == 0)
        rc = readExr(name, data, len, what, out, err, errlen);
    else {
        vsiio_set_err(err, errlen, "%s: not an image (vsi reads PNG, JPEG and EXR: %s)", name,
                      len == 0 ? "the file is empty" : "its first bytes are none of theirs");
        return -1;
    }
    if (rc != 0) {
        std::free(out->v);
        std::memset(out, 0, sizeof *out);
    }
    return rc;
}

int vsiimg_read(const char *path, int what, vsiimg *out, char *err, size_t errlen) {
    std::memset(out, 0, sizeof *out);
    std::FILE *f = std::fopen(path, "rb");
    if (!f) {
        vsiio_set_err(err, errlen, "%s: cannot open: %s", path, std::strerror(errno));
        return -1;
    }
    struct stat sb;
    if (fstat(fileno(f), &sb) != 0 || !S_ISREG(sb.st_mode)) {
        std::fclose(f);
        vsiio_set_err(err, errlen, "%s: not a regular file", path);
        return -1;
    }
    std::vector<char> data;
    try {
        data.resize(size_t(sb.st_size));
    } catch (...) {
        std::fclose(f);
        vsiio_set_err(err, errlen, "%s: out of memory", path);
        return -2;
    }
    const size_t got = data.empty() ? 0 : std::fread(data.data(), 1, data.size(), f);
    const bool bad = std::ferror(f) != 0;
    std::fclose(f);
    if (bad || got != data.size()) {
        vsiio_set_err(err, errlen, "%s: read error", path);
        return -1;
    }
    return vsiimg_read_memory(path, data.data(), data.size(), what, out, err, errlen);
}

void vsiimg_free(vsiimg *im) {
    if (!im) return;
    std::free(im->v);
    im->v = nullptr;
}

int vsiimg_write_png_rgb(const char *path, int w, int h, const unsigned char *rgb, char *err,
                         size_t errlen) {
    // Untagged: a preview's grey is the image's own values (linear for EXR).
    std::string why;
    try {
        why = vsi::writePng8(path, w, h, 3, rgb, false);
    } catch (const std::bad_alloc &) {
        why = "out of memory";
    }
    if (!why.empty()) {
        vsiio_set_err(err, errlen, "%s: cannot write: %s", path, why.c_str());
        std::remove(path);
        return -1;
    }
    return 0;
}

} // extern "C"
