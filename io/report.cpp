// vsi_result_write_report: the JSON report (schema: docs/report.md).
//
// A small writer with escaping (no dependency): non-finite numbers become
// null, numbers are written with the fewest digits that read back exactly,
// strings are escaped and invalid UTF-8 is replaced by U+FFFD. extra_json is
// checked by a strict JSON parser (it must be one object) and embedded as "run".
#include "error.hpp"
#include "internal.hpp"
#include "io_internal.hpp"

#include <openvdb/version.h>

#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>

namespace vsi {
namespace {

class JsonWriter {
public:
    std::string out;

    void beginObject(bool inlined = false) { open('{', inlined); }
    void endObject() { close('}'); }
    void beginArray(bool inlined = false) { open('[', inlined); }
    void endArray() { close(']'); }
    void key(const char *k) {
        separate();
        string(k);
        out += ": ";
        afterKey_ = true;
    }
    void value(const std::string &s) {
        separate();
        string(s);
    }
    void value(const char *s) {
        separate();
        string(s ? s : "");
    }
    void value(double v) {
        separate();
        number(v);
    }
    void integer(long long v) {
        separate();
        out += std::to_string(v);
    }
    void boolean(bool b) {
        separate();
        out += b ? "true" : "false";
    }
    void null() {
        separate();
        out += "null";
    }
    void raw(const std::string &json) {
        separate();
        out += json;
    }
    void vec3(const double v[3]) {
        beginArray(true);
        for (int k = 0; k < 3; ++k) value(v[k]);
        endArray();
    }
    void vec3(const Vec3 &v) {
        const double a[3] = {v.x(), v.y(), v.z()};
        vec3(a);
    }

private:
    struct Level {
        bool first, inlined;
    };
    std::vector<Level> stack_;
    bool afterKey_ = false;

    bool inlined() const { return !stack_.empty() && stack_.back().inlined; }
    void newline() {
        out += '\n';
        out.append(2 * stack_.size(), ' ');
    }
    void separate() {
        if (afterKey_) {
            afterKey_ = false;
            return;
        }
        if (stack_.empty()) return;
        if (!stack_.back().first) out += inlined() ? ", " : ",";
        if (!inlined()) newline();
        stack_.back().first = false;
    }
    void open(char c, bool in) {
        separate();
        out += c;
        stack_.push_back(Level{true, in || inlined()});
    }
    void close(char c) {
        const Level l = stack_.back();
        stack_.pop_back();
        if (!l.first && !l.inlined) newline();
        out += c;
    }
    void number(double v) {
        if (!std::isfinite(v)) {
            out += "null";
            return;
        }
        char buf[40];
        for (int prec = 15; prec <= 17; ++prec) {
            std::snprintf(buf, sizeof(buf), "%.*g", prec, v);
            if (std::strtod(buf, nullptr) == v) break;
        }
        out += buf;
    }
    // Length of the valid UTF-8 sequence at s[i], 0 if invalid.
    static size_t utf8Length(const std::string &s, size_t i) {
        const unsigned char c = static_cast<unsigned char>(s[i]);
        size_t n;
        unsigned min;
        unsigned cp;
        if (c < 0x80) return 1;
        if ((c & 0xE0) == 0xC0) {
            n = 2;
            cp = c & 0x1F;
            min = 0x80;
        } else if ((c & 0xF0) == 0xE0) {
            n = 3;
            cp = c & 0x0F;
            min = 0x800;
        } else if ((c & 0xF8) == 0xF0) {
            n = 4;
            cp = c & 0x07;
            min = 0x10000;
        } else
            return 0;
        if (i + n > s.size()) return 0;
        for (size_t k = 1; k < n; ++k) {
            const unsigned char d = static_cast<unsigned char>(s[i + k]);
            if ((d & 0xC0) != 0x80) return 0;
            cp = (cp << 6) | (d & 0x3F);
        }
        if (cp < min || cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF)) return 0;
        return n;
    }
    void string(const std::string &s) {
        out += '"';
        for (size_t i = 0; i < s.size();) {
            const unsigned char c = static_cast<unsigned char>(s[i]);
            switch (c) {
            case '"':
                out += "\\\"";
                ++i;
                continue;
            case '\\':
                out += "\\\\";
                ++i;
                continue;
            case '\b':
                out += "\\b";
                ++i;
                continue;
            case '\f':
                out += "\\f";
                ++i;
                continue;
            case '\n':
                out += "\\n";
                ++i;
                continue;
            case '\r':
                out += "\\r";
                ++i;
                continue;
            case '\t':
                out += "\\t";
                ++i;
                continue;
            default: break;
            }
            if (c < 0x20) {
                char buf[8];
                std::snprintf(buf, sizeof(buf), "\\u%04x", c);
                out += buf;
                ++i;
                continue;
            }
            const size_t n = utf8Length(s, i);
            if (n == 0) {
                out += "\\ufffd";
                ++i;
            } else {
                out.append(s, i, n);
                i += n;
            }
        }
        out += '"';
    }
};

// A strict RFC 8259 syntax check (no extensions), with a nesting limit.
class JsonChecker {
public:
    explicit JsonChecker(const std::string &s) : s_(s) {}
    // True if s is exactly one JSON object (surrounding whitespace allowed).
    bool object(std::string &err) {
        ws();
        if (peek() != '{') return fail(err, "it does not start with '{'");
        if (!value(0)) return fail(err, what_);
        ws();
        if (i_ != s_.size()) return fail(err, "unexpected text after the object");
        return true;
    }
    size_t offset() const { return i_; }

private:
    const std::string &s_;
    size_t i_ = 0;
    std::string what_;

    bool fail(std::string &err, const std::string &m) {
        err = m + " (at offset " + std::to_string(i_) + ")";
        return false;
    }
    bool bad(const char *m) {
        what_ = m;
        return false;
    }
    char peek() const { return i_ < s_.size() ? s_[i_] : '\0'; }
    void ws() {
        while (i_ < s_.size() &&
               (s_[i_] == ' ' || s_[i_] == '\t' || s_[i_] == '\n' || s_[i_] == '\r'))
            ++i_;
    }
    bool literal(const char *w) {
        const size_t n = std::strlen(w);
        if (s_.compare(i_, n, w) != 0) return bad("invalid literal");
        i_ += n;
        return true;
    }
    bool digits() {
        if (!std::isdigit(static_cast<unsigned char>(peek()))) return bad("a digit expected");
        while (std::isdigit(static_cast<unsigned char>(peek()))) ++i_;
        return true;
    }
    bool number() {
        if (peek() == '-') ++i_;
        if (peek() == '0')
            ++i_;
        else if (!digits())
            return false;
        if (peek() == '.') {
            ++i_;
            if (!digits()) return false;
        }
        if (peek() == 'e' || peek() == 'E') {
            ++i_;
            if (peek() == '+' || peek() == '-') ++i_;
            if (!digits()) return false;
        }
        return true;
    }
    bool string() {
        ++i_; // opening quote
        while (i_ < s_.size()) {
            const unsigned char c = static_cast<unsigned char>(s_[i_]);
            if (c == '"') {
                ++i_;
                return true;
            }
            if (c < 0x20) return bad("a control character inside a string");
            if (c == '\\') {
                ++i_;
                const char e = peek();
                if (e == 'u') {
                    for (int k = 0; k < 4; ++k) {
                        ++i_;
                        if (!std::isxdigit(static_cast<unsigned char>(peek())))
                            return bad("a bad \\u escape");
                    }
                } else if (!std::strchr("\"\\/bfnrt", e) || e == '\0') {
                    return bad("a bad escape");
                }
            }
            ++i_;
        }
        return bad("an unterminated string");
    }
    bool value(int depth) {
        if (depth > 256) return bad("nesting deeper than 256");
        ws();
        const char c = peek();
        if (c == '{') {
            ++i_;
            ws();
            if (peek() == '}') {
                ++i_;
                return true;
            }
            for (;;) {
                ws();
                if (peek() != '"') return bad("a member name (string) expected");
                if (!string()) return false;
                ws();
                if (peek() != ':') return bad("':' expected");
                ++i_;
                if (!value(depth + 1)) return false;
                ws();
                if (peek() == ',') {
                    ++i_;
                    continue;
                }
                if (peek() == '}') {
                    ++i_;
                    return true;
                }
                return bad("',' or '}' expected");
            }
        }
        if (c == '[') {
            ++i_;
            ws();
            if (peek() == ']') {
                ++i_;
                return true;
            }
            for (;;) {
                if (!value(depth + 1)) return false;
                ws();
                if (peek() == ',') {
                    ++i_;
                    continue;
                }
                if (peek() == ']') {
                    ++i_;
                    return true;
                }
                return bad("',' or ']' expected");
            }
        }
        if (c == '"') return string();
        if (c == 't') return literal("true");
        if (c == 'f') return literal("false");
        if (c == 'n') return literal("null");
        if (c == '-' || std::isdigit(static_cast<unsigned char>(c))) return number();
        return bad("a value expected");
    }
};

std::string trim(const std::string &s) {
    const char *ws = " \t\n\r";
    const size_t a = s.find_first_not_of(ws);
    if (a == std::string::npos) return "";
    const size_t b = s.find_last_not_of(ws);
    return s.substr(a, b - a + 1);
}

// The thread count changes how the solve runs, not its result (the grid is
// the same bit for bit): it is written only with VSI_WRITE_TIMINGS.
void writeParameters(JsonWriter &j, const Params &p, bool timings) {
    j.key("parameters");
    j.beginObject();
    for (int k = 0; k < VSI_PARAM_COUNT_; ++k) {
        if (k == VSI_PARAM_THREADS && !timings) continue;
        const ParamSpec &spec = paramSpec(vsi_param(k));
        const double v = p[vsi_param(k)];
        j.key(spec.name);
        if (spec.integer && std::isfinite(v) && std::fabs(v) < 9e15)
            j.integer(std::llround(v));
        else
            j.value(v);
    }
    j.endObject();
}

void writeConstraints(JsonWriter &j, const std::vector<Constraint> &cs) {
    j.key("inputs");
    j.beginObject();
    j.key("constraints");
    j.beginArray();
    for (size_t i = 0; i < cs.size(); ++i) {
        const Constraint &c = cs[i];
        j.beginObject(true);
        j.key("index");
        j.integer((long long)i);
        j.key("kind");
        j.value(nameOrUnknown(vsi_constraint_kind_name(c.kind)));
        if (c.kind == VSI_POINT) {
            j.key("position");
            j.vec3(c.position);
        } else {
            j.key("origin");
            j.vec3(c.position);
            j.key("direction");
            j.vec3(c.direction);
            j.key("normal");
            j.vec3(c.normal);
            if (c.kind == VSI_SPECULAR) {
                j.key("light");
                j.vec3(c.raw);
            } else if (c.kind == VSI_CONTOUR) {
                j.key("tangent");
                j.vec3(c.raw);
            }
        }
        j.endObject();
    }
    j.endArray();
    j.endObject();
}

void writeGrid(JsonWriter &j, const vsi_result_s &r) {
    const vsi_summary &s = r.summary;
    j.key("grid");
    j.beginObject();
    j.key("voxel_size");
    j.value(r.grid ? r.grid->voxelSize()[0] : s.voxel_size);
    j.key("domain_min");
    j.vec3(s.domain_min);
    j.key("domain_max");
    j.vec3(s.domain_max);
    j.key("active_voxels");
    j.integer((long long)(r.grid ? r.grid->activeVoxelCount() : s.active_voxels));
    j.key("grid_bytes");
    j.integer((long long)(r.grid ? r.grid->memUsage() : s.grid_bytes));
    if (r.grid) {
        const openvdb::CoordBBox b = r.grid->evalActiveVoxelBoundingBox();
        j.key("index_min");
        if (b.empty())
            j.null();
        else {
            const double v[3] = {double(b.min().x()), double(b.min().y()), double(b.min().z())};
            j.vec3(v);
        }
        j.key("index_max");
        if (b.empty())
            j.null();
        else {
            const double v[3] = {double(b.max().x()), double(b.max().y()), double(b.max().z())};
            j.vec3(v);
        }
        j.key("background");
        j.value(double(r.grid->background()));
    }
    j.endObject();
}

void writeSummary(JsonWriter &j, const vsi_summary &s, bool timings) {
    j.key("summary");
    j.beginObject();
    j.key("stop_reason");
    j.value(vsi_stop_reason_string(s.stop_reason));
    j.key("converged");
    j.boolean(s.converged != 0);
    j.key("iterations");
    j.integer(s.iterations);
    j.key("init_iterations");
    j.integer(s.init_iterations);
    j.key("coarse_levels");
    j.integer(s.coarse_levels);
    j.key("coarse_iterations");
    j.integer(s.coarse_iterations);
    j.key("init_used");
    j.value(nameOrUnknown(vsi_init_name(s.init_used)));
    j.key("smoothing_used");
    j.value(nameOrUnknown(vsi_smoothing_name(s.smoothing_used)));
    j.key("e_total");
    j.value(s.e_total);
    j.key("e_normal");
    j.value(s.e_normal);
    j.key("e_point");
    j.value(s.e_point);
    j.key("area");
    j.value(s.area);
    j.key("volume");
    j.value(s.volume);
    j.key("max_point_residual_voxels");
    j.value(s.max_point_residual_voxels);
    j.key("mean_angle_deg");
    j.value(s.mean_angle_deg);
    j.key("max_angle_deg");
    j.value(s.max_angle_deg);
    j.key("rays_hit");
    j.integer(s.rays_hit);
    j.key("rays_total");
    j.integer(s.rays_total);
    if (timings) { // wall-clock: they differ from run to run
        j.key("seconds_init");
        j.value(s.seconds_init);
        j.key("seconds_flow");
        j.value(s.seconds_flow);
    }
    j.key("fault");
    const size_t n = strnlen(s.fault, sizeof(s.fault));
    if (n)
        j.value(std::string(s.fault, n));
    else
        j.null();
    if (s.fault_code !=
        VSI_FAULT_NONE) { // only after a fault: the reports of good runs stay as they were
        j.key("fault_code");
        j.value(vsi_fault_name(s.fault_code));
    }
    j.endObject();
}

void writeEnergies(JsonWriter &j, const std::vector<vsi_energy_record> &es) {
    j.key("energies");
    j.beginArray();
    for (const vsi_energy_record &e : es) {
        j.beginObject(true);
        j.key("iteration");
        j.integer(e.iteration);
        j.key("time");
        j.value(e.time);
        j.key("e_total");
        j.value(e.e_total);
        j.key("e_normal");
        j.value(e.e_normal);
        j.key("e_point");
        j.value(e.e_point);
        j.key("area");
        j.value(e.area);
        j.key("volume");
        j.value(e.volume);
        j.key("max_speed");
        j.value(e.max_speed);
        j.key("mean_speed");
        j.value(e.mean_speed);
        j.key("rays_hit");
        j.integer(e.rays_hit);
        j.endObject();
    }
    j.endArray();
}

void writeResiduals(JsonWriter &j, const std::vector<vsi_residual> &rs) {
    j.key("residuals");
    j.beginArray();
    for (size_t i = 0; i < rs.size(); ++i) {
        const vsi_residual &r = rs[i];
        j.beginObject(true);
        j.key("index");
        j.integer((long long)i);
        j.key("kind");
        j.value(nameOrUnknown(vsi_constraint_kind_name(r.kind)));
        if (r.kind == VSI_POINT) {
            j.key("phi_voxels");
            j.value(r.phi_voxels);
        } else {
            j.key("hit");
            j.boolean(r.hit != 0);
            j.key("hit_position");
            if (r.hit)
                j.vec3(r.hit_position);
            else
                j.null();
            j.key("depth");
            if (r.hit)
                j.value(r.depth);
            else
                j.null();
            j.key("angle_deg");
            if (r.hit)
                j.value(r.angle_deg);
            else
                j.null();
            j.key("surface_normal");
            if (r.hit)
                j.vec3(r.surface_normal);
            else
                j.null();
        }
        j.endObject();
    }
    j.endArray();
}

} // namespace
} // namespace vsi

using namespace vsi;

extern "C" vsi_status vsi_result_write_report(const vsi_result *r, const char *path,
                                              const char *extra_json) {
    return vsi_result_write_report_ex(r, path, extra_json, VSI_WRITE_TIMINGS);
}

extern "C" vsi_status vsi_result_write_report_ex(const vsi_result *r, const char *path,
                                                 const char *extra_json, unsigned flags) {
    const bool timings = (flags & VSI_WRITE_TIMINGS) != 0;
    return guarded("vsi_result_write_report", [&]() -> vsi_status {
        if (!r)
            return setError(VSI_ERR_INVALID_ARGUMENT, "vsi_result_write_report: result is NULL");
        if (!path)
            return setError(VSI_ERR_INVALID_ARGUMENT, "vsi_result_write_report: path is NULL");
        std::string run;
        if (extra_json) {
            run = trim(extra_json);
            std::string err;
            JsonChecker check(run);
            if (!check.object(err))
                return setError(VSI_ERR_INVALID_ARGUMENT,
                                "vsi_result_write_report: extra_json is not a JSON object: " + err);
        }
        JsonWriter j;
        j.beginObject();
        j.key("vsi_version");
        j.value(VSI_VERSION_STRING);
        j.key("openvdb_version");
        j.value(OPENVDB_LIBRARY_VERSION_STRING);
        j.key("openvdb_file_version");
        j.integer(openvdb::OPENVDB_FILE_VERSION);
        writeParameters(j, r->params, timings);
        writeConstraints(j, r->constraints);
        writeGrid(j, *r);
        writeSummary(j, r->summary, timings);
        writeEnergies(j, r->energies);
        writeResiduals(j, r->residuals);
        if (extra_json) {
            j.key("run");
            j.raw(run);
        }
        j.endObject();
        j.out += '\n';
        return writeThroughTemp(path, [&](const std::string &tmp) -> std::string {
            std::FILE *f = std::fopen(tmp.c_str(), "wb");
            if (!f) return std::strerror(errno);
            const size_t n = std::fwrite(j.out.data(), 1, j.out.size(), f);
            const int e = errno;
            const bool bad = n != j.out.size() || std::ferror(f);
            if (std::fclose(f) != 0 || bad) return std::strerror(bad ? e : errno);
            return "";
        });
    });
}
