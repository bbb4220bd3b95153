/*
 * fuzz_parse.c — libFuzzer target for the constraint-file reader (io/parse.c).
 *
 * The input is a constraint file, any bytes. Besides the sanitizers
 * (address, undefined) the target checks what vsi.h promises of the reader:
 *
 *   - the status is OK, INVALID_ARGUMENT or OUT_OF_MEMORY (never IO for
 *     memory); OK leaves err empty, a failure leaves "NAME:..." in it;
 *   - on OK, vsi_parse_info agrees with the problem (counts by kind, one
 *     increasing line per constraint, the domain line apart) and every
 *     constraint is finite, rays with unit direction and normal; on
 *     failure *info is zeroed;
 *   - VSI_PARSE_ALLOW_NO_POINTS changes only the "no point constraint"
 *     verdict, and a problem that already holds a point changes only that
 *     verdict and first_index;
 *   - a short error buffer gets a NUL-terminated prefix of the message and
 *     nothing is written past errlen;
 *   - the same bytes read from a file (vsi_parse_file_ex) give the same
 *     status, message and constraints as from memory;
 *   - an input of at most 64 bytes without NUL, read as one token by
 *     vsi_parse_number, is a finite |x| <= 1e15 equal to strtod's value
 *     whenever it is accepted.
 *
 * A failed check prints what was expected and aborts, which libFuzzer
 * reports as a crash with the input saved (tests/fuzz/run.sh).
 */
#define _POSIX_C_SOURCE 200809L

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "vsi.h"

#include "fuzz_require.h"

enum { ERRLEN = 1024 };

static char g_path[64];

static const char *file_path(void)
{
    if (!g_path[0]) {
        const char *dir = getenv("TMPDIR");
        snprintf(g_path, sizeof g_path, "%s/vsi-fuzz-parse-%ld.txt",
                 dir && *dir && strlen(dir) < 30 ? dir : "/tmp", (long)getpid());
    }
    return g_path;
}

typedef struct outcome {
    vsi_status st;
    char err[ERRLEN];
    vsi_parse_info info;
    vsi_problem *p;
} outcome;

static int is_no_points_message(const outcome *o, const char *name)
{
    char want[160];
    snprintf(want, sizeof want, "%s: no point constraint (", name);
    return strncmp(o->err, want, strlen(want)) == 0;
}

static double norm3(const double v[3]) { return sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); }

/* What every outcome must satisfy on its own. */
static void check_outcome(const outcome *o, const char *name, unsigned flags, int had_point)
{
    const vsi_parse_info *in = &o->info;
    size_t total = vsi_constraint_count(o->p);
    REQUIRE(o->st == VSI_OK || o->st == VSI_ERR_INVALID_ARGUMENT || o->st == VSI_ERR_OUT_OF_MEMORY,
            "status %d (%s): %s", (int)o->st, vsi_status_string(o->st), o->err);
    REQUIRE(strlen(o->err) < ERRLEN, "message not terminated");
    if (o->st != VSI_OK) {
        size_t nl = strlen(name);
        REQUIRE(strncmp(o->err, name, nl) == 0 && o->err[nl] == ':', "message '%s' lacks '%s:'",
                o->err, name);
        REQUIRE(in->lines == NULL && in->count == 0 && in->first_index == 0 &&
                    in->line_count == 0 && in->domain_line == 0,
                "info not zeroed on failure");
        return;
    }
    REQUIRE(o->err[0] == '\0', "OK with a message: %s", o->err);
    REQUIRE(in->first_index == (size_t)(had_point ? 1 : 0), "first_index %zu", in->first_index);
    REQUIRE(in->first_index + in->count == total, "count %zu + %zu != %zu", in->first_index,
            in->count, total);
    REQUIRE(in->count > 0, "OK without constraints");
    REQUIRE(in->points + in->normals + in->speculars + in->contours == in->count,
            "kind counts do not add up to %zu", in->count);
    if (!(flags & VSI_PARSE_ALLOW_NO_POINTS) && !had_point)
        REQUIRE(in->points > 0, "OK without a point and without ALLOW_NO_POINTS");
    REQUIRE(in->lines != NULL, "no line table");
    REQUIRE(in->domain_line <= in->line_count, "domain line %zu past %zu", in->domain_line,
            in->line_count);

    size_t kinds[4] = {0, 0, 0, 0};
    for (size_t k = 0; k < in->count; k++) {
        size_t line = in->lines[k];
        REQUIRE(line >= 1 && line <= in->line_count, "line %zu outside 1..%zu", line,
                in->line_count);
        REQUIRE(k == 0 || line > in->lines[k - 1], "lines not increasing at %zu", k);
        REQUIRE(line != in->domain_line, "constraint on the domain line %zu", line);
        vsi_constraint_info ci;
        REQUIRE(vsi_get_constraint(o->p, in->first_index + k, &ci) == VSI_OK, "get %zu: %s", k,
                vsi_last_error());
        REQUIRE(ci.kind >= VSI_POINT && ci.kind <= VSI_CONTOUR, "kind %d", (int)ci.kind);
        kinds[ci.kind]++;
        for (int a = 0; a < 3; a++)
            REQUIRE(isfinite(ci.position[a]) && fabs(ci.position[a]) <= VSI_PARSE_MAX_ABS &&
                        isfinite(ci.direction[a]) && isfinite(ci.normal[a]),
                    "constraint %zu (line %zu) not finite", k, line);
        if (ci.kind != VSI_POINT) {
            REQUIRE(fabs(norm3(ci.direction) - 1) < 1e-9, "line %zu: |direction| = %.17g", line,
                    norm3(ci.direction));
            REQUIRE(fabs(norm3(ci.normal) - 1) < 1e-9, "line %zu: |normal| = %.17g", line,
                    norm3(ci.normal));
        }
    }
    REQUIRE(kinds[VSI_POINT] == in->points && kinds[VSI_NORMAL] == in->normals &&
                kinds[VSI_SPECULAR] == in->speculars && kinds[VSI_CONTOUR] == in->contours,
            "kind counts differ from the problem's");
}

static void parse_into(outcome *o, const char *name, const uint8_t *data, size_t size,
                       unsigned flags, int with_point)
{
    memset(o, 0, sizeof *o);
    o->p = vsi_problem_new();
    REQUIRE(o->p != NULL, "vsi_problem_new");
    if (with_point) {
        const double origin[3] = {0, 0, 0};
        REQUIRE(vsi_add_point(o->p, origin, NULL) == VSI_OK, "add_point");
    }
    memset(&o->info, 0x5A, sizeof o->info); /* must be overwritten */
    o->st = vsi_parse_buffer_ex(name, (const char *)data, size, flags, o->p, &o->info, o->err,
                                sizeof o->err);
}

static void release(outcome *o)
{
    vsi_parse_info_free(&o->info);
    vsi_problem_free(o->p);
    o->p = NULL;
}

static int same_constraints(const outcome *a, const outcome *b)
{
    size_t n = vsi_constraint_count(a->p);
    if (n != vsi_constraint_count(b->p)) return 0;
    for (size_t i = 0; i < n; i++) {
        vsi_constraint_info x, y;
        if (vsi_get_constraint(a->p, i, &x) != VSI_OK || vsi_get_constraint(b->p, i, &y) != VSI_OK)
            return 0;
        if (x.kind != y.kind) return 0;
        for (int k = 0; k < 3; k++)
            if (x.position[k] != y.position[k] || x.direction[k] != y.direction[k] ||
                x.normal[k] != y.normal[k])
                return 0;
    }
    return 1;
}

static void check_number(const uint8_t *data, size_t size)
{
    if (size > 64 || memchr(data, 0, size)) return;
    char tok[65];
    memcpy(tok, data, size);
    tok[size] = '\0';
    double v = -12345;
    vsi_number_status ns = vsi_parse_number(tok, &v);
    REQUIRE(ns >= VSI_NUMBER_OK && ns <= VSI_NUMBER_RANGE, "number status %d", (int)ns);
    if (ns != VSI_NUMBER_OK) {
        REQUIRE(v == -12345, "'%s' refused (%d) but *out written", tok, (int)ns);
        return;
    }
    REQUIRE(isfinite(v) && fabs(v) <= VSI_PARSE_MAX_ABS, "'%s' -> %.17g", tok, v);
    char *end = NULL;
    double w = strtod(tok, &end);
    REQUIRE(end && *end == '\0' && end != tok, "'%s' accepted but strtod stops early", tok);
    REQUIRE(w == v, "'%s': %.17g, strtod %.17g", tok, v, w);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    check_number(data, size);

    const char *name = file_path();
    outcome base, lax, pre;
    parse_into(&base, name, data, size, 0, 0);
    check_outcome(&base, name, 0, 0);

    /* ALLOW_NO_POINTS changes only the no-point verdict. */
    parse_into(&lax, name, data, size, VSI_PARSE_ALLOW_NO_POINTS, 0);
    check_outcome(&lax, name, VSI_PARSE_ALLOW_NO_POINTS, 0);
    if (base.st == VSI_OK || is_no_points_message(&base, name)) {
        REQUIRE(lax.st == VSI_OK, "ALLOW_NO_POINTS refuses what flags 0 %s: %s",
                base.st == VSI_OK ? "accepts" : "refuses only for no point", lax.err);
        if (base.st == VSI_OK)
            REQUIRE(lax.info.count == base.info.count && same_constraints(&base, &lax),
                    "ALLOW_NO_POINTS reads different constraints");
    } else {
        REQUIRE(lax.st == base.st && strcmp(lax.err, base.err) == 0,
                "ALLOW_NO_POINTS: '%s' vs '%s'", lax.err, base.err);
    }
    release(&lax);

    /* A problem that already holds a point: only first_index and the
     * no-point verdict may change. */
    parse_into(&pre, name, data, size, 0, 1);
    check_outcome(&pre, name, 0, 1);
    if (base.st == VSI_OK || is_no_points_message(&base, name)) {
        REQUIRE(pre.st == VSI_OK, "a problem with a point refuses: %s", pre.err);
    } else {
        REQUIRE(pre.st == base.st && strcmp(pre.err, base.err) == 0, "pre-filled: '%s' vs '%s'",
                pre.err, base.err);
    }
    if (base.st == VSI_OK) REQUIRE(pre.info.count == base.info.count, "pre-filled count");
    release(&pre);

    /* Short error buffers: a terminated prefix, nothing written past errlen. */
    {
        size_t errlen = 1 + size % 24;
        char small[40];
        memset(small, 0x7E, sizeof small);
        vsi_problem *p = vsi_problem_new();
        vsi_status st = vsi_parse_buffer(name, (const char *)data, size, p, small, errlen);
        vsi_problem_free(p);
        REQUIRE(st == base.st, "status %d with a short buffer, %d without", (int)st, (int)base.st);
        size_t want = strlen(base.err);
        if (want > errlen - 1) want = errlen - 1;
        REQUIRE(strlen(small) == want && memcmp(small, base.err, want) == 0,
                "short buffer holds '%s' for '%s'", small, base.err);
        for (size_t i = errlen; i < sizeof small; i++)
            REQUIRE(small[i] == 0x7E, "byte %zu written past errlen %zu", i, errlen);
        p = vsi_problem_new();
        REQUIRE(vsi_parse_buffer(name, (const char *)data, size, p, NULL, 0) == base.st,
                "status without an error buffer");
        vsi_problem_free(p);
        p = vsi_problem_new();
        small[0] = 0x7E;
        REQUIRE(vsi_parse_buffer(name, (const char *)data, size, p, small, 0) == base.st,
                "status with errlen 0");
        REQUIRE(small[0] == 0x7E, "errlen 0 written");
        vsi_problem_free(p);
    }

    /* The file reader agrees with the memory reader. */
    {
        FILE *fp = fopen(name, "wb");
        REQUIRE(fp != NULL, "cannot create %s", name);
        REQUIRE(fwrite(data, 1, size, fp) == size && fclose(fp) == 0, "cannot write %s", name);
        outcome f;
        memset(&f, 0, sizeof f);
        f.p = vsi_problem_new();
        f.st = vsi_parse_file_ex(name, 0, f.p, &f.info, f.err, sizeof f.err);
        remove(name);
        check_outcome(&f, name, 0, 0);
        REQUIRE(f.st == base.st && strcmp(f.err, base.err) == 0, "file: %d '%s'; memory: %d '%s'",
                (int)f.st, f.err, (int)base.st, base.err);
        if (base.st == VSI_OK) {
            REQUIRE(f.info.count == base.info.count && f.info.line_count == base.info.line_count &&
                        f.info.domain_line == base.info.domain_line &&
                        memcmp(f.info.lines, base.info.lines, base.info.count * sizeof(size_t)) == 0,
                    "file and memory info differ");
            REQUIRE(same_constraints(&f, &base), "file and memory constraints differ");
        }
        release(&f);
    }

    release(&base);
    return 0;
}
