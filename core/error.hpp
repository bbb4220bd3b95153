// The last-error message (vsi_last_error) and the one exception guard of the
// C entry points: no C++ exception crosses vsi.h. Light: no OpenVDB.
#pragma once

#include "vsi.h"

#include <exception>
#include <new>
#include <string>

namespace vsi {

// Thread-local last error (vsi_last_error). Returns the status for chaining.
vsi_status setError(vsi_status s, const std::string &msg);
void clearError();

// Sets the last error to "[fn: ]what[detail]" without ever throwing (it runs
// inside catch handlers); returns s. Implemented in core/problem.cpp.
vsi_status setErrorNoThrow(vsi_status s, const char *fn, const char *what,
                           const char *detail = "") noexcept;

// Runs an entry point's body: std::bad_alloc -> VSI_ERR_OUT_OF_MEMORY, any
// other exception -> VSI_ERR_INTERNAL, the message prefixed by "FN: " when
// fn is given.
template <typename F> vsi_status guarded(const char *fn, F &&body) noexcept {
    try {
        return body();
    } catch (const std::bad_alloc &) {
        return setErrorNoThrow(VSI_ERR_OUT_OF_MEMORY, fn, "out of memory");
    } catch (const std::exception &e) {
        return setErrorNoThrow(VSI_ERR_INTERNAL, fn, "internal error: ", e.what());
    } catch (...) {
        return setErrorNoThrow(VSI_ERR_INTERNAL, fn, "internal error: unknown exception");
    }
}

// The same without a prefix.
template <typename F> vsi_status guarded(F &&body) noexcept {
    return guarded(nullptr, static_cast<F &&>(body));
}

} // namespace vsi
