"""vsi: variational surface interpolation from sparse points and normals, in Python.

A ctypes binding of libvsi's C API (core/vsi.h), standard library only;
numpy, when installed, is accepted for every vector and array argument and
returned by Result.mesh(), Result.sample() of many points and Result.dense().

    import vsi
    p = vsi.Problem.from_file("examples/window.txt")
    p.params["resolution"] = 128          # bounds: vsi.param_bounds("resolution")
    r = p.solve(progress=lambda info: None)   # return True to stop
    r.write_vdb("window.vdb", fog=True)   # grids "surface" (level set) + "density" (fog)
    verts, tris = r.mesh()
    print(r.summary.stop_reason, r.residuals[0].phi_voxels)

Errors are VsiError subclasses carrying the library's message (InvalidArgument
is also a ValueError, IOError_ an OSError, ...); wrong Python types raise
TypeError. How the library is found: vsi._lib (VSI_LIBRARY, the package
directory, the install record, the build tree, the system loader).
"""
import dataclasses
import math
import numbers
import os
import signal
import tempfile
import threading
import ctypes
import json
import struct

from . import _lib as _c

try:  # optional
    if os.environ.get("VSI_NO_NUMPY"):
        raise ImportError
    import numpy as _np
except ImportError:
    _np = None

_L = _c.load()

__all__ = ["Problem", "Result", "Progress", "Summary", "Residual", "Energy",
           "VsiError", "InvalidArgument", "OutOfMemory", "IOError_", "NumericalError",
           "InternalError", "param_names", "param_bounds", "read_vdb", "describe_vdb",
           "version", "library_path"]

__version__ = _L.vsi_version_string().decode()

# ---- errors ----------------------------------------------------------------


class VsiError(Exception):
    """A failed libvsi call: .status (vsi_status, int) and the library's message."""

    def __init__(self, message, status=5):
        super().__init__(message)
        self.status = status
        self.result = None  # NumericalError: the last good state, when there is one


class InvalidArgument(VsiError, ValueError):
    """VSI_ERR_INVALID_ARGUMENT: a bad constraint, parameter, file content or handle."""


class OutOfMemory(VsiError, MemoryError):
    """VSI_ERR_OUT_OF_MEMORY: allocation failed, or the estimate exceeds the limit."""


class IOError_(VsiError, OSError):
    """VSI_ERR_IO: a file could not be read or written."""


class NumericalError(VsiError, ArithmeticError):
    """VSI_ERR_NUMERICAL: the flow failed; .result holds the last good state if any."""


class InternalError(VsiError):
    """VSI_ERR_INTERNAL: a bug in libvsi."""


_ERRORS = {1: InvalidArgument, 2: OutOfMemory, 3: IOError_, 4: NumericalError, 5: InternalError}


def _error(status, message=None):
    if message is None:
        m = _L.vsi_last_error()
        message = m.decode("utf-8", "replace") if m else ""
    if not message:
        message = (_L.vsi_status_string(status) or b"error").decode()
    return _ERRORS.get(status, VsiError)(message, status)


def _check(status):
    if status != 0:
        raise _error(status)


# ---- argument conversion -----------------------------------------------------


def _number(v, what):
    """A Python or numpy real (not bool, not str) as a float; NaN passes (the
    library refuses it with its own message)."""
    if isinstance(v, bool) or not isinstance(v, numbers.Real):
        raise TypeError("%s: expected a real number, got %s" % (what, type(v).__name__))
    try:
        return float(v)
    except (OverflowError, ValueError) as e:
        raise InvalidArgument("%s: %s" % (what, e), 1) from None


def _vec3(v, what):
    if v is None or isinstance(v, (str, bytes, bytearray, dict, set)) or isinstance(v, numbers.Number):
        raise TypeError("%s: expected 3 numbers, got %s" % (what, type(v).__name__))
    if _np is not None and isinstance(v, _np.ndarray):
        if v.shape != (3,):
            raise InvalidArgument("%s: expected 3 numbers, got an array of shape %s"
                                  % (what, v.shape), 1)
        v = v.tolist()
    try:
        items = list(v)
    except TypeError:
        raise TypeError("%s: expected 3 numbers, got %s" % (what, type(v).__name__)) from None
    if len(items) != 3:
        raise InvalidArgument("%s: expected 3 numbers, got %d" % (what, len(items)), 1)
    return _c.c_double3(*[_number(x, "%s[%d]" % (what, i)) for i, x in enumerate(items)])


def _rows(a, width, what):
    """An N x width array-like as a list of rows (numpy arrays accepted)."""
    if _np is not None and isinstance(a, _np.ndarray):
        if a.ndim != 2 or a.shape[1] != width:
            raise InvalidArgument("%s: expected an N x %d array, got shape %s"
                                  % (what, width, a.shape), 1)
        return a.tolist()
    if a is None or isinstance(a, (str, bytes)):
        raise TypeError("%s: expected a sequence of %d-vectors" % (what, width))
    return list(a)


def _path(p, what="path"):
    if isinstance(p, os.PathLike):
        p = os.fspath(p)
    if isinstance(p, str):
        p = os.fsencode(p)
    if not isinstance(p, bytes):
        raise TypeError("%s: expected a str or os.PathLike, got %s" % (what, type(p).__name__))
    if b"\0" in p:
        raise InvalidArgument("%s: contains a NUL character" % what, 1)
    if not p:
        raise InvalidArgument("%s: is empty" % what, 1)
    return p


# ---- parameters --------------------------------------------------------------


def _name_table(fn):
    """fn(0), fn(1), ... up to its first NULL: the library's name tables."""
    names = []
    k = 0
    while True:
        n = fn(k)
        if not n:
            break
        names.append(n.decode())
        k += 1
    return names


_PARAMS = _name_table(_L.vsi_param_name)
_PARAM_KEY = {n: i for i, n in enumerate(_PARAMS)}
# Enumerated parameters also take their value names (vsi.h's enums).
ENUMS = {
    "init": _name_table(_L.vsi_init_name),
    "smoothing": _name_table(_L.vsi_smoothing_name),
    "point_term": _name_table(_L.vsi_point_term_name),
}
KINDS = _name_table(_L.vsi_constraint_kind_name)
FAULTS = _name_table(_L.vsi_fault_name)
STOP_REASONS = ["converged", "max_iterations", "cancelled", "fault", "settled"]
WRITE_TIMINGS, WRITE_FOG = 1, 2
PARSE_ALLOW_NO_POINTS = 1


def param_names():
    """The parameter names, in vsi_param order."""
    return list(_PARAMS)


def _key(name):
    if not isinstance(name, str):
        raise TypeError("parameter name: expected a str, got %s" % type(name).__name__)
    try:
        return _PARAM_KEY[name]
    except KeyError:
        raise KeyError("unknown parameter %r (known: %s)" % (name, ", ".join(_PARAMS))) from None


def param_bounds(name):
    """(lowest, highest, default) of a parameter."""
    lo, hi, de = ctypes.c_double(), ctypes.c_double(), ctypes.c_double()
    _check(_L.vsi_param_bounds(_key(name), lo, hi, de))
    return lo.value, hi.value, de.value


def _enum_value(name, value):
    if isinstance(value, str):
        if name not in ENUMS:
            raise TypeError("parameter %r takes a number, got %r" % (name, value))
        try:
            return float(ENUMS[name].index(value.lower()))
        except ValueError:
            raise InvalidArgument("parameter %r: %r is not one of %s"
                                  % (name, value, ", ".join(ENUMS[name])), 1) from None
    return _number(value, "parameter %r" % name)


class Params:
    """A problem's parameters by name: p.params["alpha"] = 0.2; dict(p.params)."""

    def __init__(self, problem):
        self._p = problem

    def __getitem__(self, name):
        k = _key(name)
        with self._p._use() as h:
            return _L.vsi_get_param(h, k)

    def __setitem__(self, name, value):
        self._p.set_param(name, value)

    def __iter__(self):
        return iter(_PARAMS)

    def __len__(self):
        return len(_PARAMS)

    def __contains__(self, name):
        return name in _PARAM_KEY

    def keys(self):
        return list(_PARAMS)

    def items(self):
        return [(n, self[n]) for n in _PARAMS]

    def update(self, other=(), **kw):
        for n, v in dict(other, **kw).items():
            self[n] = v

    def __repr__(self):
        return "Params(%s)" % ", ".join("%s=%g" % kv for kv in self.items())


# ---- handles -------------------------------------------------------------------


class _Handle:
    """An owned libvsi pointer. Calls run inside _use() (any number at once,
    from any thread); close() frees it only when no call is running, and
    every later call raises InvalidArgument instead of touching freed memory."""

    _free = None
    _what = "handle"

    def __init__(self, ptr):
        self._ptr = ptr
        self._users = 0
        self._lock = threading.Lock()

    class _Use:
        def __init__(self, h, exclusive):
            self.h, self.exclusive = h, exclusive

        def __enter__(self):
            h = self.h
            with h._lock:
                if not h._ptr:
                    raise InvalidArgument("this %s has been closed" % h._what, 1)
                if self.exclusive and h._users:
                    raise VsiError("this %s is in use by a solve or another call; "
                                   "it cannot change now" % h._what, 1)
                h._users += 1
                return h._ptr

        def __exit__(self, *exc):
            with self.h._lock:
                self.h._users -= 1
            return False

    def _use(self, exclusive=False):
        return _Handle._Use(self, exclusive)

    def close(self):
        """Frees the library object now (also done when garbage-collected)."""
        with self._lock:
            if self._users:
                raise VsiError("this %s is in use and cannot be closed now" % self._what, 1)
            ptr, self._ptr = self._ptr, None
        if ptr:
            type(self)._free(ptr)

    @property
    def closed(self):
        return not self._ptr

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def __del__(self):
        try:
            if getattr(self, "_ptr", None) and not self._users:
                type(self)._free(self._ptr)
                self._ptr = None
        except Exception:
            pass


@dataclasses.dataclass(frozen=True)
class Constraint:
    kind: str
    position: tuple
    direction: tuple
    normal: tuple


@dataclasses.dataclass(frozen=True)
class Progress:
    """What the progress callback receives (vsi_progress); stage 'init' or 'flow'."""
    stage: str
    iteration: int
    max_iterations: int
    time: float
    e_total: float
    e_normal: float
    e_point: float
    area: float
    max_speed: float
    mean_speed: float
    rays_hit: int
    rays_total: int
    elapsed_seconds: float


class Problem(_Handle):
    """Constraints, an optional domain and parameters (vsi_problem)."""

    _free = _L.vsi_problem_free
    _what = "problem"

    def __init__(self, **params):
        ptr = _L.vsi_problem_new()
        if not ptr:
            raise OutOfMemory("vsi_problem_new: out of memory", 2)
        super().__init__(ptr)
        self.params = Params(self)
        self.lines = []        # from_file: the line of each constraint
        self.domain_line = 0
        self.params.update(params)

    # -- reading constraint files
    @classmethod
    def from_file(cls, path, allow_no_points=False, **params):
        """Reads a constraint file (docs/cli.md's format); errors name FILE:LINE."""
        p = cls(**params)
        p._parse(_path(path), None, allow_no_points)
        return p

    @classmethod
    def from_string(cls, text, name="<string>", allow_no_points=False, **params):
        """The same from a str or bytes of the file's content."""
        if isinstance(text, str):
            text = text.encode("utf-8")
        if not isinstance(text, (bytes, bytearray)):
            raise TypeError("text: expected str or bytes, got %s" % type(text).__name__)
        p = cls(**params)
        p._parse(_path(name, "name"), bytes(text), allow_no_points)
        return p

    def _parse(self, path, data, allow_no_points):
        if not _L._has_parser:
            raise VsiError("%s has no constraint-file reader (vsi_parse_file_ex): build a "
                           "libvsi that includes io/parse.c" % _L._vsi_path, 5)
        flags = PARSE_ALLOW_NO_POINTS if allow_no_points else 0
        info = _c.ParseInfo()
        err = ctypes.create_string_buffer(4096)
        with self._use(exclusive=True) as h:
            if data is None:
                st = _L.vsi_parse_file_ex(path, flags, h, info, err, len(err))
            else:
                st = _L.vsi_parse_buffer_ex(path, data, len(data), flags, h, info, err, len(err))
        if st != 0:
            raise _error(st, err.value.decode("utf-8", "replace"))
        try:
            self.lines = [info.lines[k] for k in range(info.count)] if info.lines else []
            self.domain_line = info.domain_line
        finally:
            _L.vsi_parse_info_free(info)

    # -- constraints
    def _add(self, fn, *vecs):
        idx = ctypes.c_size_t()
        with self._use(exclusive=True) as h:
            st = fn(h, *vecs, idx)
            if st != 0:
                raise _error(st)
        return idx.value

    def add_point(self, xyz):
        """The surface passes through xyz. Returns the constraint's index."""
        return self._add(_L.vsi_add_point, _vec3(xyz, "point"))

    def add_points(self, points):
        """Many points (an N x 3 array or a sequence of 3-vectors); their indices."""
        return [self.add_point(x) for x in _rows(points, 3, "points")]

    def add_normal(self, origin, direction, normal):
        """A ray O + tD and the outward normal where it first meets the surface."""
        return self._add(_L.vsi_add_normal, _vec3(origin, "origin"),
                         _vec3(direction, "direction"), _vec3(normal, "normal"))

    def add_specular(self, origin, direction, light):
        """A ray and the light direction of a highlight seen along it (eq. 1)."""
        return self._add(_L.vsi_add_specular, _vec3(origin, "origin"),
                         _vec3(direction, "direction"), _vec3(light, "light"))

    def add_contour(self, origin, direction, tangent):
        """A ray grazing an apparent contour with image tangent t (eq. 2)."""
        return self._add(_L.vsi_add_contour, _vec3(origin, "origin"),
                         _vec3(direction, "direction"), _vec3(tangent, "tangent"))

    def set_domain(self, lo, hi):
        """The domain box in world units (min < max on every axis)."""
        a, b = _vec3(lo, "domain min"), _vec3(hi, "domain max")
        with self._use(exclusive=True) as h:
            _check(_L.vsi_set_domain(h, a, b))

    def set_init_vdb(self, path):
        """The initial surface from a .vdb level set (sets params['init'] = 'user')."""
        pb = _path(path)
        with self._use(exclusive=True) as h:
            _check(_L.vsi_set_init_vdb(h, pb))

    def __len__(self):
        with self._use() as h:
            return _L.vsi_constraint_count(h)

    def constraint(self, i):
        if isinstance(i, bool) or not isinstance(i, numbers.Integral):
            raise TypeError("constraint index: expected an int")
        if not 0 <= i < len(self):
            raise InvalidArgument("constraint index %d out of range [0, %d)" % (i, len(self)), 1)
        info = _c.ConstraintInfo()
        with self._use() as h:
            _check(_L.vsi_get_constraint(h, int(i), info))
        return Constraint(_name(KINDS, info.kind),
                          tuple(info.position), tuple(info.direction), tuple(info.normal))

    @property
    def constraints(self):
        return [self.constraint(i) for i in range(len(self))]

    # -- parameters
    def set_param(self, name, value):
        """Sets a parameter by name; enums also by value name ('init': 'sphere')."""
        k = _key(name)
        v = _enum_value(name, value)
        with self._use(exclusive=True) as h:
            _check(_L.vsi_set_param(h, k, v))

    def get_param(self, name):
        return self.params[name]

    def reset_params(self):
        with self._use(exclusive=True) as h:
            _L.vsi_reset_params(h)

    # -- solving
    def solve(self, progress=None):
        """Runs the method; returns a Result.

        progress(info: Progress) is called after every iteration, on the
        calling thread; returning True stops the solve at that iteration (the
        result's stop_reason is then 'cancelled'). An exception raised by the
        callback, or a KeyboardInterrupt (Ctrl-C) while solving, stops the solve
        and is re-raised once the library has returned; its .vsi_result
        attribute holds the stopped state. The GIL is released while the
        library computes, so other Python threads run (and solve) meanwhile.
        """
        if progress is not None and not callable(progress):
            raise TypeError("progress: expected a callable or None")
        raised = []
        interrupted = []

        def _cb(info_p, _user):
            try:
                if interrupted:
                    return 1
                if progress is None:
                    return 0
                i = info_p.contents
                stop = progress(Progress(
                    "init" if i.stage == 0 else "flow", i.iteration, i.max_iterations, i.time,
                    i.e_total, i.e_normal, i.e_point, i.area, i.max_speed, i.mean_speed,
                    i.rays_hit, i.rays_total, i.elapsed_seconds))
                return 1 if stop else 0
            except BaseException as e:  # KeyboardInterrupt lands here, on this thread
                raised.append(e)
                return 1

        cfn = _c.PROGRESS_FN(_cb)
        out = _c._P()
        # Ctrl-C: Python runs signal handlers only between bytecodes of the main
        # thread, i.e. in the callback; a handler that raised there could fire
        # before the callback's try and be lost, so during the solve SIGINT only
        # sets a flag that the callback turns into a cancel.
        old = None
        if threading.current_thread() is threading.main_thread():
            try:
                if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
                    old = signal.signal(signal.SIGINT, lambda s, f: interrupted.append(s))
            except (ValueError, OSError):
                old = None
        try:
            with self._use() as h:
                st = _L.vsi_solve(h, cfn, None, ctypes.byref(out))
                err = _error(st) if st != 0 else None
        finally:
            if old is not None:
                signal.signal(signal.SIGINT, old)
        res = Result(out.value, _TOKEN) if out.value else None
        if interrupted and not raised:
            raised.append(KeyboardInterrupt())
        if raised:
            e = raised[0]
            try:
                e.vsi_result = res
            except AttributeError:
                pass
            raise e
        if err is not None:
            err.result = res
            raise err
        return res


@dataclasses.dataclass(frozen=True)
class Summary:
    """vsi_summary: enums as names; NaN where a value does not apply."""
    stop_reason: str
    converged: bool
    iterations: int
    init_iterations: int
    coarse_levels: int
    coarse_iterations: int
    init_used: str
    smoothing_used: str
    voxel_size: float
    domain_min: tuple
    domain_max: tuple
    active_voxels: int
    grid_bytes: int
    e_total: float
    e_normal: float
    e_point: float
    area: float
    volume: float
    max_point_residual_voxels: float
    mean_angle_deg: float
    max_angle_deg: float
    rays_hit: int
    rays_total: int
    seconds_init: float
    seconds_flow: float
    fault: str
    fault_code: str  # vsi_fault_name: "none" unless stop_reason is "fault"

    def as_dict(self):
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True)
class Residual:
    """vsi_residual: points: phi_voxels; rays: hit, hit_position, depth, angle_deg."""
    kind: str
    phi_voxels: float
    hit: bool
    hit_position: tuple
    depth: float
    angle_deg: float
    surface_normal: tuple


@dataclasses.dataclass(frozen=True)
class Energy:
    iteration: int
    time: float
    e_total: float
    e_normal: float
    e_point: float
    area: float
    volume: float
    max_speed: float
    mean_speed: float
    rays_hit: int


_TOKEN = object()  # only this module makes Results from raw pointers


def _name(table, i):
    return table[i] if 0 <= i < len(table) else str(i)


class Result(_Handle):
    """The outcome of a solve, or a .vdb read back (vsi_result)."""

    _free = _L.vsi_result_free
    _what = "result"

    def __init__(self, ptr, _token=None):
        if _token is not _TOKEN or not isinstance(ptr, int) or not ptr:
            raise TypeError("a Result is made by Problem.solve() or vsi.read_vdb()")
        super().__init__(ptr)

    # -- writers
    def write_vdb(self, path, fog=False, timings=False):
        """The level set as grid 'surface'; fog=True adds the fog grid 'density'
        (renders as smoke as dropped in); timings=True adds the run's timings
        (then the bytes vary from run to run)."""
        flags = (WRITE_FOG if fog else 0) | (WRITE_TIMINGS if timings else 0)
        pb = _path(path)
        with self._use() as h:
            _check(_L.vsi_result_write_vdb_ex(h, pb, flags))

    def write_mesh(self, path, clip=False):
        """The zero set as .ply or .obj; clip=True keeps the part in the constraints' hull."""
        pb = _path(path)
        with self._use() as h:
            _check(_L.vsi_result_write_mesh(h, pb, 1 if clip else 0))

    def write_report(self, path, extra=None, timings=False):
        """The JSON report (docs/report.md); extra (a dict or JSON object text) becomes 'run'."""
        if extra is not None and not isinstance(extra, (str, bytes)):
            extra = json.dumps(extra)
        if isinstance(extra, str):
            extra = extra.encode("utf-8")
        if extra is not None and b"\0" in extra:
            raise InvalidArgument("extra: contains a NUL character", 1)
        pb = _path(path)
        with self._use() as h:
            _check(_L.vsi_result_write_report_ex(h, pb, extra, WRITE_TIMINGS if timings else 0))

    def render(self, path, width=640, height=480, constraints=True, eye=None, target=None,
               up=(0.0, 0.0, 1.0), fov=35.0):
        """A shaded picture (.png or .exr); eye and target place the camera
        (both or neither; default: framed automatically)."""
        o = _c.RenderOptions()
        _L.vsi_render_options_default(o)
        for n, v in (("width", width), ("height", height)):
            if isinstance(v, bool) or not isinstance(v, numbers.Integral):
                raise TypeError("%s: expected an int" % n)
            if not 1 <= v <= 16384:
                raise InvalidArgument("%s = %d is out of range [1, 16384]" % (n, v), 1)
        o.width, o.height = int(width), int(height)
        o.draw_constraints = 1 if constraints else 0
        if (eye is None) != (target is None):
            raise InvalidArgument("render: give both eye and target, or neither", 1)
        if eye is not None:
            o.has_camera = 1
            o.eye, o.target, o.up = _vec3(eye, "eye"), _vec3(target, "target"), _vec3(up, "up")
        o.fov_deg = _number(fov, "fov")
        pb = _path(path)
        with self._use() as h:
            _check(_L.vsi_result_render(h, pb, o))

    # -- reading
    @property
    def summary(self):
        s = _c.SummaryC()
        with self._use() as h:
            _check(_L.vsi_result_summary(h, s))
        return Summary(
            _name(STOP_REASONS, s.stop_reason), bool(s.converged), s.iterations,
            s.init_iterations, s.coarse_levels, s.coarse_iterations,
            _name(ENUMS["init"], s.init_used), _name(ENUMS["smoothing"], s.smoothing_used),
            s.voxel_size, tuple(s.domain_min), tuple(s.domain_max), s.active_voxels,
            s.grid_bytes, s.e_total, s.e_normal, s.e_point, s.area, s.volume,
            s.max_point_residual_voxels, s.mean_angle_deg, s.max_angle_deg, s.rays_hit,
            s.rays_total, s.seconds_init, s.seconds_flow,
            s.fault.decode("utf-8", "replace"), _name(FAULTS, s.fault_code))

    @property
    def residuals(self):
        out = []
        r = _c.ResidualC()
        with self._use() as h:
            for i in range(_L.vsi_result_residual_count(h)):
                _check(_L.vsi_result_residual(h, i, r))
                out.append(Residual(_name(KINDS, r.kind), r.phi_voxels, bool(r.hit),
                                    tuple(r.hit_position), r.depth, r.angle_deg,
                                    tuple(r.surface_normal)))
        return out

    @property
    def energies(self):
        out = []
        e = _c.EnergyC()
        with self._use() as h:
            for i in range(_L.vsi_result_energy_count(h)):
                _check(_L.vsi_result_energy(h, i, e))
                out.append(Energy(e.iteration, e.time, e.e_total, e.e_normal, e.e_point,
                                  e.area, e.volume, e.max_speed, e.mean_speed, e.rays_hit))
        return out

    def sample(self, xyz):
        """phi at a world point (a float), or at each row of an N x 3 array (a list,
        or a numpy array when numpy is present)."""
        one = True
        try:
            pts = [_vec3(xyz, "xyz")]
        except (TypeError, InvalidArgument):
            one = False
            pts = [_vec3(x, "xyz[%d]" % i) for i, x in enumerate(_rows(xyz, 3, "xyz"))]
        for p in pts:  # the library would index the tree with a NaN's garbage
            if not all(math.isfinite(x) and abs(x) <= 1e15 for x in p):
                raise InvalidArgument("sample: coordinates must be finite numbers with "
                                      "|x| <= 1e15, got (%g, %g, %g)" % tuple(p), 1)
        phi = ctypes.c_double()
        vals = []
        with self._use() as h:
            for p in pts:
                _check(_L.vsi_result_sample(h, p, phi))
                vals.append(phi.value)
        if one:
            return vals[0]
        return _np.array(vals) if _np is not None else vals

    def index_bounds(self):
        """The active voxels' index box, ((imin), (imax)) inclusive; world = index * h."""
        lo, hi = _c.c_int3(), _c.c_int3()
        with self._use() as h:
            _check(_L.vsi_result_index_bounds(h, lo, hi))
        return tuple(lo), tuple(hi)

    def dense(self, imin=None, imax=None, max_bytes=1 << 30):
        """phi on the index box [imin, imax] (default: index_bounds()), x fastest:
        a numpy array indexed [z, y, x] with numpy, else (array.array('f'), shape)."""
        if imin is None and imax is None:
            imin, imax = self.index_bounds()
        lo = [int(_number(v, "imin")) for v in _vec3(imin, "imin")]
        hi = [int(_number(v, "imax")) for v in _vec3(imax, "imax")]
        shape = [hi[a] - lo[a] + 1 for a in range(3)]
        if min(shape) < 1:
            raise InvalidArgument("dense: imax below imin", 1)
        n = shape[0] * shape[1] * shape[2]
        if n * 4 > max_bytes:
            raise OutOfMemory("dense: %d voxels (%d bytes) exceed max_bytes=%d" %
                              (n, n * 4, max_bytes), 2)
        buf = (ctypes.c_float * n)()
        with self._use() as h:
            _check(_L.vsi_result_copy_dense(h, _c.c_int3(*lo), _c.c_int3(*hi), buf))
        if _np is not None:
            return _np.ctypeslib.as_array(buf).reshape(shape[2], shape[1], shape[0]).copy()
        import array
        return array.array("f", bytes(buf)), (shape[2], shape[1], shape[0])

    def mesh(self, clip=False, normals=False):
        """The zero set as (vertices N x 3, triangles M x 3 [, normals N x 3]): numpy
        arrays (float32, int32) with numpy, else lists of tuples. The same
        triangles as write_mesh (read back from a temporary binary PLY)."""
        fd, tmp = tempfile.mkstemp(suffix=".ply", prefix="vsi-mesh-")
        os.close(fd)
        try:
            self.write_mesh(tmp, clip=clip)
            with open(tmp, "rb") as f:
                data = f.read()
        finally:
            try:
                os.unlink(tmp)
            except OSError:
                pass
        v, t, nrm = read_ply(data)
        return (v, t, nrm) if normals else (v, t)


def read_ply(data):
    """Parses the binary PLY vsi writes (float x y z nx ny nz; uchar-int faces of 3)."""
    end = data.find(b"end_header\n")
    if not data.startswith(b"ply\n") or end < 0:
        raise IOError_("not a PLY file", 3)
    header = data[:end].decode("ascii", "replace").split("\n")
    nv = nf = 0
    for line in header:
        w = line.split()
        if w[:2] == ["element", "vertex"]:
            nv = int(w[2])
        elif w[:2] == ["element", "face"]:
            nf = int(w[2])
    body = memoryview(data)[end + len(b"end_header\n"):]
    vbytes = nv * 24
    if len(body) < vbytes + nf * 13:
        raise IOError_("truncated PLY", 3)
    if _np is not None:
        vv = _np.frombuffer(body[:vbytes], dtype="<f4").reshape(nv, 6)
        ff = _np.frombuffer(body[vbytes:vbytes + nf * 13], dtype=_np.dtype(
            [("n", "u1"), ("i", "<i4", (3,))]))
        if nf and not (ff["n"] == 3).all():
            raise IOError_("PLY with non-triangle faces", 3)
        return (vv[:, :3].copy(), ff["i"].astype(_np.int32), vv[:, 3:].copy())
    verts, nrms, tris = [], [], []
    for k in range(nv):
        x = struct.unpack_from("<6f", body, 24 * k)
        verts.append(x[:3])
        nrms.append(x[3:])
    for k in range(nf):
        n, a, b, c = struct.unpack_from("<B3i", body, vbytes + 13 * k)
        if n != 3:
            raise IOError_("PLY with non-triangle faces", 3)
        tris.append((a, b, c))
    return verts, tris, nrms


def read_vdb(path, problem=None):
    """A .vdb level set read back as a Result (constraints from problem, if given)."""
    if problem is not None and not isinstance(problem, Problem):
        raise TypeError("problem: expected a vsi.Problem or None")
    pb = _path(path)
    out = _c._P()
    if problem is None:
        _check(_L.vsi_result_read_vdb(pb, None, ctypes.byref(out)))
    else:
        with problem._use() as h:
            _check(_L.vsi_result_read_vdb(pb, h, ctypes.byref(out)))
    return Result(out.value, _TOKEN)


def describe_vdb(path):
    """vsi info's text for a .vdb file: grids, classes, voxel size, metadata."""
    pb = _path(path)
    text = ctypes.c_void_p()
    _check(_L.vsi_vdb_describe(pb, ctypes.byref(text)))
    try:
        return ctypes.string_at(text.value).decode("utf-8", "replace")
    finally:
        _L.vsi_free(text)


def version():
    """(vsi version, OpenVDB version) of the loaded library."""
    return __version__, _L.vsi_openvdb_version().decode()


def library_path():
    """The libvsi file this module loaded."""
    return _L._vsi_path
