// Log-log line plots into an RGB buffer, written with libpng (plot.hpp).
#include "plot.hpp"

#include <png.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <map>

namespace vsi {
namespace bench {

namespace {

// A 5x7 bitmap font: the glyphs the plots need ('#' = ink). Lower case is
// drawn as upper case; unknown characters as a blank.
const std::map<char, const char *> &font() {
    static const std::map<char, const char *> f = {
        {'0', ".###.#...##..###.#.###..##...#.###."}, {'1', "..#...##....#....#....#....#...###."},
        {'2', ".###.#...#....#...#...#...#...#####"}, {'3', "#####...#...#.....#.....##...#.###."},
        {'4', "...#...##..#.#.#..#.#####...#....#."}, {'5', "######....####.....#....##...#.###."},
        {'6', "..##..#...#....####.#...##...#.###."}, {'7', "#####....#...#...#...#....#....#..."},
        {'8', ".###.#...##...#.###.#...##...#.###."}, {'9', ".###.#...##...#.####....#...#..##.."},
        {'A', ".###.#...##...#######...##...##...#"}, {'B', "####.#...##...#####.#...##...#####."},
        {'C', ".###.#...##....#....#....#...#.###."}, {'D', "###..#..#.#...##...##...##..#.###.."},
        {'E', "######....#....####.#....#....#####"}, {'F', "######....#....####.#....#....#...."},
        {'G', ".###.#...##....#.####...##...#.####"}, {'H', "#...##...##...#######...##...##...#"},
        {'I', ".###...#....#....#....#....#...###."}, {'J', "..###...#....#....#....#.#..#..##.."},
        {'K', "#...##..#.#.#..##...#.#..#..#.#...#"}, {'L', "#....#....#....#....#....#....#####"},
        {'M', "#...###.###.#.##.#.##...##...##...#"}, {'N', "#...##...###..##.#.##..###...##...#"},
        {'O', ".###.#...##...##...##...##...#.###."}, {'P', "####.#...##...#####.#....#....#...."},
        {'Q', ".###.#...##...##...##.#.##..#..##.#"}, {'R', "####.#...##...#####.#.#..#..#.#...#"},
        {'S', ".#####....#.....###.....#....#####."}, {'T', "#####..#....#....#....#....#....#.."},
        {'U', "#...##...##...##...##...##...#.###."}, {'V', "#...##...##...##...##...#.#.#...#.."},
        {'W', "#...##...##...##.#.##.#.##.#.#.#.#."}, {'X', "#...##...#.#.#...#...#.#.#...##...#"},
        {'Y', "#...##...#.#.#...#....#....#....#.."}, {'Z', "#####....#...#...#...#...#....#####"},
        {'.', "..........................##...##.."}, {',', ".....................##....#...#..."},
        {'-', "...............#####..............."}, {'/', ".........#...#...#...#...#........."},
        {'(', "...#...#...#....#....#.....#.....#."}, {')', ".#.....#.....#....#....#...#...#..."},
        {':', "......##...##........##...##......."}, {'^', "..#...#.#.#...#...................."},
        {'%', "##...##..#...#...#...#...#..##...##"}, {'=', "..........#####.....#####.........."},
        {'+', ".......#....#..#####..#....#......."}, {'_', "..............................#####"},
        {'*', ".......#..#.#.#.###.#.#.#..#......."}, {'<', "...#...#...#...#.....#.....#.....#."},
        {'>', ".#.....#.....#.....#...#...#...#..."}, {' ', "..................................."},
    };
    return f;
}

const char *glyph(char c) {
    if (c >= 'a' && c <= 'z') c = char(c - 'a' + 'A');
    auto it = font().find(c);
    return it == font().end() ? font().at(' ') : it->second;
}

struct Canvas {
    int w, h;
    std::vector<unsigned char> px;
    Canvas(int w_, int h_) : w(w_), h(h_), px(size_t(w_) * h_ * 3, 255) {}
    void set(int x, int y, unsigned rgb) {
        if (x < 0 || y < 0 || x >= w || y >= h) return;
        unsigned char *p = &px[(size_t(y) * w + x) * 3];
        p[0] = (rgb >> 16) & 255;
        p[1] = (rgb >> 8) & 255;
        p[2] = rgb & 255;
    }
    void rect(int x0, int y0, int x1, int y1, unsigned rgb) {
        for (int y = y0; y <= y1; ++y)
            for (int x = x0; x <= x1; ++x) set(x, y, rgb);
    }
    // Bresenham, `thick` pixels wide; dashed: 8 on, 6 off.
    void line(int x0, int y0, int x1, int y1, unsigned rgb, int thick = 1, bool dashed = false) {
        const int dx = std::abs(x1 - x0), dy = -std::abs(y1 - y0);
        const int sx = x0 < x1 ? 1 : -1, sy = y0 < y1 ? 1 : -1;
        int err = dx + dy, n = 0;
        for (;;) {
            if (!dashed || (n % 14) < 8)
                for (int a = 0; a < thick; ++a)
                    for (int b = 0; b < thick; ++b)
                        set(x0 + a - thick / 2, y0 + b - thick / 2, rgb);
            ++n;
            if (x0 == x1 && y0 == y1) break;
            const int e2 = 2 * err;
            if (e2 >= dy) {
                err += dy;
                x0 += sx;
            }
            if (e2 <= dx) {
                err += dx;
                y0 += sy;
            }
        }
    }
    // Text with its top-left corner at (x, y), glyph pixels scaled by s.
    void text(int x, int y, const std::string &t, unsigned rgb, int s = 1) {
        for (char c : t) {
            const char *g = glyph(c);
            for (int r = 0; r < 7; ++r)
                for (int q = 0; q < 5; ++q)
                    if (g[r * 5 + q] == '#')
                        rect(x + q * s, y + r * s, x + q * s + s - 1, y + r * s + s - 1, rgb);
            x += 6 * s;
        }
    }
    static int textWidth(const std::string &t, int s = 1) { return int(t.size()) * 6 * s - s; }
};

std::string tickLabel(double v) {
    char b[32];
    if (v >= 1e5 || v < 1e-3)
        std::snprintf(b, sizeof b, "1E%d", int(std::lround(std::log10(v))));
    else if (v >= 1)
        std::snprintf(b, sizeof b, "%.0f", v);
    else
        std::snprintf(b, sizeof b, "%g", v);
    return b;
}

void drawPanel(Canvas &cv, int ox, int W, int H, const Panel &p) {
    const int left = 70, right = 16, top = 36, bottom = 46;
    const int x0 = ox + left, x1 = ox + W - right, y0 = top, y1 = H - bottom;
    double xmin = std::numeric_limits<double>::max(), xmax = 0, ymin = xmin, ymax = 0;
    for (const Series &s : p.series)
        for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
            if (!(s.x[i] > 0) || !(s.y[i] > 0) || !std::isfinite(s.y[i])) continue;
            xmin = std::min(xmin, s.x[i]);
            xmax = std::max(xmax, s.x[i]);
            ymin = std::min(ymin, s.y[i]);
            ymax = std::max(ymax, s.y[i]);
        }
    for (double t : p.xTicks) {
        xmin = std::min(xmin, t);
        xmax = std::max(xmax, t);
    }
    if (!(xmax > 0)) {
        xmin = 1;
        xmax = 10;
    }
    if (!(ymax > 0)) {
        ymin = 1;
        ymax = 10;
    }
    double lx0 = std::log10(xmin), lx1 = std::log10(xmax), ly0 = std::log10(ymin),
           ly1 = std::log10(ymax);
    if (lx1 - lx0 < 1e-9) {
        lx0 -= 0.5;
        lx1 += 0.5;
    }
    if (ly1 - ly0 < 1e-9) {
        ly0 -= 0.5;
        ly1 += 0.5;
    }
    const double mx = 0.06 * (lx1 - lx0), my = 0.08 * (ly1 - ly0);
    lx0 -= mx;
    lx1 += mx;
    ly0 -= my;
    ly1 += my;
    auto X = [&](double v) {
        return int(std::lround(x0 + (std::log10(v) - lx0) / (lx1 - lx0) * (x1 - x0)));
    };
    auto Y = [&](double v) {
        return int(std::lround(y1 - (std::log10(v) - ly0) / (ly1 - ly0) * (y1 - y0)));
    };

    // Grid and ticks: y at 1, 2, 5 x 10^k when the range is short, else 10^k.
    const bool fine = ly1 - ly0 < 2.5;
    for (int k = int(std::floor(ly0)) - 1; k <= int(std::ceil(ly1)); ++k)
        for (double m : {1.0, 2.0, 5.0}) {
            if (m != 1.0 && !fine) continue;
            const double v = m * std::pow(10.0, k);
            if (std::log10(v) < ly0 || std::log10(v) > ly1) continue;
            const int y = Y(v);
            cv.line(x0, y, x1, y, 0xDDDDDD);
            cv.line(x0 - 5, y, x0, y, 0x000000);
            const std::string l = tickLabel(v);
            cv.text(x0 - 8 - Canvas::textWidth(l), y - 3, l, 0x000000);
        }
    for (double t : p.xTicks) {
        const int x = X(t);
        cv.line(x, y0, x, y1, 0xDDDDDD);
        cv.line(x, y1, x, y1 + 5, 0x000000);
        const std::string l = tickLabel(t);
        cv.text(x - Canvas::textWidth(l) / 2, y1 + 9, l, 0x000000);
    }
    cv.line(x0, y0, x0, y1, 0x000000);
    cv.line(x0, y1, x1, y1, 0x000000);
    cv.line(x1, y0, x1, y1, 0x000000);
    cv.line(x0, y0, x1, y0, 0x000000);
    cv.text(ox + (W - Canvas::textWidth(p.title, 2)) / 2, 8, p.title, 0x000000, 2);
    cv.text(x0 + (x1 - x0 - Canvas::textWidth(p.xLabel)) / 2, H - 18, p.xLabel, 0x000000);
    cv.text(ox + 4, y0 - 12, p.yLabel, 0x000000);

    for (const Series &s : p.series) {
        int px = 0, py = 0;
        bool have = false;
        for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
            if (!(s.x[i] > 0) || !(s.y[i] > 0) || !std::isfinite(s.y[i])) {
                have = false;
                continue;
            }
            const int x = X(s.x[i]), y = Y(s.y[i]);
            if (have) cv.line(px, py, x, y, s.rgb, 2, s.dashed);
            if (!s.dashed) cv.rect(x - 3, y - 3, x + 3, y + 3, s.rgb);
            px = x;
            py = y;
            have = true;
        }
    }
    // Legend, top left inside the axes.
    int ly = y0 + 8, w = 0;
    for (const Series &s : p.series) w = std::max(w, Canvas::textWidth(s.label));
    cv.rect(x0 + 4, y0 + 4, x0 + 40 + w, y0 + 8 + 12 * int(p.series.size()), 0xFFFFFF);
    for (const Series &s : p.series) {
        cv.line(x0 + 8, ly + 3, x0 + 30, ly + 3, s.rgb, 2, s.dashed);
        cv.text(x0 + 36, ly, s.label, 0x000000);
        ly += 12;
    }
}

} // namespace

std::string writeLogLogPng(const std::string &path, const std::vector<Panel> &panels, int width,
                           int height) {
    if (panels.empty()) return "no panel";
    Canvas cv(width * int(panels.size()), height);
    for (size_t i = 0; i < panels.size(); ++i)
        drawPanel(cv, int(i) * width, width, height, panels[i]);

    FILE *f = std::fopen(path.c_str(), "wb");
    if (!f) return "cannot open " + path + ": " + std::strerror(errno);
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
    png_infop info = png ? png_create_info_struct(png) : nullptr;
    if (!png || !info) {
        png_destroy_write_struct(&png, &info);
        std::fclose(f);
        return "libpng: out of memory";
    }
    if (setjmp(png_jmpbuf(png))) {
        png_destroy_write_struct(&png, &info);
        std::fclose(f);
        return "libpng failed writing " + path;
    }
    png_init_io(png, f);
    png_set_IHDR(png, info, cv.w, cv.h, 8, PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE,
                 PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_write_info(png, info);
    for (int y = 0; y < cv.h; ++y) png_write_row(png, &cv.px[size_t(y) * cv.w * 3]);
    png_write_end(png, nullptr);
    png_destroy_write_struct(&png, &info);
    if (std::fclose(f) != 0) return "cannot write " + path;
    return "";
}

} // namespace bench
} // namespace vsi
