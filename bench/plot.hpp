// Log-log line plots written as PNG (libpng), drawn by hand into an RGB
// buffer with a built-in 5x7 bitmap font: axes, ticks, labels, legend.
// Enough for the benchmark's time and memory curves; no other dependency.
#pragma once

#include <string>
#include <vector>

namespace vsi {
namespace bench {

struct Series {
    std::string label;
    unsigned rgb = 0x000000; // line colour, 0xRRGGBB
    bool dashed = false;
    std::vector<double> x, y; // points with y <= 0 are skipped
};

struct Panel {
    std::string title, xLabel, yLabel;
    std::vector<Series> series;
    std::vector<double> xTicks; // labelled x ticks (the resolutions)
};

/// Panels side by side, each width x height pixels, both axes logarithmic.
/// Returns "" on success, else what went wrong.
std::string writeLogLogPng(const std::string &path, const std::vector<Panel> &panels, int width,
                           int height);

} // namespace bench
} // namespace vsi
