/*
 * parse.h — the constraint-file reader of the `vsi` program (C11, vsi.h only).
 *
 * A constraint file is text, one record a line:
 *
 *   point    X Y Z
 *   normal   OX OY OZ  DX DY DZ  NX NY NZ
 *   specular OX OY OZ  DX DY DZ  LX LY LZ
 *   contour  OX OY OZ  DX DY DZ  TX TY TZ
 *   domain   MINX MINY MINZ  MAXX MAXY MAXZ      (optional, at most once)
 *
 * '#' starts a comment that runs to the end of the line; blank lines are
 * fine; fields are separated by spaces or tabs; lines end in LF or CRLF; a
 * UTF-8 byte-order mark at the start is skipped. Numbers are finite decimal
 * floats (strtod syntax without hex, inf or nan) with |x| <= 1e15; numbers
 * too small for a double round to the nearest one (a denormal or 0), so
 * 1e-310 is a number — the library then judges the vector it is part of.
 * Lines are at most VSI_PARSE_MAX_LINE bytes, not counting the line end.
 *
 * The reader refuses, with "NAME:LINE: what is wrong" (docs/cli.md lists the
 * messages): an unknown keyword, a wrong number of fields, a field that is
 * not a finite decimal number or out of range, a line that is too long,
 * bytes that are not text (NUL, control characters, invalid UTF-8), a record
 * the library refuses (its vsi_last_error() message, e.g. a zero-length
 * direction or a light parallel to the ray), an exact duplicate of an
 * earlier record (both line numbers), a second domain record, a point
 * outside the domain; and, for the whole file, "NAME: no constraints" and —
 * unless VSI_PARSE_ALLOW_NO_POINTS is given — a file without any point.
 * Nothing is skipped: parsing stops at the first error.
 *
 * Constraints are added to the caller's problem with vsi_add_* and
 * vsi_set_domain. On an error the problem may hold the records before the
 * bad line: discard it.
 */
#ifndef VSI_PARSE_H
#define VSI_PARSE_H

#include <stddef.h>

#include "vsi.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Longest line accepted, in bytes, without the line end. */
#define VSI_PARSE_MAX_LINE 4096

/** Flags of vsi_parse_file_ex / vsi_parse_buffer_ex. */
enum {
    /* Accept a file with ray constraints but no point: the caller gives the
     * depth another way (an initial surface, `vsi reconstruct --init F.vdb`). */
    VSI_PARSE_ALLOW_NO_POINTS = 1u
};

/** What a successful parse found; filled by the _ex variants. */
typedef struct vsi_parse_info {
    size_t first_index;   /* index of the first constraint added by this parse */
    size_t count;         /* constraints added */
    size_t *lines;        /* lines[k]: line of constraint first_index + k (malloc'ed) */
    size_t points, normals, speculars, contours;
    size_t domain_line;   /* line of the domain record, 0 if none */
    size_t line_count;    /* lines read */
} vsi_parse_info;

/** Frees info->lines and zeroes *info. NULL is a no-op. */
void vsi_parse_info_free(vsi_parse_info *info);

/** Reads the constraint file at path ("-" is standard input, named
 *  "<stdin>" in messages) into p. Returns VSI_OK; VSI_ERR_INVALID_ARGUMENT
 *  for bad content; VSI_ERR_IO if the file cannot be opened or read;
 *  VSI_ERR_OUT_OF_MEMORY. On failure err (if not NULL) holds the message,
 *  truncated to errlen - 1 bytes. Equivalent to vsi_parse_file_ex with
 *  flags 0 and no info. */
vsi_status vsi_parse_file(const char *path, vsi_problem *p, char *err, size_t errlen);

/** The same from memory: data[0..len) need not be NUL-terminated and may
 *  hold any bytes; name is used in messages. */
vsi_status vsi_parse_buffer(const char *name, const char *data, size_t len, vsi_problem *p,
                            char *err, size_t errlen);

/** As above with flags (VSI_PARSE_*) and, if info is not NULL, a description
 *  of what was read (free it with vsi_parse_info_free; on failure *info is
 *  zeroed and holds nothing to free). */
vsi_status vsi_parse_file_ex(const char *path, unsigned flags, vsi_problem *p,
                             vsi_parse_info *info, char *err, size_t errlen);
vsi_status vsi_parse_buffer_ex(const char *name, const char *data, size_t len, unsigned flags,
                               vsi_problem *p, vsi_parse_info *info, char *err, size_t errlen);

/** The problem's check that the point constraints fix the depth: fails with
 *  "NAME: no point constraint (...)" when p holds no VSI_POINT. The parser
 *  runs it unless VSI_PARSE_ALLOW_NO_POINTS is given. */
vsi_status vsi_parse_require_points(const char *name, const vsi_problem *p, char *err,
                                    size_t errlen);

/** How a token reads as a number. */
typedef enum vsi_number_status {
    VSI_NUMBER_OK = 0,
    VSI_NUMBER_SYNTAX,      /* not a number at all ("abc", "1.2.3", "") */
    VSI_NUMBER_NOT_DECIMAL, /* hexadecimal ("0x1p3") */
    VSI_NUMBER_NOT_FINITE,  /* nan, inf, infinity */
    VSI_NUMBER_RANGE        /* overflows a double, or |x| > 1e15 */
} vsi_number_status;

/** Parses a whole NUL-terminated token as a finite decimal number with the
 *  rules above (also used for the program's option values). Independent of
 *  the C locale's decimal point. */
vsi_number_status vsi_parse_number(const char *token, double *out);

/** Largest magnitude a number may have (1e15, as the library). */
#define VSI_PARSE_MAX_ABS 1e15

#ifdef __cplusplus
}
#endif
#endif /* VSI_PARSE_H */
