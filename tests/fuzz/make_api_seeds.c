/*
 * make_api_seeds.c — writes seed programs for fuzz_api from constraint
 * files (the .txt files in examples/). Plain C, no library: records are
 * read with a minimal reader (keyword + numbers, '#' comments) and emitted
 * as the opcodes of fuzz_api_ops.h with every number as a raw 8-byte double.
 *
 *   make_api_seeds OUTDIR FILE...
 *
 * For each FILE (NAME.txt) it writes OUTDIR/NAME.all (every record, then
 * parameter settings and a validation), and OUTDIR/NAME.K for the first
 * record of each kind found (K = point, normal, ...; the first ray record
 * also as the other two ray kinds), so that short programs exist for every
 * record opcode. Exit 1 if nothing could be written.
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fuzz_api_ops.h"

typedef struct buf {
    unsigned char *d;
    size_t n, cap;
} buf;

static void put(buf *b, unsigned char c)
{
    if (b->n == b->cap) {
        b->cap = b->cap ? b->cap * 2 : 1024;
        b->d = realloc(b->d, b->cap);
        if (!b->d) exit(2);
    }
    b->d[b->n++] = c;
}

static void put_double(buf *b, double v)
{
    uint64_t u;
    memcpy(&u, &v, sizeof u);
    put(b, FUZZ_DOUBLE_RAW);
    for (int i = 7; i >= 0; i--) put(b, (unsigned char)(u >> (8 * i)));
}

static int write_file(const char *dir, const char *base, const char *suffix, const buf *b)
{
    char path[4096];
    snprintf(path, sizeof path, "%s/%s.%s", dir, base, suffix);
    FILE *fp = fopen(path, "wb");
    if (!fp) {
        perror(path);
        return 0;
    }
    int ok = fwrite(b->d, 1, b->n, fp) == b->n;
    ok = fclose(fp) == 0 && ok;
    return ok;
}

/* One record as an opcode program; returns 0 if the line is not a record. */
static int emit_record(buf *b, char *line)
{
    static const struct {
        const char *name;
        int op, n;
    } K[] = {{"point", OP_POINT, 3},       {"normal", OP_NORMAL, 9}, {"specular", OP_SPECULAR, 9},
             {"contour", OP_CONTOUR, 9}, {"domain", OP_DOMAIN, 6}};
    char *hash = strchr(line, '#');
    if (hash) *hash = '\0';
    char kw[16];
    int off = 0;
    if (sscanf(line, "%15s%n", kw, &off) != 1) return 0;
    for (size_t k = 0; k < sizeof K / sizeof K[0]; k++) {
        if (strcmp(kw, K[k].name) != 0) continue;
        double v[9];
        char *s = line + off;
        for (int i = 0; i < K[k].n; i++) {
            char *end;
            v[i] = strtod(s, &end);
            if (end == s) return 0;
            s = end;
        }
        /* point: V3; domain: V3 min, mode, V3 max; rays: V3 O, V3 D, mode, V3. */
        int before_mode = K[k].op == OP_POINT ? 3 : K[k].op == OP_DOMAIN ? 3 : 6;
        put(b, (unsigned char)K[k].op);
        for (int i = 0; i < before_mode; i++) put_double(b, v[i]);
        if (K[k].op != OP_POINT) put(b, 0); /* mode 0: the vector as given */
        for (int i = before_mode; i < K[k].n; i++) put_double(b, v[i]);
        return K[k].op + 1;
    }
    return 0;
}

int main(int argc, char **argv)
{
    if (argc < 3) {
        fprintf(stderr, "usage: %s OUTDIR FILE...\n", argv[0]);
        return 1;
    }
    int written = 0;
    for (int f = 2; f < argc; f++) {
        FILE *fp = fopen(argv[f], "r");
        if (!fp) {
            perror(argv[f]);
            continue;
        }
        const char *slash = strrchr(argv[f], '/');
        char base[256];
        snprintf(base, sizeof base, "%s", slash ? slash + 1 : argv[f]);
        char *dot = strrchr(base, '.');
        if (dot && dot != base) *dot = '\0';
        buf all = {0};
        int seen[OP_COUNT] = {0};
        char line[8192];
        while (fgets(line, sizeof line, fp)) {
            char copy[8192];
            memcpy(copy, line, sizeof copy);
            int r = emit_record(&all, line);
            if (r && !seen[r - 1]) {
                seen[r - 1] = 1;
                buf one = {0};
                emit_record(&one, copy);
                put(&one, OP_VALIDATE);
                put(&one, 0);
                static const char *const NAMES[] = {"point", "normal", "specular", "contour",
                                                    "domain"};
                written += write_file(argv[1], base, NAMES[r - 1], &one);
                /* The first ray record also as the other two ray kinds (the
                 * examples have specular records only). */
                int op = r - 1;
                if (op == OP_NORMAL || op == OP_SPECULAR || op == OP_CONTOUR)
                    for (int k = OP_NORMAL; k <= OP_CONTOUR; k++)
                        if (k != op && !seen[k]) {
                            one.d[0] = (unsigned char)k;
                            written += write_file(argv[1], base, NAMES[k], &one);
                        }
                free(one.d);
            }
        }
        fclose(fp);
        if (all.n == 0) continue;
        /* Parameters the CLI sets (resolution, alpha; mode 6: a D follows),
         * reads, a validation. */
        put(&all, OP_SET_PARAM), put(&all, 1 /* resolution */), put(&all, 6), put_double(&all, 64);
        put(&all, OP_SET_PARAM), put(&all, 0 /* alpha */), put(&all, 6), put_double(&all, 0.1);
        put(&all, OP_GET_PARAM), put(&all, 1);
        put(&all, OP_GET_CONSTRAINT), put(&all, 0);
        put(&all, OP_VALIDATE), put(&all, 0);
        written += write_file(argv[1], base, "all", &all);
        free(all.d);
    }
    return written ? 0 : 1;
}
