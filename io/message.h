/* The readers' error messages (parse.c, colmap.c, highlights.c, image.cpp): one
 * formatter, writing into the caller's err buffer when it has one. Internal:
 * not exported (core/vsi.map exports vsi_* only). */
#ifndef VSI_IO_MESSAGE_H
#define VSI_IO_MESSAGE_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

#ifdef __GNUC__
__attribute__((format(printf, 3, 4)))
#endif
void vsiio_set_err(char *err, size_t errlen, const char *fmt, ...);

#ifdef __cplusplus
}
#endif

#endif
