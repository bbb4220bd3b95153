// Writing through a temporary file and file extensions, for every io/
// writer (io_internal.hpp).
#include "io_internal.hpp"

#include "error.hpp"

#include <atomic>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <fcntl.h>
#include <new>
#include <sys/stat.h>
#include <unistd.h>

namespace vsi {

vsi_status writeThroughTemp(const std::string &path,
                            const std::function<std::string(const std::string &tmp)> &write) {
    if (path.empty()) return setError(VSI_ERR_INVALID_ARGUMENT, "the output path is empty");
    const size_t slash = path.find_last_of('/');
    const std::string dir =
        (slash == std::string::npos) ? std::string() : path.substr(0, slash + 1);
    const std::string base = (slash == std::string::npos) ? path : path.substr(slash + 1);
    if (base.empty() || base == "." || base == "..")
        return setError(VSI_ERR_INVALID_ARGUMENT, "'" + path + "' names a directory, not a file");

    static std::atomic<unsigned> counter{0};
    const std::string tmp = dir + "." + base + ".tmp." + std::to_string(long(::getpid())) + "." +
                            std::to_string(counter.fetch_add(1));
    const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
    if (fd < 0) {
        const int e = errno;
        return setError(VSI_ERR_IO, "cannot write '" + path + "': " + std::strerror(e));
    }
    ::close(fd);

    std::string err;
    try {
        err = write(tmp);
    } catch (const std::bad_alloc &) {
        ::unlink(tmp.c_str());
        throw;
    } catch (const std::exception &e) {
        err = e.what();
        if (err.empty()) err = "write failed";
    } catch (...) {
        ::unlink(tmp.c_str());
        throw;
    }
    if (err.empty()) {
        struct stat st;
        if (::stat(tmp.c_str(), &st) != 0)
            err = std::strerror(errno);
        else if (::rename(tmp.c_str(), path.c_str()) != 0)
            err = std::strerror(errno);
    }
    if (!err.empty()) {
        ::unlink(tmp.c_str());
        return setError(VSI_ERR_IO, "cannot write '" + path + "': " + err);
    }
    return VSI_OK;
}

std::string fileExtension(const std::string &path) {
    const size_t slash = path.find_last_of('/');
    const size_t dot = path.find_last_of('.');
    if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return "";
    std::string e = path.substr(dot);
    for (char &c : e) c = char(std::tolower(static_cast<unsigned char>(c)));
    return e;
}

} // namespace vsi
