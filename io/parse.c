/*
 * parse.c — the constraint-file reader (vsi.h, "Constraint files", has the format).
 *
 * One pass, one line at a time, into a fixed buffer of VSI_PARSE_MAX_LINE
 * bytes: a file is read in 64 KiB chunks and a line longer than the buffer
 * is refused as soon as it overflows, so no input makes memory grow beyond
 * the records kept for the duplicate check. The first bad line stops the
 * parse with "NAME:LINE: what is wrong".
 */
#define _POSIX_C_SOURCE 200809L /* fileno, fstat */

#include "message.h"
#include "vsi.h"

#include <errno.h>
#include <locale.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

/* ---- messages ------------------------------------------------------------ */

/* A token as shown in a message: at most 40 bytes, cut on a UTF-8 character
 * boundary, "..." appended when cut. Tokens are validated text already. */
static const char *shown(const char *tok, char *buf, size_t buflen) {
    size_t n = strlen(tok), lim = 40;
    if (buflen < lim + 4) lim = buflen > 4 ? buflen - 4 : 0;
    if (n <= lim) {
        memcpy(buf, tok, n + 1);
        return buf;
    }
    size_t cut = lim;
    while (cut > 0 && ((unsigned char)tok[cut] & 0xC0) == 0x80) cut--;
    memcpy(buf, tok, cut);
    memcpy(buf + cut, "...", 4);
    return buf;
}

/* ---- numbers ------------------------------------------------------------- */

static int lower_eq(const char *s, const char *word) {
    for (; *word; s++, word++)
        if ((*s | 0x20) != *word) return 0;
    return *s == '\0';
}

static int is_digit(char c) { return c >= '0' && c <= '9'; }

/* [+-]? (D+ ('.' D*)? | '.' D+) ([eE] [+-]? D+)? — the decimal subset of strtod. */
static int decimal_syntax(const char *s) {
    if (*s == '+' || *s == '-') s++;
    int digits = 0;
    while (is_digit(*s)) s++, digits++;
    if (*s == '.') {
        s++;
        while (is_digit(*s)) s++, digits++;
    }
    if (digits == 0) return 0;
    if (*s == 'e' || *s == 'E') {
        s++;
        if (*s == '+' || *s == '-') s++;
        if (!is_digit(*s)) return 0;
        while (is_digit(*s)) s++;
    }
    return *s == '\0';
}

vsi_number_status vsi_parse_number(const char *token, double *out) {
    if (!token) return VSI_NUMBER_SYNTAX;
    const char *s = token;
    if (*s == '+' || *s == '-') s++;
    if (lower_eq(s, "inf") || lower_eq(s, "infinity") || lower_eq(s, "nan"))
        return VSI_NUMBER_NOT_FINITE;
    if ((s[0] | 0x20) == 'n' && (s[1] | 0x20) == 'a' && (s[2] | 0x20) == 'n' && s[3] == '(')
        return VSI_NUMBER_NOT_FINITE; /* nan(payload) */
    if (s[0] == '0' && (s[1] == 'x' || s[1] == 'X')) return VSI_NUMBER_NOT_DECIMAL;
    if (!decimal_syntax(token)) return VSI_NUMBER_SYNTAX;

    /* strtod reads the locale's decimal point: hand it that character. */
    const char *dp = localeconv()->decimal_point;
    char *copy = NULL;
    const char *text = token;
    if (dp && strcmp(dp, ".") != 0 && strchr(token, '.')) {
        size_t n = strlen(token), dpl = strlen(dp);
        copy = malloc(n + dpl + 1);
        if (!copy) return VSI_NUMBER_SYNTAX;
        char *w = copy;
        for (const char *r = token; *r; r++) {
            if (*r == '.') {
                memcpy(w, dp, dpl);
                w += dpl;
            } else {
                *w++ = *r;
            }
        }
        *w = '\0';
        text = copy;
    }
    errno = 0;
    char *end = NULL;
    double v = strtod(text, &end);
    int whole = end && *end == '\0' && end != text;
    int overflow = errno == ERANGE && fabs(v) > 1.0; /* underflow is a tiny number: kept */
    free(copy);
    if (!whole) return VSI_NUMBER_SYNTAX;
    if (overflow || !isfinite(v) || fabs(v) > VSI_PARSE_MAX_ABS) return VSI_NUMBER_RANGE;
    if (out) *out = v;
    return VSI_NUMBER_OK;
}

/* ---- input --------------------------------------------------------------- */

enum { CHUNK = 65536 };

typedef struct reader {
    const unsigned char *data; /* memory input */
    size_t len, pos;
    FILE *fp; /* file input */
    unsigned char *chunk;
    size_t clen, cpos;
    int eof, err_no;
} reader;

static int rd_peek(reader *r) {
    if (!r->fp) return r->pos < r->len ? r->data[r->pos] : -1;
    if (r->cpos < r->clen) return r->chunk[r->cpos];
    if (r->eof) return -1;
    r->clen = fread(r->chunk, 1, CHUNK, r->fp);
    r->cpos = 0;
    if (r->clen == 0) {
        r->eof = 1;
        if (ferror(r->fp)) r->err_no = errno ? errno : EIO;
        return -1;
    }
    return r->chunk[0];
}

static void rd_skip(reader *r) {
    if (r->fp)
        r->cpos++;
    else
        r->pos++;
}

enum line_result { LR_EOF, LR_LINE, LR_TOO_LONG, LR_BINARY, LR_STRAY_CR, LR_READ_ERROR };

/* Reads one line (without its LF / CRLF) into line[0..*n), NUL-terminated.
 * On LR_BINARY / LR_STRAY_CR, *bad and *col name the byte and its column. */
static enum line_result read_line(reader *r, char *line, size_t *n, int *bad, size_t *col) {
    size_t k = 0;
    int c = rd_peek(r);
    if (c < 0) return r->err_no ? LR_READ_ERROR : LR_EOF;
    for (;;) {
        c = rd_peek(r);
        if (c < 0) {
            if (r->err_no) return LR_READ_ERROR;
            break;
        }
        rd_skip(r);
        if (c == '\n') break;
        if (c == '\r') {
            int c2 = rd_peek(r);
            if (c2 == '\n') {
                rd_skip(r);
                break;
            }
            if (c2 < 0 && !r->err_no) break;
            *bad = c;
            *col = k + 1;
            return LR_STRAY_CR;
        }
        if (c == 0 || (c < 0x20 && c != '\t') || c == 0x7f) {
            *bad = c;
            *col = k + 1;
            return LR_BINARY;
        }
        if (k == VSI_PARSE_MAX_LINE) return LR_TOO_LONG;
        line[k++] = (char)c;
    }
    line[k] = '\0';
    *n = k;
    return LR_LINE;
}

/* Index of the first byte of s[0..n) that is not part of valid UTF-8
 * (overlong forms, surrogates and code points above U+10FFFF included),
 * or n if all is valid. */
static size_t utf8_invalid_at(const unsigned char *s, size_t n) {
    size_t i = 0;
    while (i < n) {
        unsigned c = s[i];
        if (c < 0x80) {
            i++;
            continue;
        }
        size_t len;
        unsigned cp;
        if (c >= 0xC2 && c <= 0xDF) {
            len = 2;
            cp = c & 0x1F;
        } else if (c >= 0xE0 && c <= 0xEF) {
            len = 3;
            cp = c & 0x0F;
        } else if (c >= 0xF0 && c <= 0xF4) {
            len = 4;
            cp = c & 0x07;
        } else {
            return i;
        }
        if (i + len > n) return i;
        for (size_t j = 1; j < len; j++) {
            if ((s[i + j] & 0xC0) != 0x80) return i;
            cp = (cp << 6) | (s[i + j] & 0x3F);
        }
        if ((len == 3 && cp < 0x800) || (len == 4 && (cp < 0x10000 || cp > 0x10FFFF)) ||
            (cp >= 0xD800 && cp <= 0xDFFF))
            return i;
        i += len;
    }
    return n;
}

/* ---- records ------------------------------------------------------------- */

enum { K_POINT = 0, K_NORMAL, K_SPECULAR, K_CONTOUR, K_DOMAIN, K_COUNT };

static const struct kind_spec {
    const char *name;
    int numbers;
    const char *fields[9];
} KINDS[K_COUNT] = {
    {"point", 3, {"X", "Y", "Z"}},
    {"normal", 9, {"OX", "OY", "OZ", "DX", "DY", "DZ", "NX", "NY", "NZ"}},
    {"specular", 9, {"OX", "OY", "OZ", "DX", "DY", "DZ", "LX", "LY", "LZ"}},
    {"contour", 9, {"OX", "OY", "OZ", "DX", "DY", "DZ", "TX", "TY", "TZ"}},
    {"domain", 6, {"MINX", "MINY", "MINZ", "MAXX", "MAXY", "MAXZ"}},
};

/* Records seen so far, for the duplicate check: open addressing on the
 * exact values (-0 and +0 are the same number). */
typedef struct seen_rec {
    int kind; /* -1: empty slot */
    double v[9];
    size_t line;
} seen_rec;

typedef struct seen_set {
    seen_rec *slot;
    size_t cap, count;
} seen_set;

static uint64_t rec_hash(int kind, const double *v, int n) {
    uint64_t h = 1469598103934665603ull ^ (uint64_t)kind;
    for (int i = 0; i < n; i++) {
        double d = v[i] == 0.0 ? 0.0 : v[i];
        uint64_t bits;
        memcpy(&bits, &d, sizeof bits);
        for (int b = 0; b < 8; b++) {
            h ^= (bits >> (8 * b)) & 0xFF;
            h *= 1099511628211ull;
        }
    }
    return h ^ (h >> 29);
}

static int rec_equal(const seen_rec *r, int kind, const double *v, int n) {
    if (r->kind != kind) return 0;
    for (int i = 0; i < n; i++)
        if (r->v[i] != v[i]) return 0;
    return 1;
}

static int seen_grow(seen_set *s) {
    size_t ncap = s->cap ? s->cap * 2 : 256;
    seen_rec *ns = malloc(ncap * sizeof *ns);
    if (!ns) return 0;
    for (size_t i = 0; i < ncap; i++) ns[i].kind = -1;
    for (size_t i = 0; i < s->cap; i++) {
        const seen_rec *r = &s->slot[i];
        if (r->kind < 0) continue;
        size_t j = (size_t)rec_hash(r->kind, r->v, KINDS[r->kind].numbers) & (ncap - 1);
        while (ns[j].kind >= 0) j = (j + 1) & (ncap - 1);
        ns[j] = *r;
    }
    free(s->slot);
    s->slot = ns;
    s->cap = ncap;
    return 1;
}

/* Looks the record up; returns the line of an equal earlier record, else
 * inserts it and returns 0. -1 if out of memory. */
static long long seen_check(seen_set *s, int kind, const double *v, size_t line) {
    int n = KINDS[kind].numbers;
    if ((s->count + 1) * 2 > s->cap && !seen_grow(s)) return -1;
    size_t j = (size_t)rec_hash(kind, v, n) & (s->cap - 1);
    while (s->slot[j].kind >= 0) {
        if (rec_equal(&s->slot[j], kind, v, n)) return (long long)s->slot[j].line;
        j = (j + 1) & (s->cap - 1);
    }
    s->slot[j].kind = kind;
    memcpy(s->slot[j].v, v, (size_t)n * sizeof *v);
    s->slot[j].line = line;
    s->count++;
    return 0;
}

/* ---- the parser ---------------------------------------------------------- */

typedef struct parser {
    const char *name;
    vsi_problem *p;
    char *err;
    size_t errlen;
    size_t line;
    seen_set seen;
    size_t *lines;
    size_t nlines_cap;
    vsi_parse_info info;
    double dmin[3], dmax[3];
} parser;

static int push_line(parser *ps, size_t line) {
    if (ps->info.count == ps->nlines_cap) {
        size_t ncap = ps->nlines_cap ? ps->nlines_cap * 2 : 64;
        size_t *nl = realloc(ps->lines, ncap * sizeof *nl);
        if (!nl) return 0;
        ps->lines = nl;
        ps->nlines_cap = ncap;
    }
    ps->lines[ps->info.count++] = line;
    return 1;
}

static vsi_status oom(parser *ps) {
    vsiio_set_err(ps->err, ps->errlen, "%s:%zu: out of memory", ps->name, ps->line);
    return VSI_ERR_OUT_OF_MEMORY;
}

static vsi_status core_error(parser *ps, vsi_status st) {
    const char *msg = vsi_last_error();
    vsiio_set_err(ps->err, ps->errlen, "%s:%zu: %s", ps->name, ps->line,
                  msg && *msg ? msg : vsi_status_string(st));
    return st;
}

/* One line (comment already cut): tokens, numbers, the record. */
static vsi_status parse_record(parser *ps, char *text) {
    enum { MAXTOK = 16 };
    char *tok[MAXTOK];
    int ntok = 0;
    char *s = text;
    for (;;) {
        while (*s == ' ' || *s == '\t') s++;
        if (!*s) break;
        char *start = s;
        while (*s && *s != ' ' && *s != '\t') s++;
        if (*s) *s++ = '\0';
        if (ntok < MAXTOK) tok[ntok] = start;
        ntok++;
    }
    if (ntok == 0) return VSI_OK;

    char shownbuf[64];
    int kind = -1;
    for (int k = 0; k < K_COUNT; k++)
        if (strcmp(tok[0], KINDS[k].name) == 0) kind = k;
    if (kind < 0) {
        vsiio_set_err(
            ps->err, ps->errlen,
            "%s:%zu: unknown record '%s' (expected point, normal, specular, contour or domain)",
            ps->name, ps->line, shown(tok[0], shownbuf, sizeof shownbuf));
        return VSI_ERR_INVALID_ARGUMENT;
    }
    const struct kind_spec *ks = &KINDS[kind];
    if (ntok - 1 != ks->numbers) {
        vsiio_set_err(ps->err, ps->errlen, "%s:%zu: '%s' needs %d numbers, got %d", ps->name,
                      ps->line, ks->name, ks->numbers, ntok - 1);
        return VSI_ERR_INVALID_ARGUMENT;
    }
    double v[9];
    for (int i = 0; i < ks->numbers; i++) {
        const char *t = tok[i + 1];
        const char *what = NULL;
        switch (vsi_parse_number(t, &v[i])) {
        case VSI_NUMBER_OK: break;
        case VSI_NUMBER_SYNTAX: what = "is not a number"; break;
        case VSI_NUMBER_NOT_DECIMAL: what = "is not a decimal number"; break;
        case VSI_NUMBER_NOT_FINITE: what = "is not a finite number"; break;
        case VSI_NUMBER_RANGE: what = "is out of range (|x| > 1e15)"; break;
        }
        if (what) {
            vsiio_set_err(ps->err, ps->errlen, "%s:%zu: field %d (%s) '%s' %s", ps->name, ps->line,
                          i + 2, ks->fields[i], shown(t, shownbuf, sizeof shownbuf), what);
            return VSI_ERR_INVALID_ARGUMENT;
        }
    }

    vsi_status st;
    if (kind == K_DOMAIN) {
        if (ps->info.domain_line) {
            vsiio_set_err(ps->err, ps->errlen,
                          "%s:%zu: second 'domain' record (the first is on line %zu)", ps->name,
                          ps->line, ps->info.domain_line);
            return VSI_ERR_INVALID_ARGUMENT;
        }
        st = vsi_set_domain(ps->p, v, v + 3);
        if (st != VSI_OK) return core_error(ps, st);
        memcpy(ps->dmin, v, sizeof ps->dmin);
        memcpy(ps->dmax, v + 3, sizeof ps->dmax);
        ps->info.domain_line = ps->line;
        return VSI_OK;
    }

    long long dup = seen_check(&ps->seen, kind, v, ps->line);
    if (dup < 0) return oom(ps);
    if (dup > 0) {
        vsiio_set_err(ps->err, ps->errlen, "%s:%zu: duplicate of the %s on line %lld", ps->name,
                      ps->line, ks->name, dup);
        return VSI_ERR_INVALID_ARGUMENT;
    }
    switch (kind) {
    case K_POINT: st = vsi_add_point(ps->p, v, NULL); break;
    case K_NORMAL: st = vsi_add_normal(ps->p, v, v + 3, v + 6, NULL); break;
    case K_SPECULAR: st = vsi_add_specular(ps->p, v, v + 3, v + 6, NULL); break;
    default: st = vsi_add_contour(ps->p, v, v + 3, v + 6, NULL); break;
    }
    if (st != VSI_OK) return core_error(ps, st);
    if (!push_line(ps, ps->line)) return oom(ps);
    switch (kind) {
    case K_POINT: ps->info.points++; break;
    case K_NORMAL: ps->info.normals++; break;
    case K_SPECULAR: ps->info.speculars++; break;
    default: ps->info.contours++; break;
    }
    return VSI_OK;
}

/* After the last line: the whole-file checks. */
static vsi_status finish(parser *ps, unsigned flags) {
    if (ps->info.count == 0) {
        vsiio_set_err(ps->err, ps->errlen, "%s: no constraints", ps->name);
        return VSI_ERR_INVALID_ARGUMENT;
    }
    if (ps->info.domain_line) {
        for (size_t k = 0; k < ps->info.count; k++) {
            vsi_constraint_info ci;
            if (vsi_get_constraint(ps->p, ps->info.first_index + k, &ci) != VSI_OK) {
                ps->line = ps->lines[k];
                return core_error(ps, VSI_ERR_INTERNAL);
            }
            if (ci.kind != VSI_POINT) continue;
            int inside = 1;
            for (int a = 0; a < 3; a++)
                if (!(ci.position[a] >= ps->dmin[a] && ci.position[a] <= ps->dmax[a])) inside = 0;
            if (!inside) {
                vsiio_set_err(
                    ps->err, ps->errlen,
                    "%s:%zu: the point (%.17g, %.17g, %.17g) lies outside the domain on line %zu",
                    ps->name, ps->lines[k], ci.position[0], ci.position[1], ci.position[2],
                    ps->info.domain_line);
                return VSI_ERR_INVALID_ARGUMENT;
            }
        }
    }
    if (!(flags & VSI_PARSE_ALLOW_NO_POINTS))
        return vsi_parse_require_points(ps->name, ps->p, ps->err, ps->errlen);
    return VSI_OK;
}

static vsi_status run(parser *ps, reader *rd, unsigned flags) {
    static const char *const CR_MSG =
        "%s:%zu: carriage return inside the line (column %zu); lines end in LF or CRLF";
    char line[VSI_PARSE_MAX_LINE + 1];
    for (;;) {
        size_t n = 0, col = 0;
        int bad = 0;
        enum line_result lr = read_line(rd, line, &n, &bad, &col);
        if (lr == LR_EOF) break;
        ps->line++;
        /* Report the first byte that is not text, also when it comes before
         * the control byte or the overflow that stopped the line. */
        if (lr == LR_BINARY || lr == LR_STRAY_CR || lr == LR_TOO_LONG) {
            size_t upto = lr == LR_TOO_LONG ? VSI_PARSE_MAX_LINE : col - 1;
            size_t u = utf8_invalid_at((const unsigned char *)line, upto);
            if (u < upto && (lr != LR_TOO_LONG || u + 4 <= upto)) {
                lr = LR_BINARY;
                bad = (unsigned char)line[u];
                col = u + 1;
            }
        }
        switch (lr) {
        case LR_TOO_LONG:
            vsiio_set_err(ps->err, ps->errlen, "%s:%zu: line is longer than %d bytes", ps->name,
                          ps->line, VSI_PARSE_MAX_LINE);
            return VSI_ERR_INVALID_ARGUMENT;
        case LR_BINARY:
            vsiio_set_err(ps->err, ps->errlen,
                          "%s:%zu: binary data (byte 0x%02x in column %zu is not text)", ps->name,
                          ps->line, (unsigned)bad, col);
            return VSI_ERR_INVALID_ARGUMENT;
        case LR_STRAY_CR:
            vsiio_set_err(ps->err, ps->errlen, CR_MSG, ps->name, ps->line, col);
            return VSI_ERR_INVALID_ARGUMENT;
        case LR_READ_ERROR:
            vsiio_set_err(ps->err, ps->errlen, "%s:%zu: read error: %s", ps->name, ps->line,
                          strerror(rd->err_no));
            return VSI_ERR_IO;
        default: break;
        }
        char *text = line;
        if (ps->line == 1 && n >= 3 && (unsigned char)line[0] == 0xEF &&
            (unsigned char)line[1] == 0xBB && (unsigned char)line[2] == 0xBF) {
            text += 3; /* UTF-8 byte-order mark */
            n -= 3;
        }
        size_t badat = utf8_invalid_at((const unsigned char *)text, n);
        if (badat < n) {
            vsiio_set_err(ps->err, ps->errlen,
                          "%s:%zu: binary data (byte 0x%02x in column %zu is not text)", ps->name,
                          ps->line, (unsigned)(unsigned char)text[badat],
                          badat + 1 + (size_t)(text - line));
            return VSI_ERR_INVALID_ARGUMENT;
        }
        char *hash = memchr(text, '#', n);
        if (hash) *hash = '\0';
        vsi_status st = parse_record(ps, text);
        if (st != VSI_OK) return st;
    }
    ps->info.line_count = ps->line;
    return finish(ps, flags);
}

static vsi_status parse_common(const char *name, reader *rd, unsigned flags, vsi_problem *p,
                               vsi_parse_info *info, char *err, size_t errlen) {
    if (info) memset(info, 0, sizeof *info);
    if (err && errlen) err[0] = '\0';
    parser ps;
    memset(&ps, 0, sizeof ps);
    ps.name = name ? name : "<input>";
    ps.p = p;
    ps.err = err;
    ps.errlen = errlen;
    if (!p) {
        vsiio_set_err(err, errlen, "%s: no problem to fill (NULL)", ps.name);
        return VSI_ERR_INVALID_ARGUMENT;
    }
    ps.info.first_index = vsi_constraint_count(p);
    vsi_status st = run(&ps, rd, flags);
    free(ps.seen.slot);
    if (st == VSI_OK && info) {
        *info = ps.info;
        info->lines = ps.lines;
    } else {
        free(ps.lines);
    }
    return st;
}

vsi_status vsi_parse_buffer_ex(const char *name, const char *data, size_t len, unsigned flags,
                               vsi_problem *p, vsi_parse_info *info, char *err, size_t errlen) {
    reader rd;
    memset(&rd, 0, sizeof rd);
    rd.data = (const unsigned char *)data;
    rd.len = data ? len : 0;
    return parse_common(name, &rd, flags, p, info, err, errlen);
}

vsi_status vsi_parse_file_ex(const char *path, unsigned flags, vsi_problem *p, vsi_parse_info *info,
                             char *err, size_t errlen) {
    if (info) memset(info, 0, sizeof *info);
    if (!path || !*path) {
        vsiio_set_err(err, errlen, "no constraint file given");
        return VSI_ERR_INVALID_ARGUMENT;
    }
    int is_stdin = strcmp(path, "-") == 0;
    const char *name = is_stdin ? "<stdin>" : path;
    FILE *fp = is_stdin ? stdin : fopen(path, "rb");
    if (!fp) {
        vsiio_set_err(err, errlen, "%s: cannot open: %s", name, strerror(errno));
        return VSI_ERR_IO;
    }
    struct stat sb;
    if (fstat(fileno(fp), &sb) == 0 && S_ISDIR(sb.st_mode)) {
        if (!is_stdin) fclose(fp);
        vsiio_set_err(err, errlen, "%s: is a directory, not a constraint file", name);
        return VSI_ERR_IO;
    }
    reader rd;
    memset(&rd, 0, sizeof rd);
    rd.fp = fp;
    rd.chunk = malloc(CHUNK);
    vsi_status st;
    if (!rd.chunk) {
        vsiio_set_err(err, errlen, "%s: out of memory", name);
        st = VSI_ERR_OUT_OF_MEMORY;
    } else {
        st = parse_common(name, &rd, flags, p, info, err, errlen);
    }
    free(rd.chunk);
    if (!is_stdin) fclose(fp);
    if (st != VSI_OK && info) vsi_parse_info_free(info);
    return st;
}

vsi_status vsi_parse_file(const char *path, vsi_problem *p, char *err, size_t errlen) {
    return vsi_parse_file_ex(path, 0, p, NULL, err, errlen);
}

vsi_status vsi_parse_buffer(const char *name, const char *data, size_t len, vsi_problem *p,
                            char *err, size_t errlen) {
    return vsi_parse_buffer_ex(name, data, len, 0, p, NULL, err, errlen);
}

vsi_status vsi_parse_require_points(const char *name, const vsi_problem *p, char *err,
                                    size_t errlen) {
    size_t n = p ? vsi_constraint_count(p) : 0;
    for (size_t i = 0; i < n; i++) {
        vsi_constraint_info ci;
        if (vsi_get_constraint(p, i, &ci) == VSI_OK && ci.kind == VSI_POINT) return VSI_OK;
    }
    vsiio_set_err(
        err, errlen,
        "%s: no point constraint (normals alone fix no depth); give at least one point or an "
        "initial surface with --init FILE.vdb",
        name ? name : "<input>");
    return VSI_ERR_INVALID_ARGUMENT;
}

void vsi_parse_info_free(vsi_parse_info *info) {
    if (!info) return;
    free(info->lines);
    memset(info, 0, sizeof *info);
}
