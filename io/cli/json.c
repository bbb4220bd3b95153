/*
 * json.c — a growable string with JSON string escaping, for the report's
 * run object (the library writes the rest of the report).
 */
#include "cli.h"

void sb_putn(sbuf *b, const char *s, size_t n) {
    if (b->oom) return;
    if (b->len + n + 1 > b->cap) {
        size_t ncap = b->cap ? b->cap : 256;
        while (ncap < b->len + n + 1) ncap *= 2;
        char *ns = realloc(b->s, ncap);
        if (!ns) {
            b->oom = 1;
            return;
        }
        b->s = ns;
        b->cap = ncap;
    }
    memcpy(b->s + b->len, s, n);
    b->len += n;
    b->s[b->len] = '\0';
}

void sb_puts(sbuf *b, const char *s) { sb_putn(b, s, strlen(s)); }

void sb_printf(sbuf *b, const char *fmt, ...) {
    char tmp[256];
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(tmp, sizeof tmp, fmt, ap);
    va_end(ap);
    if (n < 0) return;
    if ((size_t)n < sizeof tmp) {
        sb_putn(b, tmp, (size_t)n);
        return;
    }
    char *big = malloc((size_t)n + 1);
    if (!big) {
        b->oom = 1;
        return;
    }
    va_start(ap, fmt);
    vsnprintf(big, (size_t)n + 1, fmt, ap);
    va_end(ap);
    sb_putn(b, big, (size_t)n);
    free(big);
}

/* A JSON string: quotes, escapes, and U+FFFD for bytes that are not UTF-8
 * (a path may hold any bytes; the report must stay valid JSON). */
void sb_json_string(sbuf *b, const char *s) {
    const unsigned char *u = (const unsigned char *)(s ? s : "");
    sb_putn(b, "\"", 1);
    while (*u) {
        unsigned c = *u;
        if (c == '"' || c == '\\') {
            char e[2] = {'\\', (char)c};
            sb_putn(b, e, 2);
            u++;
        } else if (c < 0x20 || c == 0x7f) {
            sb_printf(b, "\\u%04x", c);
            u++;
        } else if (c < 0x80) {
            sb_putn(b, (const char *)u, 1);
            u++;
        } else {
            size_t len = c >= 0xC2 && c <= 0xDF   ? 2
                         : c >= 0xE0 && c <= 0xEF ? 3
                         : c >= 0xF0 && c <= 0xF4 ? 4
                                                  : 0;
            size_t ok = len;
            for (size_t j = 1; j < len && ok; j++)
                if ((u[j] & 0xC0) != 0x80) ok = 0;
            if (ok) {
                unsigned cp = c & (len == 2 ? 0x1F : len == 3 ? 0x0F : 0x07);
                for (size_t j = 1; j < len; j++) cp = (cp << 6) | (u[j] & 0x3F);
                if ((len == 3 && cp < 0x800) || (len == 4 && (cp < 0x10000 || cp > 0x10FFFF)) ||
                    (cp >= 0xD800 && cp <= 0xDFFF))
                    ok = 0;
            }
            if (ok) {
                sb_putn(b, (const char *)u, len);
                u += len;
            } else {
                sb_puts(b, "\\ufffd");
                u++;
            }
        }
    }
    sb_putn(b, "\"", 1);
}
