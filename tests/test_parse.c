/*
 * test_parse.c — the constraint-file reader (io/parse.c), table-driven.
 *
 * Every kind of bad input gives its exact message with the right line
 * number; good inputs build exactly the constraints they describe. Messages
 * that come from the library's own validation (zero vectors, a light along
 * the ray, ...) are checked against what the library says for the same
 * numbers, prefixed with FILE:LINE.
 */
#define _POSIX_C_SOURCE 200809L

#include <locale.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "vsi.h"

static int g_failures, g_checks;

#define CHECK(cond, ...)                                                                     \
    do {                                                                                     \
        g_checks++;                                                                          \
        if (!(cond)) {                                                                       \
            g_failures++;                                                                    \
            fprintf(stderr, "FAIL %s:%d: ", __FILE__, __LINE__);                             \
            fprintf(stderr, __VA_ARGS__);                                                    \
            fputc('\n', stderr);                                                             \
        }                                                                                    \
    } while (0)

/* Parses data as "t.txt"; returns the status, the message in err. */
static vsi_status parse(const char *data, size_t len, unsigned flags, vsi_problem **out,
                        vsi_parse_info *info, char *err, size_t errlen)
{
    vsi_problem *p = vsi_problem_new();
    vsi_status st = vsi_parse_buffer_ex("t.txt", data, len, flags, p, info, err, errlen);
    if (out)
        *out = p;
    else
        vsi_problem_free(p);
    return st;
}

/* ---- bad inputs with a fixed message ------------------------------------ */

typedef struct bad_case {
    const char *what;
    const char *data; /* NUL-terminated unless len > 0 */
    size_t len;
    unsigned flags;
    const char *expect;
} bad_case;

#define PT "point 0 0 0\n" /* a valid first line */

static const bad_case BAD[] = {
    /* keywords */
    {"unknown keyword", PT "poin 1 2 3\n", 0, 0,
     "t.txt:2: unknown record 'poin' (expected point, normal, specular, contour or domain)"},
    {"keyword case", "Point 1 2 3\n", 0, 0,
     "t.txt:1: unknown record 'Point' (expected point, normal, specular, contour or domain)"},
    {"number first", "1 2 3\n", 0, 0,
     "t.txt:1: unknown record '1' (expected point, normal, specular, contour or domain)"},
    /* field counts, every kind, too few and too many */
    {"point 2", "point 1 2\n", 0, 0, "t.txt:1: 'point' needs 3 numbers, got 2"},
    {"point 4", PT "\n\npoint 1 2 3 4\n", 0, 0, "t.txt:4: 'point' needs 3 numbers, got 4"},
    {"point 0", "point\n", 0, 0, "t.txt:1: 'point' needs 3 numbers, got 0"},
    {"normal 8", PT "normal 0 0 5  0 0 -1  0 0\n", 0, 0, "t.txt:2: 'normal' needs 9 numbers, got 8"},
    {"normal 10", PT "normal 0 0 5 0 0 -1 0 0 1 7\n", 0, 0,
     "t.txt:2: 'normal' needs 9 numbers, got 10"},
    {"specular 8", PT "point 1 0 0\n# c\n\n  # d\n\t\n" "specular 0 0 5 0 0 -1 0 0\n", 0, 0,
     "t.txt:7: 'specular' needs 9 numbers, got 8"},
    {"specular 10", PT "specular 0 0 5 0 0 -1 0 0 1 1\n", 0, 0,
     "t.txt:2: 'specular' needs 9 numbers, got 10"},
    {"contour 8", PT "contour 0 0 5 0 0 -1 1 0\n", 0, 0, "t.txt:2: 'contour' needs 9 numbers, got 8"},
    {"contour 10", PT "contour 0 0 5 0 0 -1 1 0 0 0\n", 0, 0,
     "t.txt:2: 'contour' needs 9 numbers, got 10"},
    {"domain 5", PT "domain -1 -1 -1 1 1\n", 0, 0, "t.txt:2: 'domain' needs 6 numbers, got 5"},
    {"domain 7", PT "domain -1 -1 -1 1 1 1 1\n", 0, 0, "t.txt:2: 'domain' needs 6 numbers, got 7"},
    {"count before numbers", "point x y\n", 0, 0, "t.txt:1: 'point' needs 3 numbers, got 2"},
    /* numbers */
    {"nan", PT "# a\n#b\n\n" "point 1 2 nan\n", 0, 0, "t.txt:5: field 4 (Z) 'nan' is not a finite number"},
    {"NaN", "point NaN 2 3\n", 0, 0, "t.txt:1: field 2 (X) 'NaN' is not a finite number"},
    {"nan payload", "point 1 nan(0x7) 3\n", 0, 0,
     "t.txt:1: field 3 (Y) 'nan(0x7)' is not a finite number"},
    {"inf", "point inf 2 3\n", 0, 0, "t.txt:1: field 2 (X) 'inf' is not a finite number"},
    {"-inf", "point 1 -inf 3\n", 0, 0, "t.txt:1: field 3 (Y) '-inf' is not a finite number"},
    {"+Infinity", "point 1 2 +Infinity\n", 0, 0,
     "t.txt:1: field 4 (Z) '+Infinity' is not a finite number"},
    {"1e308", "point 1 2 1e308\n", 0, 0, "t.txt:1: field 4 (Z) '1e308' is out of range (|x| > 1e15)"},
    {"1e400 overflow", "point 1e400 2 3\n", 0, 0,
     "t.txt:1: field 2 (X) '1e400' is out of range (|x| > 1e15)"},
    {"-1e400 overflow", "point 1 -1e400 3\n", 0, 0,
     "t.txt:1: field 3 (Y) '-1e400' is out of range (|x| > 1e15)"},
    {"just over 1e15", "point 1 2 1.0000000001e15\n", 0, 0,
     "t.txt:1: field 4 (Z) '1.0000000001e15' is out of range (|x| > 1e15)"},
    {"normal field 10", PT "normal 0 0 5 0 0 -1 0 0 x\n", 0, 0,
     "t.txt:2: field 10 (NZ) 'x' is not a number"},
    {"specular field 8", PT "specular 0 0 5 0 0 -1 1..0 0 1\n", 0, 0,
     "t.txt:2: field 8 (LX) '1..0' is not a number"},
    {"contour field 5", PT "contour 0 0 5 0e 0 -1 1 0 0\n", 0, 0,
     "t.txt:2: field 5 (DX) '0e' is not a number"},
    {"domain field 7", PT "domain -1 -1 -1 1 one 1\n", 0, 0,
     "t.txt:2: field 6 (MAXY) 'one' is not a number"},
    {"garbage", "point abc 2 3\n", 0, 0, "t.txt:1: field 2 (X) 'abc' is not a number"},
    {"comma decimal", "point 1,5 2 3\n", 0, 0, "t.txt:1: field 2 (X) '1,5' is not a number"},
    {"double sign", "point --1 2 3\n", 0, 0, "t.txt:1: field 2 (X) '--1' is not a number"},
    {"lone dot", "point . 2 3\n", 0, 0, "t.txt:1: field 2 (X) '.' is not a number"},
    {"trailing junk", "point 1 2 3x\n", 0, 0, "t.txt:1: field 4 (Z) '3x' is not a number"},
    {"hex", "point 0x10 2 3\n", 0, 0, "t.txt:1: field 2 (X) '0x10' is not a decimal number"},
    {"hex float", "point 1 -0x1p3 3\n", 0, 0,
     "t.txt:1: field 3 (Y) '-0x1p3' is not a decimal number"},
    {"long token shown cut", "point 0 0 1234567890123456789012345678901234567890x\n", 0, 0,
     "t.txt:1: field 4 (Z) '1234567890123456789012345678901234567890...' is not a number"},
    {"utf-8 token shown", "point 0 0 3\xc2\xb0\n", 0, 0,
     "t.txt:1: field 4 (Z) '3\xc2\xb0' is not a number"},
    /* duplicates and domains */
    {"duplicate point", "# scene\n\npoint 1 0 0\npoint 0 1 0\npoint 0 0 1\n\n\n\npoint 0 1 0\n", 0, 0,
     "t.txt:9: duplicate of the point on line 4"},
    {"duplicate point other spelling", "point 1 0 0\npoint 1.0 0e0 -0\n", 0, 0,
     "t.txt:2: duplicate of the point on line 1"},
    {"duplicate specular", PT "specular 0 0 5 0 0 -1 0 0 1\nspecular 0 0 5 0 0 -1 0 0 1\n", 0, 0,
     "t.txt:3: duplicate of the specular on line 2"},
    {"two domains", "domain -1 -1 -1 1 1 1\n" PT "domain -2 -2 -2 2 2 2\n", 0, 0,
     "t.txt:3: second 'domain' record (the first is on line 1)"},
    {"point outside domain", "domain -1 -1 -1 1 1 1\n" PT "point 0 2 0\n", 0, 0,
     "t.txt:3: the point (0, 2, 0) lies outside the domain on line 1"},
    /* whole-file checks */
    {"empty file", "", 0, 0, "t.txt: no constraints"},
    {"comments only", "# nothing\n   \n\t# more\n", 0, 0, "t.txt: no constraints"},
    {"domain only", "domain -1 -1 -1 1 1 1\n", 0, 0, "t.txt: no constraints"},
    {"no point", "specular 0 0 5 0 0 -1 0 0 1\ncontour 5 0 0 -1 0 0 0 1 0\n", 0, 0,
     "t.txt: no point constraint (normals alone fix no depth); give at least one point or an "
     "initial surface with --init FILE.vdb"},
    /* text */
    {"NUL byte", PT "point 1\0 2 3\n", 0, 0, NULL /* len set below */},
    {"leading NUL", "\0\0\0\0", 4, 0, "t.txt:1: binary data (byte 0x00 in column 1 is not text)"},
    {"control byte", PT "point 0 0 1\n" "point 1 2 \x01\n", 0, 0,
     "t.txt:3: binary data (byte 0x01 in column 11 is not text)"},
    {"DEL byte", "point 1 2 3 \x7f\n", 0, 0, "t.txt:1: binary data (byte 0x7f in column 13 is not text)"},
    {"invalid utf-8", "point 1 2 3 # caf\xe9\n", 0, 0,
     "t.txt:1: binary data (byte 0xe9 in column 18 is not text)"},
    {"overlong utf-8", "#\xc0\xaf\n", 0, 0, "t.txt:1: binary data (byte 0xc0 in column 2 is not text)"},
    {"surrogate utf-8", "#\xed\xa0\x80\n", 0, 0,
     "t.txt:1: binary data (byte 0xed in column 2 is not text)"},
    {"truncated utf-8 at end", "point 1 2 3 #\xe2\x82", 0, 0,
     "t.txt:1: binary data (byte 0xe2 in column 14 is not text)"},
    {"lone CR", "point 1 2 3\rpoint 4 5 6\r", 0, 0,
     "t.txt:1: carriage return inside the line (column 12); lines end in LF or CRLF"},
    {"NUL after CRLF lines", "point 1 2 3\r\npoint 4 5 6\r\n\0", 0, 0, NULL},
};

/* The NUL-containing cases need explicit lengths. */
static size_t case_len(const bad_case *c, const char **expect)
{
    if (strcmp(c->what, "NUL byte") == 0) {
        *expect = "t.txt:2: binary data (byte 0x00 in column 8 is not text)";
        return sizeof(PT "point 1\0 2 3\n") - 1;
    }
    if (strcmp(c->what, "NUL after CRLF lines") == 0) {
        *expect = "t.txt:3: binary data (byte 0x00 in column 1 is not text)";
        return sizeof("point 1 2 3\r\npoint 4 5 6\r\n\0") - 1;
    }
    *expect = c->expect;
    return c->len ? c->len : strlen(c->data);
}

static void test_bad_table(void)
{
    for (size_t i = 0; i < sizeof BAD / sizeof BAD[0]; i++) {
        const bad_case *c = &BAD[i];
        const char *expect;
        size_t len = case_len(c, &expect);
        char err[512] = "unset";
        vsi_parse_info info;
        vsi_status st = parse(c->data, len, c->flags, NULL, &info, err, sizeof err);
        CHECK(st == VSI_ERR_INVALID_ARGUMENT, "[%s] status %d, want invalid argument (msg '%s')",
              c->what, (int)st, err);
        CHECK(strcmp(err, expect) == 0, "[%s]\n   got  '%s'\n   want '%s'", c->what, err, expect);
        CHECK(info.lines == NULL && info.count == 0, "[%s] info not cleared on failure", c->what);
    }
}

/* ---- messages from the library's validation ----------------------------- */

typedef struct core_case {
    const char *what;
    const char *line;  /* the record, written on line 3 after two points */
    int kind;          /* 0 point, 1 normal, 2 specular, 3 contour, 4 domain */
    double v[9];
} core_case;

static const core_case CORE[] = {
    {"zero direction", "normal 0 0 5  0 0 0  0 0 1", 1, {0, 0, 5, 0, 0, 0, 0, 0, 1}},
    {"zero normal", "normal 0 0 5  0 0 -1  0 0 0", 1, {0, 0, 5, 0, 0, -1, 0, 0, 0}},
    {"normal in the ray's tangent plane", "normal 0 0 5  0 0 -1  1 0 0", 1,
     {0, 0, 5, 0, 0, -1, 1, 0, 0}},
    {"zero light", "specular 0 0 5  0 0 -1  0 0 0", 2, {0, 0, 5, 0, 0, -1, 0, 0, 0}},
    {"light parallel to the ray", "specular 0 0 5  0 0 -1  0 0 -3", 2, {0, 0, 5, 0, 0, -1, 0, 0, -3}},
    {"zero tangent", "contour 5 0 0  -1 0 0  0 0 0", 3, {5, 0, 0, -1, 0, 0, 0, 0, 0}},
    {"tangent parallel", "contour 5 0 0  -1 0 0  -2 0 0", 3, {5, 0, 0, -1, 0, 0, -2, 0, 0}},
    {"tangent antiparallel", "contour 5 0 0  -1 0 0  2 0 0", 3, {5, 0, 0, -1, 0, 0, 2, 0, 0}},
    {"denormal direction", "specular 0 0 5  1e-310 0 0  0 0 1", 2, {0, 0, 5, 1e-310, 0, 0, 0, 0, 1}},
    {"underflow to zero direction", "normal 0 0 5  0 1e-400 0  0 0 1", 1,
     {0, 0, 5, 0, 0, 0, 0, 0, 1}},
    {"domain min = max", "domain -1 1 -1  1 1 1", 4, {-1, 1, -1, 1, 1, 1}},
    {"domain min > max", "domain -1 -1 2  1 1 1", 4, {-1, -1, 2, 1, 1, 1}},
};

static void test_core_messages(void)
{
    for (size_t i = 0; i < sizeof CORE / sizeof CORE[0]; i++) {
        const core_case *c = &CORE[i];
        /* What the library says for the same numbers. */
        vsi_problem *q = vsi_problem_new();
        vsi_status want_st;
        const double *v = c->v;
        switch (c->kind) {
        case 0: want_st = vsi_add_point(q, v, NULL); break;
        case 1: want_st = vsi_add_normal(q, v, v + 3, v + 6, NULL); break;
        case 2: want_st = vsi_add_specular(q, v, v + 3, v + 6, NULL); break;
        case 3: want_st = vsi_add_contour(q, v, v + 3, v + 6, NULL); break;
        default: want_st = vsi_set_domain(q, v, v + 3); break;
        }
        char want[600];
        snprintf(want, sizeof want, "t.txt:3: %s", vsi_last_error());
        vsi_problem_free(q);
        CHECK(want_st == VSI_ERR_INVALID_ARGUMENT, "[%s] the library accepts it (status %d)",
              c->what, (int)want_st);
        CHECK(strlen(want) > strlen("t.txt:3: ") + 5, "[%s] the library gives no message", c->what);

        char data[256], err[600] = "";
        snprintf(data, sizeof data, "point 0 0 0\npoint 0 0 1\n%s\n", c->line);
        vsi_status st = parse(data, strlen(data), 0, NULL, NULL, err, sizeof err);
        CHECK(st == want_st, "[%s] status %d, want %d", c->what, (int)st, (int)want_st);
        CHECK(strcmp(err, want) == 0, "[%s]\n   got  '%s'\n   want '%s'", c->what, err, want);
    }
}

/* ---- long lines ---------------------------------------------------------- */

static void test_long_lines(void)
{
    /* 10 MB on one line (line 2): refused with its number, no crash, fast. */
    size_t big = 10u * 1024u * 1024u;
    char *data = malloc(big + 32);
    CHECK(data != NULL, "malloc");
    if (!data) return;
    strcpy(data, "point 0 0 0\npoint 1 2 3 ");
    size_t off = strlen(data);
    memset(data + off, ' ', big - off);
    data[big - 2] = '#';
    data[big - 1] = '\n';
    char err[256] = "";
    vsi_status st = parse(data, big, 0, NULL, NULL, err, sizeof err);
    CHECK(st == VSI_ERR_INVALID_ARGUMENT && strcmp(err, "t.txt:2: line is longer than 4096 bytes") == 0,
          "10 MB line: '%s'", err);

    /* Through the file reader too (read in chunks, bounded buffer). */
    char path[] = "/tmp/vsi_test_parse_XXXXXX";
    int fd = mkstemp(path);
    CHECK(fd >= 0, "mkstemp");
    if (fd >= 0) {
        FILE *f = fdopen(fd, "wb");
        fwrite(data, 1, big, f);
        fclose(f);
        vsi_problem *p = vsi_problem_new();
        char ferr[5000] = "";
        st = vsi_parse_file(path, p, ferr, sizeof ferr);
        char want[5100];
        snprintf(want, sizeof want, "%s:2: line is longer than 4096 bytes", path);
        CHECK(st == VSI_ERR_INVALID_ARGUMENT && strcmp(ferr, want) == 0, "10 MB line, file: '%s'",
              ferr);
        vsi_problem_free(p);
        unlink(path);
    }

    /* Exactly 4096 bytes is accepted; 4097 is not (CRLF and LF alike). */
    for (int extra = 0; extra <= 1; extra++) {
        for (int crlf = 0; crlf <= 1; crlf++) {
            size_t n = 4096 + (size_t)extra;
            memset(data, ' ', n);
            memcpy(data, "point 1 2 3 #", 13);
            memcpy(data + n, crlf ? "\r\npoint 4 5 6\r\n" : "\npoint 4 5 6\n", crlf ? 15 : 13);
            size_t len = n + (crlf ? 15 : 13);
            vsi_problem *p = NULL;
            st = parse(data, len, 0, &p, NULL, err, sizeof err);
            if (extra == 0)
                CHECK(st == VSI_OK && vsi_constraint_count(p) == 2, "4096-byte line (crlf %d): '%s'",
                      crlf, err);
            else
                CHECK(st == VSI_ERR_INVALID_ARGUMENT &&
                          strcmp(err, "t.txt:1: line is longer than 4096 bytes") == 0,
                      "4097-byte line (crlf %d): '%s'", crlf, err);
            vsi_problem_free(p);
        }
    }
    free(data);
}

/* ---- binary garbage ------------------------------------------------------ */

static uint32_t rng_state = 12345u;
static uint32_t rng(void)
{
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 17;
    rng_state ^= rng_state << 5;
    return rng_state;
}

static void test_binary_garbage(void)
{
    unsigned char buf[8192];
    for (size_t i = 0; i < sizeof buf; i++) buf[i] = (unsigned char)rng();
    buf[0] = 0x89; /* as a PNG starts */
    char err[256] = "";
    vsi_status st = parse((const char *)buf, sizeof buf, 0, NULL, NULL, err, sizeof err);
    CHECK(st == VSI_ERR_INVALID_ARGUMENT &&
              strcmp(err, "t.txt:1: binary data (byte 0x89 in column 1 is not text)") == 0,
          "random bytes: '%s'", err);
}

/* ---- good inputs --------------------------------------------------------- */

static int near3(const double a[3], double x, double y, double z)
{
    return fabs(a[0] - x) < 1e-12 && fabs(a[1] - y) < 1e-12 && fabs(a[2] - z) < 1e-12;
}

static void test_good_files(void)
{
    /* A file with every record kind, comments, blank lines, tabs, CRLF,
     * a BOM, a last line without newline and UTF-8 in comments. */
    const char *text =
        "\xef\xbb\xbf# sphere octant \xe2\x80\x94 test scene\r\n"
        "\r\n"
        "domain  -2 -2 -2   2 2 2   # box\r\n"
        "point 1 0 0\r\n"
        "\tpoint\t0\t1\t0   \r\n"
        "point 0 0 1#glued comment\r\n"
        "   # indented comment\r\n"
        "normal   0 0 5   0 0 -2   0 0 1\r\n"
        "specular 0 0 5   0.1 0 -1   0 0 1\r\n"
        "contour  5 0 0   -1 0 0   0 1 0\r\n"
        "specular 0 0 5   0 0 -1   0 0 1\r\n" /* light behind the camera: a flash, N = -r */
        "point -0.5 +.5 1e-1";                /* no final newline */
    vsi_problem *p = NULL;
    vsi_parse_info info;
    char err[256] = "";
    vsi_status st = parse(text, strlen(text), 0, &p, &info, err, sizeof err);
    CHECK(st == VSI_OK, "good file: status %d '%s'", (int)st, err);
    CHECK(err[0] == '\0', "good file: message on success '%s'", err);
    if (st == VSI_OK) {
        CHECK(vsi_constraint_count(p) == 8, "count %zu", vsi_constraint_count(p));
        CHECK(info.count == 8 && info.points == 4 && info.normals == 1 && info.speculars == 2 &&
                  info.contours == 1,
              "info counts %zu %zu %zu %zu %zu", info.count, info.points, info.normals,
              info.speculars, info.contours);
        CHECK(info.domain_line == 3, "domain line %zu", info.domain_line);
        CHECK(info.line_count == 12, "line count %zu", info.line_count);
        static const size_t want_lines[8] = {4, 5, 6, 8, 9, 10, 11, 12};
        for (int k = 0; k < 8 && info.lines; k++)
            CHECK(info.lines[k] == want_lines[k], "line of constraint %d: %zu, want %zu", k,
                  info.lines[k], want_lines[k]);
        vsi_constraint_info ci;
        vsi_get_constraint(p, 0, &ci);
        CHECK(ci.kind == VSI_POINT && near3(ci.position, 1, 0, 0), "constraint 0");
        vsi_get_constraint(p, 1, &ci);
        CHECK(ci.kind == VSI_POINT && near3(ci.position, 0, 1, 0), "constraint 1 (tabs)");
        vsi_get_constraint(p, 3, &ci);
        CHECK(ci.kind == VSI_NORMAL && near3(ci.position, 0, 0, 5) && near3(ci.direction, 0, 0, -1) &&
                  near3(ci.normal, 0, 0, 1),
              "normal: direction normalised, N as given");
        vsi_get_constraint(p, 4, &ci);
        {
            /* eq. (1): N = (l - r)/|l - r| */
            double r[3] = {0.1, 0, -1}, rl = sqrt(0.01 + 1);
            double nn[3] = {-r[0] / rl, 0, 1 - r[2] / rl};
            double l = sqrt(nn[0] * nn[0] + nn[2] * nn[2]);
            CHECK(ci.kind == VSI_SPECULAR && near3(ci.normal, nn[0] / l, 0, nn[2] / l),
                  "specular normal (%g %g %g)", ci.normal[0], ci.normal[1], ci.normal[2]);
        }
        vsi_get_constraint(p, 5, &ci);
        /* eq. (2): N = t x r = (0,1,0) x (-1,0,0) = (0,0,1) */
        CHECK(ci.kind == VSI_CONTOUR && near3(ci.normal, 0, 0, 1), "contour normal (%g %g %g)",
              ci.normal[0], ci.normal[1], ci.normal[2]);
        vsi_get_constraint(p, 6, &ci);
        CHECK(ci.kind == VSI_SPECULAR && near3(ci.normal, 0, 0, 1),
              "light antiparallel to the ray (a flash) is accepted: N = -r (%g %g %g)",
              ci.normal[0], ci.normal[1], ci.normal[2]);
        vsi_get_constraint(p, 7, &ci);
        CHECK(ci.kind == VSI_POINT && near3(ci.position, -0.5, 0.5, 0.1), "last line, no newline");
    }
    vsi_parse_info_free(&info);
    CHECK(info.lines == NULL && info.count == 0, "vsi_parse_info_free zeroes");
    vsi_problem_free(p);

    /* Denormals are numbers: a point at 1e-310 keeps its coordinate. */
    p = NULL;
    st = parse("point 1e-310 0 -4.9e-324\n", 25, 0, &p, NULL, err, sizeof err);
    CHECK(st == VSI_OK, "denormal point: '%s'", err);
    if (st == VSI_OK) {
        vsi_constraint_info ci;
        vsi_get_constraint(p, 0, &ci);
        CHECK(ci.position[0] == 1e-310 && ci.position[0] > 0 && ci.position[2] < 0,
              "denormal kept: %g %g", ci.position[0], ci.position[2]);
    }
    vsi_problem_free(p);

    /* 1e15 itself is allowed. */
    st = parse("point 1e15 -1e15 0\n", 19, 0, NULL, NULL, err, sizeof err);
    CHECK(st == VSI_OK, "1e15 is within range: '%s'", err);

    /* A point on the domain's boundary is inside. */
    const char *bound = "domain 0 0 0 1 1 1\npoint 1 1 1\npoint 0 0.5 0\n";
    st = parse(bound, strlen(bound), 0, NULL, NULL, err, sizeof err);
    CHECK(st == VSI_OK, "point on the domain boundary: '%s'", err);

    /* Rays only: refused by default, accepted with VSI_PARSE_ALLOW_NO_POINTS,
     * and vsi_parse_require_points gives the same check separately. */
    const char *rays = "specular 0 0 5 0 0 -1 0 0 1\n";
    p = NULL;
    st = parse(rays, strlen(rays), VSI_PARSE_ALLOW_NO_POINTS, &p, NULL, err, sizeof err);
    CHECK(st == VSI_OK && vsi_constraint_count(p) == 1, "no point allowed with the flag: '%s'", err);
    st = vsi_parse_require_points("t.txt", p, err, sizeof err);
    CHECK(st == VSI_ERR_INVALID_ARGUMENT && strncmp(err, "t.txt: no point constraint", 26) == 0,
          "require_points: '%s'", err);
    vsi_add_point(p, (const double[3]){0, 0, 0}, NULL);
    err[0] = '\0';
    CHECK(vsi_parse_require_points("t.txt", p, err, sizeof err) == VSI_OK && err[0] == '\0',
          "require_points with a point");
    vsi_problem_free(p);

    /* Constraints already in the problem: indices and lines line up. */
    p = vsi_problem_new();
    vsi_add_point(p, (const double[3]){9, 9, 9}, NULL);
    vsi_parse_info info2;
    st = vsi_parse_buffer_ex("u.txt", "\npoint 1 1 1\n", 13, 0, p, &info2, err, sizeof err);
    CHECK(st == VSI_OK && info2.first_index == 1 && info2.count == 1 && info2.lines &&
              info2.lines[0] == 2,
          "first_index/lines with a non-empty problem");
    vsi_parse_info_free(&info2);
    vsi_problem_free(p);

    /* NULL data with length 0 is an empty file; the plain API works. */
    p = vsi_problem_new();
    st = vsi_parse_buffer("e.txt", NULL, 0, p, err, sizeof err);
    CHECK(st == VSI_ERR_INVALID_ARGUMENT && strcmp(err, "e.txt: no constraints") == 0,
          "NULL buffer: '%s'", err);
    vsi_problem_free(p);
}

/* ---- the file reader ----------------------------------------------------- */

static void test_files(void)
{
    char err[600];
    vsi_problem *p = vsi_problem_new();
    vsi_status st = vsi_parse_file("/nonexistent/dir/scene.txt", p, err, sizeof err);
    CHECK(st == VSI_ERR_IO &&
              strcmp(err, "/nonexistent/dir/scene.txt: cannot open: No such file or directory") == 0,
          "missing file: '%s'", err);
    st = vsi_parse_file("/tmp", p, err, sizeof err);
    CHECK(st == VSI_ERR_IO && strcmp(err, "/tmp: is a directory, not a constraint file") == 0,
          "directory: '%s'", err);
    vsi_problem_free(p);

    char path[] = "/tmp/vsi_test_parse_XXXXXX";
    int fd = mkstemp(path);
    CHECK(fd >= 0, "mkstemp");
    if (fd < 0) return;
    /* Enough lines to cross the reader's 64 KiB chunks, with the bad one last. */
    FILE *f = fdopen(fd, "wb");
    int lines = 0;
    for (int i = 0; i < 5000; i++, lines++) fprintf(f, "point %d %d 0.125\r\n", i % 97, i);
    fprintf(f, "point 1 2\r\n");
    lines++;
    fclose(f);
    p = vsi_problem_new();
    vsi_parse_info info;
    st = vsi_parse_file_ex(path, 0, p, &info, err, sizeof err);
    char want[700];
    snprintf(want, sizeof want, "%s:%d: 'point' needs 3 numbers, got 2", path, lines);
    CHECK(st == VSI_ERR_INVALID_ARGUMENT && strcmp(err, want) == 0, "file, bad last line: '%s'", err);
    CHECK(info.lines == NULL, "info empty on failure");
    vsi_problem_free(p);

    /* Same file without the bad line parses, 5000 points. */
    f = fopen(path, "wb");
    for (int i = 0; i < 5000; i++) fprintf(f, "point %d %d 0.125\n", i % 97, i);
    fclose(f);
    p = vsi_problem_new();
    st = vsi_parse_file_ex(path, 0, p, &info, err, sizeof err);
    CHECK(st == VSI_OK && vsi_constraint_count(p) == 5000 && info.count == 5000 &&
              info.lines[4999] == 5000,
          "5000 points from a file: '%s'", st == VSI_OK ? "" : err);
    vsi_parse_info_free(&info);
    vsi_problem_free(p);
    unlink(path);
}

/* ---- numbers, the error buffer, the locale ------------------------------- */

static void test_numbers(void)
{
    static const struct {
        const char *tok;
        vsi_number_status st;
        double v;
    } T[] = {
        {"0", VSI_NUMBER_OK, 0},         {"-0", VSI_NUMBER_OK, 0},      {"+1.5", VSI_NUMBER_OK, 1.5},
        {".5", VSI_NUMBER_OK, 0.5},      {"5.", VSI_NUMBER_OK, 5},      {"1e3", VSI_NUMBER_OK, 1000},
        {"1E-3", VSI_NUMBER_OK, 1e-3},   {"2.5e+2", VSI_NUMBER_OK, 250}, {"1e-400", VSI_NUMBER_OK, 0},
        {"", VSI_NUMBER_SYNTAX, 0},      {"e3", VSI_NUMBER_SYNTAX, 0},  {"1e+", VSI_NUMBER_SYNTAX, 0},
        {"1 ", VSI_NUMBER_SYNTAX, 0},    {" 1", VSI_NUMBER_SYNTAX, 0},  {"info", VSI_NUMBER_SYNTAX, 0},
        {"nan", VSI_NUMBER_NOT_FINITE, 0}, {"-INF", VSI_NUMBER_NOT_FINITE, 0},
        {"0X1", VSI_NUMBER_NOT_DECIMAL, 0}, {"1e16", VSI_NUMBER_RANGE, 0},
        {"-1e999", VSI_NUMBER_RANGE, 0},
    };
    for (size_t i = 0; i < sizeof T / sizeof T[0]; i++) {
        double v = -12345;
        vsi_number_status st = vsi_parse_number(T[i].tok, &v);
        CHECK(st == T[i].st, "number '%s': status %d want %d", T[i].tok, (int)st, (int)T[i].st);
        if (st == VSI_NUMBER_OK) CHECK(v == T[i].v, "number '%s': %g want %g", T[i].tok, v, T[i].v);
    }
    CHECK(vsi_parse_number(NULL, NULL) == VSI_NUMBER_SYNTAX, "NULL token");

    /* A small error buffer truncates, never overflows; NULL is fine. */
    char small[12];
    memset(small, 'Z', sizeof small);
    vsi_status st = parse("point 1 2\n", 10, 0, NULL, NULL, small, 8);
    CHECK(st == VSI_ERR_INVALID_ARGUMENT && strcmp(small, "t.txt:1") == 0 && small[8] == 'Z',
          "truncated message '%.8s'", small);
    st = parse("point 1 2\n", 10, 0, NULL, NULL, NULL, 0);
    CHECK(st == VSI_ERR_INVALID_ARGUMENT, "NULL error buffer");

    /* Independent of the locale's decimal comma, where one is installed. */
    const char *locs[] = {"de_DE.UTF-8", "de_DE.utf8", "fr_FR.UTF-8", "fr_FR.utf8", NULL};
    for (int i = 0; locs[i]; i++) {
        if (!setlocale(LC_NUMERIC, locs[i])) continue;
        double v = 0;
        CHECK(vsi_parse_number("1.25", &v) == VSI_NUMBER_OK && v == 1.25,
              "locale %s: '1.25' -> %g", locs[i], v);
        setlocale(LC_NUMERIC, "C");
        break;
    }
}

/* ---- robustness: mutated inputs never crash ------------------------------ */

static void test_mutations(void)
{
    const char *seed = "domain -2 -2 -2 2 2 2\npoint 1 0 0\npoint 0 1 0\n"
                       "specular 0 0 5 0.1 0 -1 0 0 1\ncontour 5 0 0 -1 0 0 0 1 0\n"
                       "normal 0 0 5 0 0 -1 0 0 1 # c\r\n";
    size_t n = strlen(seed);
    char buf[512];
    const char alphabet[] = "0123456789.eE+-# \t\r\npointnmalsecudx\0\x01\xff\xc3";
    int ok = 0, bad = 0;
    for (int iter = 0; iter < 20000; iter++) {
        memcpy(buf, seed, n);
        size_t len = n;
        int edits = 1 + (int)(rng() % 4);
        for (int e = 0; e < edits; e++) {
            size_t at = rng() % len;
            switch (rng() % 3) {
            case 0: buf[at] = alphabet[rng() % (sizeof alphabet - 1)]; break;
            case 1:
                if (len > 1) {
                    memmove(buf + at, buf + at + 1, len - at - 1);
                    len--;
                }
                break;
            default:
                if (len < sizeof buf - 1) {
                    memmove(buf + at + 1, buf + at, len - at);
                    buf[at] = alphabet[rng() % (sizeof alphabet - 1)];
                    len++;
                }
                break;
            }
        }
        char err[512];
        err[0] = '\0';
        vsi_status st = parse(buf, len, 0, NULL, NULL, err, sizeof err);
        if (st == VSI_OK) {
            ok++;
            CHECK(err[0] == '\0', "success with a message '%s'", err);
        } else {
            bad++;
            CHECK(strncmp(err, "t.txt", 5) == 0, "failure without FILE prefix: '%s'", err);
        }
    }
    CHECK(ok > 100 && bad > 100, "mutations: %d ok, %d refused", ok, bad);
}

int main(void)
{
    test_bad_table();
    test_core_messages();
    test_long_lines();
    test_binary_garbage();
    test_good_files();
    test_files();
    test_numbers();
    test_mutations();
    printf("test_parse: %d checks, %d failures\n", g_checks, g_failures);
    return g_failures ? 1 : 0;
}
