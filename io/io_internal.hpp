// Helpers shared by the io/ writers (implemented in io/files.cpp); never
// installed. io/ includes core/, never the other way round.
#pragma once

#include "vsi.h"

#include <functional>
#include <string>

namespace vsi {

// Creates a temporary file beside `path`, runs `write` on its name and renames
// it onto `path` when `write` returns ""; otherwise removes it. `write`
// returns what went wrong; a std::exception it throws counts as a failure
// with its what() as the reason (std::bad_alloc and non-standard exceptions
// are rethrown, the temporary removed). On failure the error is set to
// "cannot write '<path>': <reason>" and VSI_ERR_IO returned.
vsi_status writeThroughTemp(const std::string &path,
                            const std::function<std::string(const std::string &tmp)> &write);

// The sRGB transfer function of a linear value, clamped to [0, 1] (io/png.cpp).
double toSRGB(double linear);

// Writes an 8-bit PNG (io/png.cpp): channels 1 (grey), 3 (RGB) or 4 (RGBA),
// rows top to bottom, tagged sRGB unless srgb is false. Returns what went
// wrong, "" on success.
std::string writePng8(const std::string &path, int w, int h, int channels,
                      const unsigned char *pixels, bool srgb = true);

// The lower-case extension of a path, with the dot (".ply"); "" if none.
std::string fileExtension(const std::string &path);

} // namespace vsi
