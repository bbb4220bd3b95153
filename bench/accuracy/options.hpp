// A small option table for the accuracy programs: every option is declared
// once (name, value placeholder, help, default), and --help, parsing and the
// "unknown option" / "given twice" / "needs a value" errors come from it. No
// prefix matching; values as the next argument or after '='.
#pragma once

#include <cstdio>
#include <cstdlib>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

namespace vsi_acc {

struct Option {
    const char *name;   // "--resolution"
    const char *alias;  // "-o" or nullptr
    const char *value;  // "N", or nullptr for a flag
    const char *help;
    bool repeatable = false;
};

class Options {
public:
    Options(std::string usage, std::vector<Option> table)
        : usage_(std::move(usage)), table_(std::move(table)) {}

    /// Parses argv; returns false (after printing help) for --help.
    /// Throws std::runtime_error for a bad command line.
    bool parse(int argc, char **argv) {
        for (int i = 1; i < argc; ++i) {
            std::string a = argv[i], v;
            if (a == "-h" || a == "--help") {
                help(stdout);
                return false;
            }
            const size_t eq = a.find('=');
            bool hasEq = false;
            if (a.rfind("--", 0) == 0 && eq != std::string::npos) {
                v = a.substr(eq + 1);
                a = a.substr(0, eq);
                hasEq = true;
            }
            const Option *o = find(a);
            if (!o) {
                if (a.size() > 1 && a[0] == '-') throw std::runtime_error("unknown option '" + a + "'");
                positional_.push_back(a);
                continue;
            }
            if (o->value) {
                if (!hasEq) {
                    if (i + 1 >= argc) throw std::runtime_error(std::string(o->name) + " needs a value (" + o->value + ")");
                    v = argv[++i];
                }
            } else if (hasEq) {
                throw std::runtime_error(std::string(o->name) + " takes no value");
            }
            auto &slot = values_[o->name];
            if (!slot.empty() && !o->repeatable)
                throw std::runtime_error(std::string(o->name) + " given twice");
            slot.push_back(v);
        }
        return true;
    }

    bool has(const char *name) const { return values_.count(name) != 0; }
    std::string get(const char *name, const std::string &def = "") const {
        auto it = values_.find(name);
        return it == values_.end() ? def : it->second.back();
    }
    std::vector<std::string> all(const char *name) const {
        auto it = values_.find(name);
        return it == values_.end() ? std::vector<std::string>() : it->second;
    }
    double number(const char *name, double def, double lo, double hi) const {
        if (!has(name)) return def;
        const std::string s = get(name);
        char *end = nullptr;
        const double x = std::strtod(s.c_str(), &end);
        if (s.empty() || *end || !(x >= lo && x <= hi))
            throw std::runtime_error(std::string(name) + " '" + s + "': expected a number in [" +
                                     fmtNum(lo) + ", " + fmtNum(hi) + "]");
        return x;
    }
    const std::vector<std::string> &positional() const { return positional_; }

    void help(std::FILE *f) const {
        std::fprintf(f, "%s\n\nOptions:\n", usage_.c_str());
        for (const Option &o : table_) {
            std::string left = o.alias ? std::string(o.alias) + ", " : "    ";
            left += o.name;
            if (o.value) left += std::string(" ") + o.value;
            std::fprintf(f, "  %-30s %s\n", left.c_str(), o.help);
        }
        std::fprintf(f, "  %-30s %s\n", "-h, --help", "print this help and exit");
    }

private:
    static std::string fmtNum(double x) {
        char b[32];
        std::snprintf(b, sizeof b, "%g", x);
        return b;
    }
    const Option *find(const std::string &a) const {
        for (const Option &o : table_)
            if (a == o.name || (o.alias && a == o.alias)) return &o;
        return nullptr;
    }
    std::string usage_;
    std::vector<Option> table_;
    std::map<std::string, std::vector<std::string>> values_;
    std::vector<std::string> positional_;
};

/// "1,2,3" (or spaces / colons) into n numbers; throws naming the option.
inline std::vector<double> parseList(const std::string &s, size_t n, const char *what) {
    std::vector<double> v;
    std::string tok;
    auto flush = [&] {
        if (tok.empty()) return;
        char *end = nullptr;
        const double x = std::strtod(tok.c_str(), &end);
        if (*end) throw std::runtime_error(std::string(what) + " '" + s + "': '" + tok + "' is not a number");
        v.push_back(x);
        tok.clear();
    };
    for (char c : s) {
        if (c == ',' || c == ' ' || c == ':') flush();
        else tok += c;
    }
    flush();
    if (n && v.size() != n)
        throw std::runtime_error(std::string(what) + " '" + s + "': expected " + std::to_string(n) + " numbers");
    return v;
}

} // namespace vsi_acc
