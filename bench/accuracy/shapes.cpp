// Analytic ground-truth shapes (see shapes.hpp).
#include "shapes.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <vector>

namespace vsi_acc {
namespace {

constexpr double kPi = 3.14159265358979323846;

std::string fmt(const char *kind, std::initializer_list<double> v) {
    std::string s = kind;
    char b[40];
    for (double x : v) {
        std::snprintf(b, sizeof b, " %.17g", x);
        s += b;
    }
    return s;
}

// Roots of a t^2 + b t + c = 0 in ascending order; false if none is real.
bool quadratic(double a, double b, double c, double &t0, double &t1) {
    if (a == 0) return false;
    const double disc = b * b - 4 * a * c;
    if (disc < 0) return false;
    const double q = -0.5 * (b + std::copysign(std::sqrt(disc), b));
    if (q == 0) {
        t0 = t1 = 0;
        return true;
    }
    t0 = q / a;
    t1 = c / q;
    if (t0 > t1) std::swap(t0, t1);
    return true;
}

// Value of the polynomial c[0] + c[1] s + ... at s (Horner).
double poly(const std::vector<double> &c, double s) {
    double v = 0;
    for (size_t i = c.size(); i-- > 0;) v = v * s + c[i];
    return v;
}

// The sorted points in [lo, hi] where the polynomial changes sign,
// isolated between the roots of its derivative (recursively) and refined by
// bisection to the last bit.
void signChanges(const std::vector<double> &c, double lo, double hi, std::vector<double> &out) {
    std::vector<double> knots{lo};
    if (c.size() > 2) {
        std::vector<double> d(c.size() - 1);
        for (size_t i = 1; i < c.size(); ++i) d[i - 1] = double(i) * c[i];
        signChanges(d, lo, hi, knots);
    }
    knots.push_back(hi);
    std::vector<double> roots;
    for (size_t i = 0; i + 1 < knots.size(); ++i) {
        double a = knots[i], b = knots[i + 1];
        const double fa = poly(c, a), fb = poly(c, b);
        if (!((fa < 0 && fb > 0) || (fa > 0 && fb < 0))) continue;
        for (int k = 0; k < 200; ++k) {
            const double m = 0.5 * (a + b);
            if (m == a || m == b) break;
            ((poly(c, m) < 0) == (fa < 0) ? a : b) = m;
        }
        roots.push_back(0.5 * (a + b));
    }
    out.insert(out.end(), roots.begin(), roots.end());
}

bool firstSignChange(const std::vector<double> &c, double lo, double hi, double &s) {
    std::vector<double> r;
    signChanges(c, lo, hi, r);
    if (r.empty()) return false;
    s = *std::min_element(r.begin(), r.end());
    return true;
}

// ---- Eberly, "Distance from a point to an ellipse, an ellipsoid, or a
// hyperellipsoid" (Geometric Tools, 2013): robust bisection on the root of
// the closest-point equation. Axes e0 >= e1 (>= e2) > 0, query y >= 0.
double robustLength(double a, double b, double c = 0) {
    const double m = std::max(std::fabs(a), std::max(std::fabs(b), std::fabs(c)));
    if (m == 0) return 0;
    a /= m;
    b /= m;
    c /= m;
    return m * std::sqrt(a * a + b * b + c * c);
}

double rootEllipse(double r0, double z0, double z1, double g) {
    const double n0 = r0 * z0;
    double s0 = z1 - 1, s1 = g < 0 ? 0 : robustLength(n0, z1) - 1, s = 0;
    for (int i = 0; i < 2200; ++i) {
        s = 0.5 * (s0 + s1);
        if (s == s0 || s == s1) break;
        const double a = n0 / (s + r0), b = z1 / (s + 1);
        g = a * a + b * b - 1;
        if (g > 0) s0 = s;
        else if (g < 0) s1 = s;
        else break;
    }
    return s;
}

double distEllipse(double e0, double e1, double y0, double y1, double &x0, double &x1) {
    if (y1 > 0) {
        if (y0 > 0) {
            const double z0 = y0 / e0, z1 = y1 / e1, g = z0 * z0 + z1 * z1 - 1;
            if (g != 0) {
                const double r0 = (e0 / e1) * (e0 / e1);
                const double s = rootEllipse(r0, z0, z1, g);
                x0 = r0 * y0 / (s + r0);
                x1 = y1 / (s + 1);
                return std::hypot(x0 - y0, x1 - y1);
            }
            x0 = y0;
            x1 = y1;
            return 0;
        }
        x0 = 0;
        x1 = e1;
        return std::fabs(y1 - e1);
    }
    const double numer0 = e0 * y0, denom0 = e0 * e0 - e1 * e1;
    if (numer0 < denom0) {
        const double xde0 = numer0 / denom0;
        x0 = e0 * xde0;
        x1 = e1 * std::sqrt(std::max(0.0, 1 - xde0 * xde0));
        return std::hypot(x0 - y0, x1);
    }
    x0 = e0;
    x1 = 0;
    return std::fabs(y0 - e0);
}

double rootEllipsoid(double r0, double r1, double z0, double z1, double z2, double g) {
    const double n0 = r0 * z0, n1 = r1 * z1;
    double s0 = z2 - 1, s1 = g < 0 ? 0 : robustLength(n0, n1, z2) - 1, s = 0;
    for (int i = 0; i < 2200; ++i) {
        s = 0.5 * (s0 + s1);
        if (s == s0 || s == s1) break;
        const double a = n0 / (s + r0), b = n1 / (s + r1), c = z2 / (s + 1);
        g = a * a + b * b + c * c - 1;
        if (g > 0) s0 = s;
        else if (g < 0) s1 = s;
        else break;
    }
    return s;
}

void closestEllipsoid(const double e[3], const double y[3], double x[3]) {
    const double e0 = e[0], e1 = e[1], e2 = e[2];
    const double y0 = y[0], y1 = y[1], y2 = y[2];
    double &x0 = x[0], &x1 = x[1], &x2 = x[2];
    if (y2 > 0) {
        if (y1 > 0) {
            if (y0 > 0) {
                const double z0 = y0 / e0, z1 = y1 / e1, z2 = y2 / e2;
                const double g = z0 * z0 + z1 * z1 + z2 * z2 - 1;
                if (g != 0) {
                    const double r0 = (e0 / e2) * (e0 / e2), r1 = (e1 / e2) * (e1 / e2);
                    const double s = rootEllipsoid(r0, r1, z0, z1, z2, g);
                    x0 = r0 * y0 / (s + r0);
                    x1 = r1 * y1 / (s + r1);
                    x2 = y2 / (s + 1);
                } else {
                    x0 = y0;
                    x1 = y1;
                    x2 = y2;
                }
            } else {
                x0 = 0;
                distEllipse(e1, e2, y1, y2, x1, x2);
            }
        } else if (y0 > 0) {
            x1 = 0;
            distEllipse(e0, e2, y0, y2, x0, x2);
        } else {
            x0 = 0;
            x1 = 0;
            x2 = e2;
        }
        return;
    }
    const double denom0 = e0 * e0 - e2 * e2, denom1 = e1 * e1 - e2 * e2;
    const double numer0 = e0 * y0, numer1 = e1 * y1;
    if (numer0 < denom0 && numer1 < denom1) {
        const double xde0 = numer0 / denom0, xde1 = numer1 / denom1;
        const double discr = 1 - xde0 * xde0 - xde1 * xde1;
        if (discr > 0) {
            x0 = e0 * xde0;
            x1 = e1 * xde1;
            x2 = e2 * std::sqrt(discr);
            return;
        }
    }
    x2 = 0;
    distEllipse(e0, e1, y0, y1, x0, x1);
}

// ---- the shapes ---------------------------------------------------------------

class Sphere final : public Shape {
public:
    Sphere(const V3 &c, double R) : c_(c), R_(R) {}
    std::string record() const override { return fmt("sphere", {c_[0], c_[1], c_[2], R_}); }
    std::string kind() const override { return "sphere"; }
    double sdf(const V3 &x) const override { return (x - c_).length() - R_; }
    V3 closest(const V3 &x) const override {
        V3 d = x - c_;
        const double l = d.length();
        return l > 0 ? c_ + d * (R_ / l) : c_ + V3(R_, 0, 0);
    }
    V3 normal(const V3 &x) const override { return (closest(x) - c_) / R_; }
    bool intersect(const V3 &o, const V3 &d, double tmin, double &t) const override {
        const V3 p = o - c_;
        double t0, t1;
        if (!quadratic(d.dot(d), 2 * d.dot(p), p.dot(p) - R_ * R_, t0, t1)) return false;
        if (t0 > tmin) return t = t0, true;
        if (t1 > tmin) return t = t1, true;
        return false;
    }
    void bounds(V3 &lo, V3 &hi) const override {
        lo = c_ - V3(R_);
        hi = c_ + V3(R_);
    }
    V3 core(const V3 &) const override { return c_; }
    V3 param(double u, double v, V3 *xu, V3 *xv) const override {
        const double th = kPi * u, ph = 2 * kPi * v;
        const double st = std::sin(th), ct = std::cos(th), sp = std::sin(ph), cp = std::cos(ph);
        if (xu) *xu = kPi * R_ * V3(ct * cp, ct * sp, -st);
        if (xv) *xv = 2 * kPi * R_ * V3(-st * sp, st * cp, 0);
        return c_ + R_ * V3(st * cp, st * sp, ct);
    }

private:
    V3 c_;
    double R_;
};

class Ellipsoid final : public Shape {
public:
    Ellipsoid(const V3 &c, const V3 &e) : c_(c), e_(e) {}
    std::string record() const override {
        return fmt("ellipsoid", {c_[0], c_[1], c_[2], e_[0], e_[1], e_[2]});
    }
    std::string kind() const override { return "ellipsoid"; }
    double sdf(const V3 &x) const override {
        const V3 p = x - c_;
        const double d = (closest(x) - x).length();
        const double q = (p[0] / e_[0]) * (p[0] / e_[0]) + (p[1] / e_[1]) * (p[1] / e_[1]) +
                         (p[2] / e_[2]) * (p[2] / e_[2]);
        return q < 1 ? -d : d;
    }
    V3 closest(const V3 &x) const override {
        const V3 p = x - c_;
        int ord[3] = {0, 1, 2};
        std::sort(ord, ord + 3, [this](int a, int b) { return e_[a] > e_[b]; });
        double e[3], y[3], r[3];
        for (int k = 0; k < 3; ++k) {
            e[k] = e_[ord[k]];
            y[k] = std::fabs(p[ord[k]]);
        }
        closestEllipsoid(e, y, r);
        V3 q;
        for (int k = 0; k < 3; ++k) q[ord[k]] = std::copysign(r[k], p[ord[k]]);
        return c_ + q;
    }
    V3 normal(const V3 &x) const override {
        const V3 q = closest(x) - c_;
        V3 g(q[0] / (e_[0] * e_[0]), q[1] / (e_[1] * e_[1]), q[2] / (e_[2] * e_[2]));
        return g.unitSafe();
    }
    bool intersect(const V3 &o, const V3 &d, double tmin, double &t) const override {
        const V3 p((o[0] - c_[0]) / e_[0], (o[1] - c_[1]) / e_[1], (o[2] - c_[2]) / e_[2]);
        const V3 q(d[0] / e_[0], d[1] / e_[1], d[2] / e_[2]);
        double t0, t1;
        if (!quadratic(q.dot(q), 2 * q.dot(p), p.dot(p) - 1, t0, t1)) return false;
        if (t0 > tmin) return t = t0, true;
        if (t1 > tmin) return t = t1, true;
        return false;
    }
    void bounds(V3 &lo, V3 &hi) const override {
        lo = c_ - e_;
        hi = c_ + e_;
    }
    V3 core(const V3 &) const override { return c_; }
    V3 param(double u, double v, V3 *xu, V3 *xv) const override {
        const double th = kPi * u, ph = 2 * kPi * v;
        const double st = std::sin(th), ct = std::cos(th), sp = std::sin(ph), cp = std::cos(ph);
        if (xu) *xu = kPi * V3(e_[0] * ct * cp, e_[1] * ct * sp, -e_[2] * st);
        if (xv) *xv = 2 * kPi * V3(-e_[0] * st * sp, e_[1] * st * cp, 0);
        return c_ + V3(e_[0] * st * cp, e_[1] * st * sp, e_[2] * ct);
    }

private:
    V3 c_, e_;
};

class CylPatch final : public Shape {
public:
    CylPatch(const V3 &c, double R, double hx, double hy)
        : c_(c), R_(R), hx_(hx), hy_(hy), thm_(std::asin(hx / R)) {}
    std::string record() const override {
        return fmt("cylpatch", {c_[0], c_[1], c_[2], R_, hx_, hy_});
    }
    std::string kind() const override { return "cylpatch"; }
    bool closed() const override { return false; }
    double sdf(const V3 &x) const override { return std::hypot(x[0] - c_[0], x[2] - c_[2]) - R_; }
    V3 closest(const V3 &x) const override {
        const double dx = x[0] - c_[0], dz = x[2] - c_[2], l = std::hypot(dx, dz);
        if (l == 0) return V3(c_[0], x[1], c_[2] + R_);
        return V3(c_[0] + dx * R_ / l, x[1], c_[2] + dz * R_ / l);
    }
    V3 normal(const V3 &x) const override {
        const V3 q = closest(x);
        return V3((q[0] - c_[0]) / R_, 0, (q[2] - c_[2]) / R_);
    }
    bool inPatch(const V3 &x) const override {
        return std::fabs(x[0] - c_[0]) <= hx_ && std::fabs(x[1] - c_[1]) <= hy_ && x[2] > c_[2];
    }
    bool intersect(const V3 &o, const V3 &d, double tmin, double &t) const override {
        const double px = o[0] - c_[0], pz = o[2] - c_[2];
        double t0, t1;
        if (!quadratic(d[0] * d[0] + d[2] * d[2], 2 * (d[0] * px + d[2] * pz),
                       px * px + pz * pz - R_ * R_, t0, t1))
            return false;
        for (double s : {t0, t1})
            if (s > tmin && inPatch(o + s * d)) return t = s, true;
        return false;
    }
    void bounds(V3 &lo, V3 &hi) const override {
        lo = V3(c_[0] - hx_, c_[1] - hy_, c_[2] + std::sqrt(R_ * R_ - hx_ * hx_));
        hi = V3(c_[0] + hx_, c_[1] + hy_, c_[2] + R_);
    }
    V3 core(const V3 &x) const override { return V3(c_[0], x[1], c_[2]); }
    V3 param(double u, double v, V3 *xu, V3 *xv) const override {
        const double th = -thm_ + 2 * thm_ * u, y = c_[1] - hy_ + 2 * hy_ * v;
        if (xu) *xu = 2 * thm_ * R_ * V3(std::cos(th), 0, -std::sin(th));
        if (xv) *xv = V3(0, 2 * hy_, 0);
        return V3(c_[0] + R_ * std::sin(th), y, c_[2] + R_ * std::cos(th));
    }
    bool periodicV() const override { return false; }

private:
    V3 c_;
    double R_, hx_, hy_, thm_;
};

class Torus final : public Shape {
public:
    Torus(const V3 &c, double R, double r) : c_(c), R_(R), r_(r) {}
    std::string record() const override { return fmt("torus", {c_[0], c_[1], c_[2], R_, r_}); }
    std::string kind() const override { return "torus"; }
    V3 core(const V3 &x) const override {
        const double px = x[0] - c_[0], py = x[1] - c_[1], l = std::hypot(px, py);
        if (l == 0) return c_ + V3(R_, 0, 0);
        return c_ + V3(px * R_ / l, py * R_ / l, 0);
    }
    double sdf(const V3 &x) const override { return (x - core(x)).length() - r_; }
    V3 closest(const V3 &x) const override {
        const V3 q = core(x);
        V3 d = x - q;
        const double l = d.length();
        if (l == 0) {
            d = q - c_;
            d[2] = 0;
            d.normalize();
        } else {
            d /= l;
        }
        return q + r_ * d;
    }
    V3 normal(const V3 &x) const override {
        const V3 p = closest(x);
        return (p - core(p)) / r_;
    }
    bool intersect(const V3 &o, const V3 &d, double tmin, double &t) const override {
        // Along the unit ray x = p + s u (p relative to the centre) the
        // torus's implicit function (|x|^2 + R^2 - r^2)^2 - 4 R^2 (x^2 + y^2)
        // is a quartic in s; its first sign change after tmin, inside the
        // bounding sphere, is the first crossing (a tangent touch is not).
        const double dl = d.length();
        const V3 u = d / dl, p = o - c_;
        const double Rb = R_ + r_;
        double a0, a1;
        if (!quadratic(1.0, 2 * u.dot(p), p.dot(p) - Rb * Rb, a0, a1)) return false;
        const double lo = std::max(tmin * dl, a0), hi = a1;
        if (!(lo < hi)) return false;
        const double b = 2 * u.dot(p), k = p.dot(p) + R_ * R_ - r_ * r_;
        const double A2 = u[0] * u[0] + u[1] * u[1], B2 = 2 * (u[0] * p[0] + u[1] * p[1]);
        const double C2 = p[0] * p[0] + p[1] * p[1], q = 4 * R_ * R_;
        // (s^2 + b s + k)^2 - q (A2 s^2 + B2 s + C2)
        const std::vector<double> c = {k * k - q * C2, 2 * b * k - q * B2, b * b + 2 * k - q * A2, 2 * b, 1.0};
        double s;
        if (!firstSignChange(c, lo, hi, s)) return false;
        t = s / dl;
        return t > tmin;
    }
    void bounds(V3 &lo, V3 &hi) const override {
        lo = c_ - V3(R_ + r_, R_ + r_, r_);
        hi = c_ + V3(R_ + r_, R_ + r_, r_);
    }
    V3 param(double u, double v, V3 *xu, V3 *xv) const override {
        const double ph = 2 * kPi * u, ps = 2 * kPi * v;
        const double cp = std::cos(ph), sp = std::sin(ph), cs = std::cos(ps), ss = std::sin(ps);
        const double w = R_ + r_ * cs;
        if (xu) *xu = 2 * kPi * V3(-w * sp, w * cp, 0);
        if (xv) *xv = 2 * kPi * V3(-r_ * ss * cp, -r_ * ss * sp, r_ * cs);
        return c_ + V3(w * cp, w * sp, r_ * ss);
    }
    bool periodicU() const override { return true; }

private:
    V3 c_;
    double R_, r_;
};

std::vector<double> numbers(const std::string &s, const std::string &what) {
    std::istringstream in(s);
    std::vector<double> v;
    std::string tok;
    while (in >> tok) {
        char *end = nullptr;
        const double x = std::strtod(tok.c_str(), &end);
        if (end == tok.c_str() || *end || !std::isfinite(x))
            throw std::runtime_error(what + ": '" + tok + "' is not a number");
        v.push_back(x);
    }
    return v;
}

} // namespace

double Shape::size() const {
    V3 lo, hi;
    bounds(lo, hi);
    const V3 e = hi - lo;
    return std::max(e[0], std::max(e[1], e[2]));
}

V3 Shape::centre() const {
    V3 lo, hi;
    bounds(lo, hi);
    return 0.5 * (lo + hi);
}

void tangentFrame(const V3 &n, V3 &t1, V3 &t2) {
    const V3 a = std::fabs(n[0]) < 0.6 ? V3(1, 0, 0) : (std::fabs(n[1]) < 0.6 ? V3(0, 1, 0) : V3(0, 0, 1));
    t1 = (a - a.dot(n) * n).unitSafe();
    t2 = n.cross(t1);
}

std::unique_ptr<Shape> parseShape(const std::string &spec) {
    std::string s = spec;
    for (char &ch : s)
        if (ch == ':' || ch == ',' || ch == '\t') ch = ' ';
    std::istringstream in(s);
    std::string kind;
    in >> kind;
    std::string rest;
    std::getline(in, rest);
    const std::vector<double> v = numbers(rest, "shape '" + spec + "'");
    auto need = [&](size_t n, const char *form) {
        if (v.size() != n)
            throw std::runtime_error("shape '" + spec + "': " + kind + " needs " + std::to_string(n) +
                                     " numbers (" + form + "), got " + std::to_string(v.size()));
    };
    auto positive = [&](double x, const char *name) {
        if (!(x > 0)) throw std::runtime_error("shape '" + spec + "': " + name + " must be > 0");
    };
    if (kind == "sphere") {
        need(4, "CX CY CZ R");
        positive(v[3], "R");
        return std::make_unique<Sphere>(V3(v[0], v[1], v[2]), v[3]);
    }
    if (kind == "ellipsoid") {
        need(6, "CX CY CZ A B C");
        positive(v[3], "A");
        positive(v[4], "B");
        positive(v[5], "C");
        return std::make_unique<Ellipsoid>(V3(v[0], v[1], v[2]), V3(v[3], v[4], v[5]));
    }
    if (kind == "cylpatch") {
        need(6, "CX CY CZ R HX HY");
        positive(v[3], "R");
        positive(v[4], "HX");
        positive(v[5], "HY");
        if (!(v[4] < v[3])) throw std::runtime_error("shape '" + spec + "': HX must be below R");
        return std::make_unique<CylPatch>(V3(v[0], v[1], v[2]), v[3], v[4], v[5]);
    }
    if (kind == "torus") {
        need(5, "CX CY CZ R r");
        positive(v[4], "r");
        if (!(v[3] > v[4])) throw std::runtime_error("shape '" + spec + "': R must exceed r");
        return std::make_unique<Torus>(V3(v[0], v[1], v[2]), v[3], v[4]);
    }
    throw std::runtime_error("shape '" + spec + "': unknown kind '" + kind +
                             "' (sphere, ellipsoid, cylpatch, torus)");
}

std::unique_ptr<Shape> readTruth(const std::string &path) {
    std::ifstream in(path);
    if (!in) throw std::runtime_error(path + ": cannot open");
    std::string line;
    std::unique_ptr<Shape> shape;
    int n = 0;
    while (std::getline(in, line)) {
        ++n;
        const size_t hash = line.find('#');
        if (hash != std::string::npos) line.resize(hash);
        if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
        if (shape) throw std::runtime_error(path + ":" + std::to_string(n) + ": a second shape record");
        try {
            shape = parseShape(line);
        } catch (const std::exception &e) {
            throw std::runtime_error(path + ":" + std::to_string(n) + ": " + e.what());
        }
    }
    if (!shape) throw std::runtime_error(path + ": no shape record");
    return shape;
}

} // namespace vsi_acc
