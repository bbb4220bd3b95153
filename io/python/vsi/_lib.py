"""Finding and loading libvsi, and its C declarations (core/vsi.h) for ctypes.

Where the library is looked for, first found wins:
  1. the environment variable VSI_LIBRARY (a path to libvsi.so*);
  2. next to this module: a libvsi.so* copied into the package directory
     (a bundle, e.g. the Blender add-on's);
  3. the installed library, at the path relative to this package that
     ``cmake --install`` records in _install.py;
  4. the build tree of a source checkout: <checkout>/build/libvsi.so;
  5. the system's loader (ctypes.util.find_library("vsi")).
"""
import ctypes
import ctypes.util
import glob
import os

_HERE = os.path.dirname(os.path.abspath(__file__))


def candidates():
    """The library paths tried, in order (see the module's docstring)."""
    out = []
    env = os.environ.get("VSI_LIBRARY")
    if env:
        return [env]  # an explicit choice is never second-guessed
    out += sorted(glob.glob(os.path.join(_HERE, "libvsi.so*")))
    try:
        from . import _install  # written by the CMake install rule

        out.append(os.path.normpath(os.path.join(_HERE, _install.LIBRARY)))
    except ImportError:
        pass
    checkout = os.path.normpath(os.path.join(_HERE, "..", "..", ".."))
    out.append(os.path.join(checkout, "build", "libvsi.so"))
    sysname = ctypes.util.find_library("vsi")
    if sysname:
        out.append(sysname)
    return out


def load():
    tried = []
    for path in candidates():
        if os.sep in path and not os.path.exists(path):
            tried.append(path + " (missing)")
            continue
        try:
            lib = ctypes.CDLL(path)
        except OSError as e:
            tried.append("%s (%s)" % (path, e))
            continue
        try:
            declare(lib)
        except AttributeError as e:
            tried.append("%s (not libvsi: %s)" % (path, e))
            continue
        lib._vsi_path = path
        return lib
    raise ImportError(
        "vsi: cannot load libvsi; tried: " + "; ".join(tried) +
        ". Set VSI_LIBRARY to the path of libvsi.so (docs/vfx.md, 'Python').")


# ---- C declarations --------------------------------------------------------

c_double3 = ctypes.c_double * 3
c_int3 = ctypes.c_int * 3


class ConstraintInfo(ctypes.Structure):
    _fields_ = [("kind", ctypes.c_int), ("position", c_double3),
                ("direction", c_double3), ("normal", c_double3)]


class ProgressInfo(ctypes.Structure):
    _fields_ = [("stage", ctypes.c_int), ("iteration", ctypes.c_int),
                ("max_iterations", ctypes.c_int), ("time", ctypes.c_double),
                ("e_total", ctypes.c_double), ("e_normal", ctypes.c_double),
                ("e_point", ctypes.c_double), ("area", ctypes.c_double),
                ("max_speed", ctypes.c_double), ("mean_speed", ctypes.c_double),
                ("rays_hit", ctypes.c_int), ("rays_total", ctypes.c_int),
                ("elapsed_seconds", ctypes.c_double)]


class SummaryC(ctypes.Structure):
    _fields_ = [("stop_reason", ctypes.c_int), ("converged", ctypes.c_int),
                ("iterations", ctypes.c_int), ("init_iterations", ctypes.c_int),
                ("coarse_levels", ctypes.c_int), ("coarse_iterations", ctypes.c_int),
                ("init_used", ctypes.c_int), ("smoothing_used", ctypes.c_int),
                ("voxel_size", ctypes.c_double),
                ("domain_min", c_double3), ("domain_max", c_double3),
                ("active_voxels", ctypes.c_uint64), ("grid_bytes", ctypes.c_uint64),
                ("e_total", ctypes.c_double), ("e_normal", ctypes.c_double),
                ("e_point", ctypes.c_double), ("area", ctypes.c_double),
                ("volume", ctypes.c_double),
                ("max_point_residual_voxels", ctypes.c_double),
                ("mean_angle_deg", ctypes.c_double), ("max_angle_deg", ctypes.c_double),
                ("rays_hit", ctypes.c_int), ("rays_total", ctypes.c_int),
                ("seconds_init", ctypes.c_double), ("seconds_flow", ctypes.c_double),
                ("fault", ctypes.c_char * 256), ("fault_code", ctypes.c_int)]


class EnergyC(ctypes.Structure):
    _fields_ = [("iteration", ctypes.c_int), ("time", ctypes.c_double),
                ("e_total", ctypes.c_double), ("e_normal", ctypes.c_double),
                ("e_point", ctypes.c_double), ("area", ctypes.c_double),
                ("volume", ctypes.c_double), ("max_speed", ctypes.c_double),
                ("mean_speed", ctypes.c_double), ("rays_hit", ctypes.c_int)]


class ResidualC(ctypes.Structure):
    _fields_ = [("kind", ctypes.c_int), ("phi_voxels", ctypes.c_double),
                ("hit", ctypes.c_int), ("hit_position", c_double3),
                ("depth", ctypes.c_double), ("angle_deg", ctypes.c_double),
                ("surface_normal", c_double3)]


class RenderOptions(ctypes.Structure):
    _fields_ = [("width", ctypes.c_int), ("height", ctypes.c_int),
                ("draw_constraints", ctypes.c_int), ("has_camera", ctypes.c_int),
                ("eye", c_double3), ("target", c_double3), ("up", c_double3),
                ("fov_deg", ctypes.c_double)]


class ParseInfo(ctypes.Structure):
    _fields_ = [("first_index", ctypes.c_size_t), ("count", ctypes.c_size_t),
                ("lines", ctypes.POINTER(ctypes.c_size_t)),
                ("points", ctypes.c_size_t), ("normals", ctypes.c_size_t),
                ("speculars", ctypes.c_size_t), ("contours", ctypes.c_size_t),
                ("domain_line", ctypes.c_size_t), ("line_count", ctypes.c_size_t)]


PROGRESS_FN = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.POINTER(ProgressInfo), ctypes.c_void_p)

_P = ctypes.c_void_p  # vsi_problem *, vsi_result * (opaque)
_S = ctypes.c_int     # vsi_status
_D3 = ctypes.POINTER(ctypes.c_double)
_SZ = ctypes.POINTER(ctypes.c_size_t)
_I3 = ctypes.POINTER(ctypes.c_int)
_STR = ctypes.c_char_p

_DECLS = {
    "vsi_version_string": (_STR, []),
    "vsi_openvdb_version": (_STR, []),
    "vsi_last_error": (_STR, []),
    "vsi_status_string": (_STR, [_S]),
    "vsi_problem_new": (_P, []),
    "vsi_problem_free": (None, [_P]),
    "vsi_add_point": (_S, [_P, _D3, _SZ]),
    "vsi_add_normal": (_S, [_P, _D3, _D3, _D3, _SZ]),
    "vsi_add_specular": (_S, [_P, _D3, _D3, _D3, _SZ]),
    "vsi_add_contour": (_S, [_P, _D3, _D3, _D3, _SZ]),
    "vsi_set_domain": (_S, [_P, _D3, _D3]),
    "vsi_constraint_count": (ctypes.c_size_t, [_P]),
    "vsi_get_constraint": (_S, [_P, ctypes.c_size_t, ctypes.POINTER(ConstraintInfo)]),
    "vsi_set_param": (_S, [_P, ctypes.c_int, ctypes.c_double]),
    "vsi_get_param": (ctypes.c_double, [_P, ctypes.c_int]),
    "vsi_param_bounds": (_S, [ctypes.c_int, _D3, _D3, _D3]),
    "vsi_param_name": (_STR, [ctypes.c_int]),
    "vsi_init_name": (_STR, [ctypes.c_int]),
    "vsi_smoothing_name": (_STR, [ctypes.c_int]),
    "vsi_point_term_name": (_STR, [ctypes.c_int]),
    "vsi_constraint_kind_name": (_STR, [ctypes.c_int]),
    "vsi_fault_name": (_STR, [ctypes.c_int]),
    "vsi_reset_params": (None, [_P]),
    "vsi_set_init_vdb": (_S, [_P, _STR]),
    "vsi_solve": (_S, [_P, PROGRESS_FN, ctypes.c_void_p, ctypes.POINTER(_P)]),
    "vsi_result_free": (None, [_P]),
    "vsi_stop_reason_string": (_STR, [ctypes.c_int]),
    "vsi_result_summary": (_S, [_P, ctypes.POINTER(SummaryC)]),
    "vsi_result_energy_count": (ctypes.c_size_t, [_P]),
    "vsi_result_energy": (_S, [_P, ctypes.c_size_t, ctypes.POINTER(EnergyC)]),
    "vsi_result_residual_count": (ctypes.c_size_t, [_P]),
    "vsi_result_residual": (_S, [_P, ctypes.c_size_t, ctypes.POINTER(ResidualC)]),
    "vsi_result_sample": (_S, [_P, _D3, _D3]),
    "vsi_result_copy_dense": (_S, [_P, _I3, _I3, ctypes.POINTER(ctypes.c_float)]),
    "vsi_result_index_bounds": (_S, [_P, _I3, _I3]),
    "vsi_result_write_vdb_ex": (_S, [_P, _STR, ctypes.c_uint]),
    "vsi_result_write_mesh": (_S, [_P, _STR, ctypes.c_int]),
    "vsi_result_write_report_ex": (_S, [_P, _STR, _STR, ctypes.c_uint]),
    "vsi_render_options_default": (None, [ctypes.POINTER(RenderOptions)]),
    "vsi_result_render": (_S, [_P, _STR, ctypes.POINTER(RenderOptions)]),
    "vsi_result_read_vdb": (_S, [_STR, _P, ctypes.POINTER(_P)]),
    "vsi_vdb_describe": (_S, [_STR, ctypes.POINTER(ctypes.c_void_p)]),
    "vsi_free": (None, [ctypes.c_void_p]),
}

# The constraint-file reader (io/parse.c; in libvsi from issue 12 on): optional,
# Problem.from_file says so when the library lacks it.
_PARSE_DECLS = {
    "vsi_parse_file_ex": (_S, [_STR, ctypes.c_uint, _P, ctypes.POINTER(ParseInfo),
                               ctypes.c_char_p, ctypes.c_size_t]),
    "vsi_parse_buffer_ex": (_S, [_STR, ctypes.c_char_p, ctypes.c_size_t, ctypes.c_uint, _P,
                                 ctypes.POINTER(ParseInfo), ctypes.c_char_p, ctypes.c_size_t]),
    "vsi_parse_info_free": (None, [ctypes.POINTER(ParseInfo)]),
}


def declare(lib):
    for name, (res, args) in _DECLS.items():
        f = getattr(lib, name)  # AttributeError: not a libvsi
        f.restype = res
        f.argtypes = args
    lib._has_parser = all(hasattr(lib, n) for n in _PARSE_DECLS)
    if lib._has_parser:
        for name, (res, args) in _PARSE_DECLS.items():
            f = getattr(lib, name)
            f.restype = res
            f.argtypes = args
