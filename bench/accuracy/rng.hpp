// A random source whose numbers are the same with every C++ standard
// library: std::mt19937_64's output is fixed by the standard, its
// distributions are not, so uniforms and normals are derived here.
#pragma once

#include <cmath>
#include <cstdint>
#include <random>

namespace vsi_acc {

class Rng {
public:
    explicit Rng(uint64_t seed) : g_(seed) {}
    /// Uniform on [0, 1), 53 random bits.
    double uniform() { return double(g_() >> 11) * 0x1.0p-53; }
    /// Standard normal (Box-Muller, both values used in turn).
    double normal() {
        if (have_) {
            have_ = false;
            return spare_;
        }
        double u = 0;
        while (u == 0) u = uniform();
        const double v = uniform();
        const double r = std::sqrt(-2 * std::log(u)), a = 6.283185307179586 * v;
        spare_ = r * std::sin(a);
        have_ = true;
        return r * std::cos(a);
    }

private:
    std::mt19937_64 g_;
    bool have_ = false;
    double spare_ = 0;
};

} // namespace vsi_acc
