// The flow's smoothing models and point terms, each one type with its
// energy, speed and update together (docs/method.md, "One step"). Included
// by flow.cpp only; the registries at the end map StepParams' selectors
// (smoothing, pointTerm) to the types, once per step.
//
// A smoothing model M (the alpha term of (14)):
//   static constexpr bool kOwnsStep;  true: M::step(phi, p, balls, points,
//       dist, ws) replaces the whole flowStep (an implicit model, a solve
//       over the band); false: the explicit step calls M::speed per voxel.
//   static double speed(p, kGrad, grad): d phi/dt at a voxel from
//       kappa|grad phi| and |grad phi| (world units).
//   static double advection(p): its advective speed, for setTimeStep.
//   Its energy is alpha times the area (StepStats::area), summed by the step.
//
// A point term T (E_P of (13) for the points y):
//   static constexpr int kId;        the StepParams::pointTerm value
//   static constexpr bool kSupport;  true: it acts on the kernels' supports
//       (energy, speeds and update below); false: it is part of the bulk
//       speed (Zhao's distance term (8), through StepParams::wZhao) and its
//       energy wP * integral d delta|grad phi| is the bulk's sum.
//   energy(acc, k, p, h3, e):   E_P of point k added to e, before the step
//   speed(acc, k, p, out):      its linearised d phi/dt on k's support, in
//                               k's voxel order (the stage path)
//   update(acc, k, p, dt, h3):  its exact update over dt (the explicit path)
//   rate(k):                    the decay rate wP * rate of its mobility
//
// A model with kOwnsStep needs only step() and advection(): speed() is
// instantiated by the explicit step alone. Its step may live in its own
// .cpp file (declared here), and the point term's pieces above are there
// for it to call.
#pragma once

#include "narrowband.hpp"

#include <cmath>
#include <vector>

namespace vsi {
namespace nb {
namespace terms {

// ---- Smoothing models ----------------------------------------------------------

/// Area, mean-curvature motion: alpha kappa|grad phi| (the paper).
struct AreaSmoothing {
    static constexpr bool kOwnsStep = false;
    static double speed(const StepParams &p, double kGrad, double /*grad*/) {
        return p.alpha * kGrad;
    }
    static double advection(const StepParams &) { return 0.0; }
};

/// Area at fixed enclosed volume: alpha (kappa - kappaBar)|grad phi|, kappaBar
/// the surface mean of kappa lagged one step (an advection at alpha|kappaBar|).
struct VolumeSmoothing {
    static constexpr bool kOwnsStep = false;
    static double speed(const StepParams &p, double kGrad, double grad) {
        return p.alpha * (kGrad - p.kappaBar * grad);
    }
    static double advection(const StepParams &p) { return p.alpha * std::fabs(p.kappaBar); }
};

/// Calls f(Model{}) for p.smoothing: the smoothing models' registry.
template <typename F> auto withSmoothing(const StepParams &p, F &&f) {
    switch (p.smoothing) {
    case SMOOTH_VOLUME: return f(VolumeSmoothing{});
    default: return f(AreaSmoothing{});
    }
}

// ---- Point terms ---------------------------------------------------------------

// phi at the point y, trilinear (the sample term's phi(y)).
template <typename Acc> double sampleAtPoint(const Acc &acc, const PointKernel &k) {
    double pe = 0;
    for (int q = 0; q < 8; ++q) pe += k.tri[q] * acc.getValue(k.corner[q]);
    return pe;
}

// Over the active part of the kernel's support: sum w phi, sum w, sum w^2
// (the kernel term's phi_eps(y) = s0/s1 and its decay rate s2/s1).
struct KernelSums {
    double s0 = 0, s1 = 0, s2 = 0;
};
template <typename Acc> KernelSums kernelSums(const Acc &acc, const PointKernel &k) {
    KernelSums r;
    for (size_t i = 0; i < k.ijk.size(); ++i)
        if (acc.isValueOn(k.ijk[i])) {
            r.s0 += k.w[i] * acc.getValue(k.ijk[i]);
            r.s1 += k.w[i];
            r.s2 += double(k.w[i]) * k.w[i];
        }
    return r;
}

// phi <- phi - f w on the active voxels of k's support.
template <typename Acc> void pullAlongKernel(Acc &acc, const PointKernel &k, double f) {
    for (size_t i = 0; i < k.ijk.size(); ++i)
        if (acc.isValueOn(k.ijk[i]))
            acc.setValueOnly(k.ijk[i], float(acc.getValue(k.ijk[i]) - f * k.w[i]));
}

// d phi/dt = -r w on the active voxels of k's support (0 elsewhere), into out.
template <typename Acc>
void speedAlongKernel(const Acc &acc, const PointKernel &k, double r, std::vector<float> &out) {
    for (size_t i = 0; i < k.ijk.size(); ++i)
        out.push_back(float(acc.isValueOn(k.ijk[i]) ? -r * k.w[i] : 0.0));
}

/// E_P = 1/2 sum_y phi_eps(y)^2, phi_eps(y) = sum_x w(x) phi(x) h^3 over the
/// active part of the support (pe the w-weighted mean of phi, c = S2/S1).
/// Descent: d phi(x)/dt = -phi_eps(y) w(x); alone, phi_eps(y) decays as
/// exp(-c t), so the exact update is phi -= phi_eps (1 - exp(-dt wP c))/c w.
/// A point out of reach (|pe| > pointCapture) is left alone.
struct KernelTerm {
    static constexpr int kId = POINT_KERNEL;
    static constexpr bool kSupport = true;
    template <typename Acc>
    static void energy(const Acc &acc, const PointKernel &k, const StepParams &p, double,
                       double &e) {
        const KernelSums ks = kernelSums(acc, k);
        const double pe =
            ks.s1 > 0 ? ks.s0 / ks.s1 : acc.getValue(k.ijk.empty() ? Coord() : k.ijk[0]);
        e += 0.5 * p.wPoint * pe * pe;
    }
    template <typename Acc>
    static void speed(const Acc &acc, const PointKernel &k, const StepParams &p,
                      std::vector<float> &out) {
        double r = 0;
        const KernelSums ks = kernelSums(acc, k);
        const double pe = ks.s1 > 0 ? ks.s0 / ks.s1 : 0.0;
        if (ks.s1 > 0 && std::fabs(pe) <= p.pointCapture) r = p.wPoint * pe;
        speedAlongKernel(acc, k, r, out);
    }
    template <typename Acc>
    static void update(Acc &acc, const PointKernel &k, const StepParams &p, double dt, double h3) {
        const KernelSums ks = kernelSums(acc, k);
        if (!(ks.s1 > 0)) return;
        const double pe = ks.s0 / ks.s1, c = ks.s2 * h3 / (ks.s1 * h3);
        if (!(std::fabs(pe) <= p.pointCapture)) return;
        pullAlongKernel(acc, k, pe * (1.0 - std::exp(-dt * p.wPoint * c)) / c);
    }
    static double rate(const PointKernel &k) { return k.c; }
};

/// E_P = 1/2 sum_y phi(y)^2, (9) with phi(y) read trilinearly, descended
/// along the Gaussian profile w: phi -= f w drives phi(y) to 0 at the
/// kernel term's rate wP c, exactly: phi(y) <- phi(y) exp(-dt wP c),
/// f = phi(y)(1 - exp(..))/g.
struct SampleTerm {
    static constexpr int kId = POINT_SAMPLE;
    static constexpr bool kSupport = true;
    template <typename Acc>
    static void energy(const Acc &acc, const PointKernel &k, const StepParams &p, double,
                       double &e) {
        const double pe = sampleAtPoint(acc, k);
        e += 0.5 * p.wPoint * pe * pe;
    }
    template <typename Acc>
    static void speed(const Acc &acc, const PointKernel &k, const StepParams &p,
                      std::vector<float> &out) {
        double r = 0;
        const double pe = sampleAtPoint(acc, k);
        if (std::fabs(pe) <= p.pointCapture && k.g > 0) r = p.wPoint * k.c / k.g * pe;
        speedAlongKernel(acc, k, r, out);
    }
    template <typename Acc>
    static void update(Acc &acc, const PointKernel &k, const StepParams &p, double dt, double) {
        const double pe = sampleAtPoint(acc, k);
        if (!(std::fabs(pe) <= p.pointCapture) || !(k.g > 0)) return;
        pullAlongKernel(acc, k, pe * (1.0 - std::exp(-dt * p.wPoint * k.c)) / k.g);
    }
    static double rate(const PointKernel &k) { return k.c; }
};

/// (10)/(11) as written: d phi/dt = -phi delta_eps(x, S), exactly
/// phi <- phi exp(-dt wP delta).
struct PaperTerm {
    static constexpr int kId = POINT_PAPER;
    static constexpr bool kSupport = true;
    template <typename Acc>
    static void energy(const Acc &acc, const PointKernel &k, const StepParams &p, double h3,
                       double &e) {
        for (size_t i = 0; i < k.ijk.size(); ++i) {
            const double v = acc.getValue(k.ijk[i]);
            e += 0.5 * p.wPoint * v * v * k.w[i] * h3;
        }
    }
    template <typename Acc>
    static void speed(const Acc &acc, const PointKernel &k, const StepParams &p,
                      std::vector<float> &out) {
        for (size_t i = 0; i < k.ijk.size(); ++i)
            out.push_back(
                float(acc.isValueOn(k.ijk[i]) ? -p.wPoint * k.w[i] * acc.getValue(k.ijk[i]) : 0.0));
    }
    template <typename Acc>
    static void update(Acc &acc, const PointKernel &k, const StepParams &p, double dt, double) {
        for (size_t i = 0; i < k.ijk.size(); ++i)
            if (acc.isValueOn(k.ijk[i]))
                acc.setValueOnly(k.ijk[i],
                                 float(acc.getValue(k.ijk[i]) * std::exp(-dt * p.wPoint * k.w[i])));
    }
    static double rate(const PointKernel &k) {
        double r = k.c;
        for (float w : k.w) r = std::max(r, double(w));
        return r;
    }
};

/// Zhao's distance potential (8), flow (15): wZ (grad d . grad phi +
/// d kappa|grad phi|) in the bulk speed (bulkSpeed), its energy the bulk's
/// sum; nothing on the supports.
struct ZhaoTerm {
    static constexpr int kId = POINT_ZHAO;
    static constexpr bool kSupport = false;
    template <typename Acc>
    static void energy(const Acc &, const PointKernel &, const StepParams &, double, double &) {}
    template <typename Acc>
    static void speed(const Acc &, const PointKernel &, const StepParams &, std::vector<float> &) {}
    template <typename Acc>
    static void update(Acc &, const PointKernel &, const StepParams &, double, double) {}
    static double rate(const PointKernel &) { return 0.0; }
};

/// Calls f(Term{}) for p.pointTerm: the point terms' registry.
template <typename F> auto withPointTerm(int pointTerm, F &&f) {
    switch (pointTerm) {
    case POINT_SAMPLE: return f(SampleTerm{});
    case POINT_PAPER: return f(PaperTerm{});
    case POINT_ZHAO: return f(ZhaoTerm{});
    default: return f(KernelTerm{});
    }
}

} // namespace terms
} // namespace nb
} // namespace vsi
