/*
 * errors.c — the program's messages: "vsi: error: ...", the library's last
 * message with staging paths shown as the user's, small string tests.
 */
#include "cli.h"

double now_seconds(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

void fail_msg(const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    fputs("vsi: error: ", stderr);
    vfprintf(stderr, fmt, ap);
    fputc('\n', stderr);
    va_end(ap);
}

/* msg with every occurrence of `from` (a staging path) shown as `to` (the
 * output the user asked for); msg itself if from or to is NULL. */
const char *path_shown(const char *msg, const char *from, const char *to) {
    static char buf[4 * PATH_MAX];
    if (!from || !*from || !to) return msg;
    size_t fl = strlen(from), tl = strlen(to), w = 0;
    for (const char *r = msg; *r && w + 1 < sizeof buf;) {
        if (strncmp(r, from, fl) == 0 && w + tl + 1 < sizeof buf) {
            memcpy(buf + w, to, tl);
            w += tl;
            r += fl;
        } else {
            buf[w++] = *r++;
        }
    }
    buf[w] = '\0';
    return buf;
}

/* The library's last message, staging paths shown as the user's (path_shown). */
const char *lib_error(const char *from, const char *to) {
    const char *msg = vsi_last_error();
    if (!msg || !*msg) return "unknown error";
    return path_shown(msg, from, to);
}

/* "PATH: message", unless the library's message names the path already. */
void fail_path(const char *path, const char *msg) {
    if (strstr(msg, path))
        fail_msg("%s", msg);
    else
        fail_msg("%s: %s", path, msg);
}

void errf(char *err, size_t n, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(err, n, fmt, ap);
    va_end(ap);
}

/* Case-insensitive (ASCII) suffix test: the library picks formats by the
 * lower-cased extension, so "OUT.PNG" is a PNG. */
int ends_with_ci(const char *s, const char *suffix) {
    size_t n = strlen(s), m = strlen(suffix);
    if (n < m) return 0;
    for (size_t i = 0; i < m; i++) {
        char a = s[n - m + i], b = suffix[i];
        if (a >= 'A' && a <= 'Z') a = (char)(a - 'A' + 'a');
        if (a != b) return 0;
    }
    return 1;
}
