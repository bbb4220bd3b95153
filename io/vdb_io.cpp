// .vdb output and input: vsi_result_write_vdb, vsi_result_read_vdb,
// vsi_set_init_vdb (the file read here, the problem changed by core's
// setInitGrid), vsi_vdb_describe, vsi_free.
//
// The file holds one FloatGrid "surface", class level set (and, with
// VSI_WRITE_FOG, a fog-volume FloatGrid "density" made from it), with the grid's
// linear uniform voxel-size transform, active-mask + Blosc compression (as
// Houdini writes level sets; Houdini, Blender and vdb_print read it) and
// plain metadata types only (string, int32, double, vec3d). Keys
// (docs/report.md):
//   vsi_version                       string
//   vsi_param_<name>                  int32 for integer parameters, else double
//   vsi_stop_reason, vsi_init_used, vsi_smoothing_used, vsi_fault,
//   vsi_fault_code (only after a fault)                             string
//   vsi_converged, vsi_iterations, vsi_init_iterations, vsi_coarse_levels,
//   vsi_coarse_iterations,
//   vsi_rays_hit, vsi_rays_total      int32
//   vsi_e_total, vsi_e_normal, vsi_e_point, vsi_area, vsi_volume (closed surfaces only),
//   vsi_max_point_residual_voxels, vsi_mean_angle_deg, vsi_max_angle_deg,
//   vsi_seconds_init, vsi_seconds_flow                               double
//   vsi_domain_min, vsi_domain_max    vec3d
// vsi_param_threads and vsi_seconds_* only with VSI_WRITE_TIMINGS: without
// it the file is a function of the result alone (byte-identical whatever the
// thread count and across runs), the header's UUID included (setContentUuid).
#include "error.hpp"
#include "internal.hpp"
#include "io_internal.hpp"
#include "summary.hpp"

#include <openvdb/io/File.h>
#include <openvdb/io/Stream.h>
#include <openvdb/tools/LevelSetMeasure.h>
#include <openvdb/tools/LevelSetUtil.h>

#include <boost/uuid/name_generator_sha1.hpp>
#include <boost/uuid/uuid_io.hpp>

#include <atomic>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fcntl.h>
#include <fstream>
#include <limits>
#include <memory>
#include <new>
#include <sstream>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

namespace vsi {

// ---- reading -------------------------------------------------------------------

namespace {

std::string quoted(const char *path) { return std::string("'") + path + "'"; }

struct VdbContents {
    openvdb::GridPtrVecPtr grids;
    openvdb::MetaMap::Ptr fileMeta;
    std::string version; // "10.0/224"
    uint32_t fileVersion = 0;
};

// Reads a whole .vdb file. io::Stream over an ifstream that throws on a short
// read: io::File silently returns partial grids from a truncated file, and
// its delayed loading would defer (or crash on) the missing bytes. Sets the
// error ("cannot read 'p': ...") and returns VSI_ERR_IO on any failure.
vsi_status readVdbFile(const char *path, VdbContents &out) {
    struct stat st;
    if (::stat(path, &st) != 0) {
        const int e = errno;
        return setError(VSI_ERR_IO, "cannot read " + quoted(path) + ": " + std::strerror(e));
    }
    if (S_ISDIR(st.st_mode))
        return setError(VSI_ERR_IO, "cannot read " + quoted(path) + ": it is a directory");
    std::ifstream is(path, std::ios::binary);
    if (!is) {
        const int e = errno;
        return setError(VSI_ERR_IO, "cannot read " + quoted(path) + ": " + std::strerror(e));
    }
    openvdb::initialize();
    try {
        is.exceptions(std::ios::failbit | std::ios::badbit);
        openvdb::io::Stream stream(is, /*delayLoad=*/false);
        out.grids = stream.getGrids();
        out.fileMeta = stream.getMetadata();
        out.version = stream.version();
        out.fileVersion = stream.fileVersion();
    } catch (const std::ios_base::failure &) {
        return setError(VSI_ERR_IO, "cannot read " + quoted(path) +
                                        ": truncated or not a .vdb file (it ends too early)");
    } catch (const openvdb::Exception &e) {
        return setError(VSI_ERR_IO, "cannot read " + quoted(path) + ": not a valid .vdb file (" +
                                        e.what() + ")");
    }
    if (!out.grids) out.grids = std::make_shared<openvdb::GridPtrVec>();
    return VSI_OK;
}

// Reads the level set of `path`: the grid named "surface" if it is a float
// level set, else the first float level set; it must have cubic voxels.
vsi_status readLevelSet(const char *path, openvdb::FloatGrid::Ptr &out) {
    VdbContents vdb;
    if (vsi_status st = readVdbFile(path, vdb)) return st;
    const openvdb::GridPtrVec &grids = *vdb.grids;
    openvdb::FloatGrid::Ptr grid;
    std::ostringstream seen;
    for (size_t i = 0; i < grids.size(); ++i) {
        const openvdb::GridBase::Ptr &g = grids[i];
        seen << (i ? ", " : "") << "'" << g->getName() << "' (" << g->valueType() << ", "
             << openvdb::GridBase::gridClassToString(g->getGridClass()) << ")";
        openvdb::FloatGrid::Ptr f = openvdb::gridPtrCast<openvdb::FloatGrid>(g);
        if (!f || f->getGridClass() != openvdb::GRID_LEVEL_SET) continue;
        if (!grid || (f->getName() == "surface" && grid->getName() != "surface")) grid = f;
    }
    if (!grid) {
        const std::string list = seen.str();
        return setError(VSI_ERR_IO,
                        "cannot read " + quoted(path) + ": the file holds no float level-set grid" +
                            (list.empty() ? std::string(" (no grids)") : " (grids: " + list + ")"));
    }
    const std::string name = grid->getName();
    if (!grid->transform().isLinear() || !grid->hasUniformVoxels()) {
        const openvdb::Vec3d vs = grid->voxelSize();
        std::ostringstream m;
        m << "cannot read " << quoted(path) << ": grid '" << name
          << "' has a non-uniform or non-linear transform (voxel size " << vs.x() << " x " << vs.y()
          << " x " << vs.z() << ", map " << grid->transform().mapType()
          << "); vsi needs cubic voxels";
        return setError(VSI_ERR_IO, m.str());
    }
    const double h = grid->voxelSize()[0];
    if (!(h > 0) || !std::isfinite(h))
        return setError(VSI_ERR_IO, "cannot read " + quoted(path) + ": grid '" + name +
                                        "' has an invalid voxel size");
    out = grid;
    return VSI_OK;
}

// A numeric metadata value as a double (int32/int64/float/double/bool).
bool metaNumber(const openvdb::MetaMap &m, const std::string &key, double &v) {
    if (auto d = m.getMetadata<openvdb::DoubleMetadata>(key)) {
        v = d->value();
        return true;
    }
    if (auto f = m.getMetadata<openvdb::FloatMetadata>(key)) {
        v = f->value();
        return true;
    }
    if (auto i = m.getMetadata<openvdb::Int32Metadata>(key)) {
        v = i->value();
        return true;
    }
    if (auto l = m.getMetadata<openvdb::Int64Metadata>(key)) {
        v = double(l->value());
        return true;
    }
    if (auto b = m.getMetadata<openvdb::BoolMetadata>(key)) {
        v = b->value() ? 1 : 0;
        return true;
    }
    return false;
}

bool metaString(const openvdb::MetaMap &m, const std::string &key, std::string &s) {
    if (auto p = m.getMetadata<openvdb::StringMetadata>(key)) {
        s = p->value();
        return true;
    }
    return false;
}

// The summary from a grid's metadata; what is absent is derived from the grid
// (voxel size, bounds, active voxels, bytes, area, volume) or marked unknown:
// NaN energies, 0 iterations, not converged (VSI_STOP_MAX_ITERATIONS),
// init VSI_INIT_USER (the surface came from a file), smoothing AUTO.
void summaryFromGrid(const openvdb::FloatGrid &g, vsi_summary &s) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    s = vsi_summary{};
    s.stop_reason = VSI_STOP_MAX_ITERATIONS;
    s.init_used = VSI_INIT_USER;
    s.smoothing_used = VSI_SMOOTH_AUTO;
    s.e_total = s.e_normal = s.e_point = s.area = s.volume = nan;
    s.max_point_residual_voxels = s.mean_angle_deg = s.max_angle_deg = nan;
    s.seconds_init = s.seconds_flow = 0;

    const openvdb::MetaMap &m = g;
    std::string str;
    double v;
    if (metaString(m, "vsi_stop_reason", str))
        for (int i = 0; i <= VSI_STOP_SETTLED; ++i)
            if (str == vsi_stop_reason_string(vsi_stop_reason(i)))
                s.stop_reason = vsi_stop_reason(i);
    if (metaString(m, "vsi_init_used", str))
        for (int i = 0; i < VSI_INIT_COUNT_; ++i)
            if (str == vsi_init_name(vsi_init(i))) s.init_used = vsi_init(i);
    if (metaString(m, "vsi_smoothing_used", str))
        for (int i = 0; i < VSI_SMOOTH_COUNT_; ++i)
            if (str == vsi_smoothing_name(vsi_smoothing(i))) s.smoothing_used = vsi_smoothing(i);
    if (metaString(m, "vsi_fault", str)) {
        std::strncpy(s.fault, str.c_str(), sizeof(s.fault) - 1);
        s.fault[sizeof(s.fault) - 1] = '\0';
    }
    if (metaString(m, "vsi_fault_code", str))
        for (int i = 0; i < VSI_FAULT_COUNT_; ++i)
            if (str == vsi_fault_name(vsi_fault(i))) s.fault_code = vsi_fault(i);
    s.converged = metaNumber(m, "vsi_converged", v)
                      ? (v != 0)
                      : (s.stop_reason == VSI_STOP_CONVERGED || s.stop_reason == VSI_STOP_SETTLED);
    if (metaNumber(m, "vsi_iterations", v)) s.iterations = int(v);
    if (metaNumber(m, "vsi_init_iterations", v)) s.init_iterations = int(v);
    if (metaNumber(m, "vsi_coarse_levels", v)) s.coarse_levels = int(v);
    if (metaNumber(m, "vsi_coarse_iterations", v)) s.coarse_iterations = int(v);
    if (metaNumber(m, "vsi_rays_hit", v)) s.rays_hit = int(v);
    if (metaNumber(m, "vsi_rays_total", v)) s.rays_total = int(v);
    struct {
        const char *key;
        double *dst;
    } dbl[] = {{"vsi_e_total", &s.e_total},
               {"vsi_e_normal", &s.e_normal},
               {"vsi_e_point", &s.e_point},
               {"vsi_area", &s.area},
               {"vsi_volume", &s.volume},
               {"vsi_max_point_residual_voxels", &s.max_point_residual_voxels},
               {"vsi_mean_angle_deg", &s.mean_angle_deg},
               {"vsi_max_angle_deg", &s.max_angle_deg},
               {"vsi_seconds_init", &s.seconds_init},
               {"vsi_seconds_flow", &s.seconds_flow}};
    for (auto &e : dbl)
        if (metaNumber(m, e.key, v)) *e.dst = v;

    s.voxel_size = g.voxelSize()[0];
    s.active_voxels = g.activeVoxelCount();
    s.grid_bytes = g.memUsage();
    const openvdb::CoordBBox ib = g.evalActiveVoxelBoundingBox();
    openvdb::Vec3d lo(0.0), hi(0.0);
    if (!ib.empty()) {
        const openvdb::BBoxd wb =
            g.transform().indexToWorld(openvdb::BBoxd(ib.min().asVec3d(), ib.max().asVec3d()));
        lo = wb.min();
        hi = wb.max();
    }
    auto dmin = m.getMetadata<openvdb::Vec3DMetadata>("vsi_domain_min");
    auto dmax = m.getMetadata<openvdb::Vec3DMetadata>("vsi_domain_max");
    if (dmin && dmax) {
        lo = dmin->value();
        hi = dmax->value();
    }
    for (int k = 0; k < 3; ++k) {
        s.domain_min[k] = std::min(lo[k], hi[k]);
        s.domain_max[k] = std::max(lo[k], hi[k]);
    }
    // A foreign level set: measure it.
    if (std::isnan(s.area) || std::isnan(s.volume)) {
        try {
            if (std::isnan(s.area)) s.area = openvdb::tools::levelSetArea(g, true);
            if (std::isnan(s.volume))
                s.volume =
                    enclosedVolume(g, domainIndexBox(s.domain_min, s.domain_max, g.voxelSize()[0]));
        } catch (const openvdb::Exception &) {
            // an empty or odd level set: leave them unknown
        }
    }
}

void setParamsFromGrid(const openvdb::FloatGrid &g, Params &p) {
    const openvdb::MetaMap &m = g;
    for (int k = 0; k < VSI_PARAM_COUNT_; ++k) {
        const ParamSpec &spec = paramSpec(vsi_param(k));
        double v;
        if (metaNumber(m, std::string("vsi_param_") + spec.name, v) && std::isfinite(v) &&
            v >= spec.lo && v <= spec.hi)
            p.v[size_t(k)] = v;
    }
}

// OpenVDB puts a random UUID in every .vdb header (io::Archive::writeHeader
// draws a fresh one into its mutable boost::uuids mUuid; no API chooses it),
// so two writes of the same grid differ in 36 bytes. This replaces it, in the
// finished file, by the name-based UUID (RFC 4122 version 5, SHA-1) of the
// file's own bytes with the nil UUID in its place, under the namespace
// kVdbUuidNamespace: the same content gets the same UUID, and different
// content a different one, which is what OpenVDB uses it for
// (Archive::isIdentical: has the file changed since it was read).
// Header (file format 222 and later; this OpenVDB writes 224): int64 magic,
// uint32 file version, uint32 library major and minor, char has-grid-offsets,
// then the UUID as 36 ASCII characters, 8-4-4-4-12 hex digits. A header that
// does not look like that is left as written. Returns "" or what went wrong.
constexpr size_t kUuidOffset = 8 + 4 + 4 + 4 + 1, kUuidLength = 36;
const boost::uuids::uuid kVdbUuidNamespace = {{0xe0, 0x0c, 0x5d, 0x43, 0x29, 0x50, 0x46, 0x6a, 0x87,
                                               0xe3, 0x3f, 0xad, 0x74, 0x64, 0x64, 0x06}};

bool looksLikeUuid(const char *u) {
    for (size_t i = 0; i < kUuidLength; ++i) {
        const bool dash = i == 8 || i == 13 || i == 18 || i == 23;
        if (dash ? u[i] != '-' : !std::isxdigit(static_cast<unsigned char>(u[i]))) return false;
    }
    return true;
}

std::string setContentUuid(const std::string &path) {
    const int fd = ::open(path.c_str(), O_RDWR | O_CLOEXEC);
    if (fd < 0) return std::strerror(errno);
    struct stat st;
    if (::fstat(fd, &st) != 0) {
        const int e = errno;
        ::close(fd);
        return std::strerror(e);
    }
    const size_t size = size_t(st.st_size);
    if (size < kUuidOffset + kUuidLength) {
        ::close(fd);
        return "";
    }
    void *map = ::mmap(nullptr, size, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
    if (map == MAP_FAILED) {
        const int e = errno;
        ::close(fd);
        return std::string("cannot map the file to set its UUID: ") + std::strerror(e);
    }
    char *bytes = static_cast<char *>(map);
    int64_t magic = 0;
    uint32_t format = 0;
    std::memcpy(&magic, bytes, sizeof magic);
    std::memcpy(&format, bytes + sizeof magic, sizeof format);
    char *uuid = bytes + kUuidOffset;
    if (magic == openvdb::OPENVDB_MAGIC &&
        format >= openvdb::OPENVDB_FILE_VERSION_NODE_MASK_COMPRESSION && looksLikeUuid(uuid)) {
        const std::string nil = boost::uuids::to_string(boost::uuids::uuid{{0}});
        std::memcpy(uuid, nil.data(), kUuidLength);
        const boost::uuids::name_generator_sha1 gen(kVdbUuidNamespace);
        const std::string u = boost::uuids::to_string(gen(bytes, size));
        std::memcpy(uuid, u.data(), kUuidLength);
    }
    std::string err;
    if (::munmap(map, size) != 0) err = std::strerror(errno);
    if (::close(fd) != 0 && err.empty()) err = std::strerror(errno);
    return err;
}

} // namespace
} // namespace vsi

using namespace vsi;

extern "C" {

vsi_status vsi_result_write_vdb(const vsi_result *r, const char *path) {
    return vsi_result_write_vdb_ex(r, path, VSI_WRITE_TIMINGS);
}

vsi_status vsi_result_write_vdb_ex(const vsi_result *r, const char *path, unsigned flags) {
    return guarded("vsi_result_write_vdb", [&]() -> vsi_status {
        if (!r) return setError(VSI_ERR_INVALID_ARGUMENT, "vsi_result_write_vdb: result is NULL");
        if (!path) return setError(VSI_ERR_INVALID_ARGUMENT, "vsi_result_write_vdb: path is NULL");
        if (!r->grid)
            return setError(VSI_ERR_INVALID_ARGUMENT,
                            "vsi_result_write_vdb: the result has no grid");
        if (fileExtension(path) != ".vdb")
            return setError(VSI_ERR_INVALID_ARGUMENT, "cannot write '" + std::string(path) +
                                                          "': a level set is written as .vdb");
        if (!r->grid->transform().isLinear() || !r->grid->hasUniformVoxels())
            return setError(VSI_ERR_INTERNAL,
                            "vsi_result_write_vdb: the grid's transform is not a uniform scale");
        openvdb::initialize();

        // A shallow copy (shares the tree) that carries our metadata only.
        openvdb::GridBase::Ptr g = r->grid->copyGrid();
        g->clearMetadata();
        g->setName("surface");
        g->setGridClass(openvdb::GRID_LEVEL_SET);
        g->setCreator("vsi " VSI_VERSION_STRING);
        g->setSaveFloatAsHalf(false);

        auto str = [&](const char *k, const std::string &v) {
            g->insertMeta(k, openvdb::StringMetadata(v));
        };
        auto i32 = [&](const char *k, long long v) {
            if (v >= std::numeric_limits<int32_t>::min() &&
                v <= std::numeric_limits<int32_t>::max())
                g->insertMeta(k, openvdb::Int32Metadata(int32_t(v)));
            else
                g->insertMeta(k, openvdb::DoubleMetadata(double(v)));
        };
        auto dbl = [&](const char *k, double v) { g->insertMeta(k, openvdb::DoubleMetadata(v)); };

        const bool timings = (flags & VSI_WRITE_TIMINGS) != 0;
        str("vsi_version", VSI_VERSION_STRING);
        for (int k = 0; k < VSI_PARAM_COUNT_; ++k) {
            if (k == VSI_PARAM_THREADS && !timings) continue;
            const ParamSpec &spec = paramSpec(vsi_param(k));
            const std::string key = std::string("vsi_param_") + spec.name;
            const double v = r->params[vsi_param(k)];
            if (spec.integer && std::isfinite(v) && std::fabs(v) < 2147483647.0)
                i32(key.c_str(), std::llround(v));
            else
                dbl(key.c_str(), v);
        }
        const vsi_summary &s = r->summary;
        str("vsi_stop_reason", vsi_stop_reason_string(s.stop_reason));
        i32("vsi_converged", s.converged ? 1 : 0);
        i32("vsi_iterations", s.iterations);
        i32("vsi_init_iterations", s.init_iterations);
        i32("vsi_coarse_levels", s.coarse_levels);
        i32("vsi_coarse_iterations", s.coarse_iterations);
        str("vsi_init_used", nameOrUnknown(vsi_init_name(s.init_used)));
        str("vsi_smoothing_used", nameOrUnknown(vsi_smoothing_name(s.smoothing_used)));
        dbl("vsi_e_total", s.e_total);
        dbl("vsi_e_normal", s.e_normal);
        dbl("vsi_e_point", s.e_point);
        dbl("vsi_area", s.area);
        if (!std::isnan(s.volume)) dbl("vsi_volume", s.volume); // an open surface has none
        dbl("vsi_max_point_residual_voxels", s.max_point_residual_voxels);
        dbl("vsi_mean_angle_deg", s.mean_angle_deg);
        dbl("vsi_max_angle_deg", s.max_angle_deg);
        i32("vsi_rays_hit", s.rays_hit);
        i32("vsi_rays_total", s.rays_total);
        if (timings) {
            dbl("vsi_seconds_init", s.seconds_init);
            dbl("vsi_seconds_flow", s.seconds_flow);
        }
        g->insertMeta("vsi_domain_min", openvdb::Vec3DMetadata(openvdb::Vec3d(
                                            s.domain_min[0], s.domain_min[1], s.domain_min[2])));
        g->insertMeta("vsi_domain_max", openvdb::Vec3DMetadata(openvdb::Vec3d(
                                            s.domain_max[0], s.domain_max[1], s.domain_max[2])));
        const size_t faultLen = strnlen(s.fault, sizeof(s.fault));
        if (faultLen) str("vsi_fault", std::string(s.fault, faultLen));
        if (s.fault_code != VSI_FAULT_NONE) str("vsi_fault_code", vsi_fault_name(s.fault_code));

        openvdb::GridCPtrVec grids{g};
        if (flags & VSI_WRITE_FOG) {
            // A deep copy: sdfToFogVolume rewrites the tree in place. Its
            // cutoff is the band's half-width, the background.
            openvdb::FloatGrid::Ptr fog = r->grid->deepCopy();
            fog->clearMetadata();
            openvdb::tools::sdfToFogVolume(*fog, fog->background());
            fog->setName("density");
            fog->setGridClass(openvdb::GRID_FOG_VOLUME);
            fog->setCreator("vsi " VSI_VERSION_STRING);
            fog->setSaveFloatAsHalf(false);
            grids.push_back(fog);
        }
        openvdb::MetaMap fileMeta;
        fileMeta.insertMeta("creator", openvdb::StringMetadata("vsi " VSI_VERSION_STRING));
        return writeThroughTemp(path, [&](const std::string &tmp) -> std::string {
            openvdb::io::File file(tmp);
            uint32_t comp = openvdb::io::COMPRESS_ACTIVE_MASK;
            // OpenVDB never zips level sets (Archive::setGridCompression drops
            // ZIP for them): Blosc, as Houdini writes them, when available.
            if (openvdb::io::Archive::hasBloscCompression())
                comp |= openvdb::io::COMPRESS_BLOSC;
            else if (openvdb::io::Archive::hasZLibCompression())
                comp |= openvdb::io::COMPRESS_ZIP;
            file.setCompression(comp);
            file.write(grids, fileMeta);
            file.close();
            struct stat st;
            if (::stat(tmp.c_str(), &st) != 0 || st.st_size <= 0)
                return "the .vdb file came out empty (disk full?)";
            return setContentUuid(tmp);
        });
    });
}

vsi_status vsi_result_read_vdb(const char *path, const vsi_problem *problem, vsi_result **out) {
    return guarded("vsi_result_read_vdb", [&]() -> vsi_status {
        if (out) *out = nullptr;
        if (!path) return setError(VSI_ERR_INVALID_ARGUMENT, "vsi_result_read_vdb: path is NULL");
        if (!out) return setError(VSI_ERR_INVALID_ARGUMENT, "vsi_result_read_vdb: out is NULL");
        openvdb::FloatGrid::Ptr grid;
        if (vsi_status st = readLevelSet(path, grid)) return st;
        std::unique_ptr<vsi_result_s> r(new vsi_result_s);
        grid->setName("surface");
        r->grid = grid;
        if (problem) r->params = problem->params;
        setParamsFromGrid(*grid, r->params);
        summaryFromGrid(*grid, r->summary);
        if (problem) {
            r->constraints = problem->constraints;
            r->residuals = computeResiduals(*grid, r->constraints);
            summariseResiduals(r->residuals, r->summary);
        }
        *out = r.release();
        return VSI_OK;
    });
}

vsi_status vsi_set_init_vdb(vsi_problem *p, const char *path) {
    return guarded("vsi_set_init_vdb", [&]() -> vsi_status {
        if (!p) return setError(VSI_ERR_INVALID_ARGUMENT, "vsi_set_init_vdb: problem is NULL");
        if (!path) return setError(VSI_ERR_INVALID_ARGUMENT, "vsi_set_init_vdb: path is NULL");
        openvdb::FloatGrid::Ptr grid;
        if (vsi_status st = readLevelSet(path, grid)) return st;
        setInitGrid(*p, grid);
        return VSI_OK;
    });
}

vsi_status vsi_vdb_describe(const char *path, char **text) {
    return guarded("vsi_vdb_describe", [&]() -> vsi_status {
        if (text) *text = nullptr;
        if (!path) return setError(VSI_ERR_INVALID_ARGUMENT, "vsi_vdb_describe: path is NULL");
        if (!text) return setError(VSI_ERR_INVALID_ARGUMENT, "vsi_vdb_describe: text is NULL");
        VdbContents vdb;
        if (vsi_status st = readVdbFile(path, vdb)) return st;
        std::ostringstream o;
        o.precision(9);
        {
            const openvdb::GridPtrVecPtr &grids = vdb.grids;
            const openvdb::MetaMap::Ptr &fmeta = vdb.fileMeta;
            const size_t n = grids->size();
            o << "file " << quoted(path) << ": OpenVDB " << vdb.version << " (file format "
              << vdb.fileVersion << "), " << n << (n == 1 ? " grid" : " grids") << "\n";
            auto metaLines = [&o](const openvdb::MetaMap &m, const char *indent) {
                for (auto it = m.beginMeta(); it != m.endMeta(); ++it)
                    o << indent << it->first << " (" << it->second->typeName()
                      << ") = " << it->second->str() << "\n";
            };
            if (fmeta && fmeta->metaCount()) {
                o << "file metadata:\n";
                metaLines(*fmeta, "  ");
            }
            for (size_t i = 0; i < n; ++i) {
                const openvdb::GridBase &g = *(*grids)[i];
                o << "grid " << i << " '" << g.getName() << "': " << g.type() << " ("
                  << g.valueType() << "), class "
                  << openvdb::GridBase::gridClassToString(g.getGridClass()) << "\n";
                const openvdb::Vec3d vs = g.voxelSize();
                o << "  voxel size: ";
                if (g.hasUniformVoxels())
                    o << vs.x() << " (uniform)";
                else
                    o << vs.x() << " x " << vs.y() << " x " << vs.z() << " (non-uniform)";
                o << ", transform " << g.transform().mapType() << "\n";
                if (auto fg = openvdb::gridConstPtrCast<openvdb::FloatGrid>((*grids)[i]))
                    o << "  background: " << fg->background() << "\n";
                o << "  active voxels: " << g.activeVoxelCount() << "\n";
                const openvdb::CoordBBox ib = g.evalActiveVoxelBoundingBox();
                if (ib.empty()) {
                    o << "  bounds: empty\n";
                } else {
                    const openvdb::BBoxd wb = g.transform().indexToWorld(
                        openvdb::BBoxd(ib.min().asVec3d(), ib.max().asVec3d()));
                    o << "  index bounds: [" << ib.min().x() << " " << ib.min().y() << " "
                      << ib.min().z() << "] .. [" << ib.max().x() << " " << ib.max().y() << " "
                      << ib.max().z() << "]\n";
                    o << "  world bounds: [" << wb.min().x() << " " << wb.min().y() << " "
                      << wb.min().z() << "] .. [" << wb.max().x() << " " << wb.max().y() << " "
                      << wb.max().z() << "]\n";
                }
                o << "  memory: " << g.memUsage() << " bytes\n";
                if (g.metaCount()) {
                    o << "  metadata:\n";
                    metaLines(g, "    ");
                }
            }
        }
        const std::string s = o.str();
        char *buf = static_cast<char *>(std::malloc(s.size() + 1));
        if (!buf) return setError(VSI_ERR_OUT_OF_MEMORY, "vsi_vdb_describe: out of memory");
        std::memcpy(buf, s.c_str(), s.size() + 1);
        *text = buf;
        return VSI_OK;
    });
}

void vsi_free(void *ptr) { std::free(ptr); }

} // extern "C"
