"""Fuzz-style test of the binding's argument checks: every bad argument a
Python caller can pass raises an exception (never a crash), and the process
is still sound afterwards. Each case runs in this process; a crash fails ctest.
"""
import math
import os
import random
import tempfile
import unittest

import vsi

SRC = os.environ.get("VSI_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "..", ".."))
OBJECT = os.path.join(SRC, "examples", "object.txt")
NAN, INF = float("nan"), float("inf")

BAD_VECTORS = [None, "abc", b"xyz", 5, 2.5, [1, 2], [1, 2, 3, 4], [], [NAN, 0, 0], [0, INF, 0],
               [1, "x", 3], [True, 0, 0], {"a": 1}, [[1, 2, 3]], [1e300, 0, 0], [None, 0, 0],
               object(), [1j, 0, 0], range(2), [-INF, 0, 0]]


class TestBadArguments(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory(prefix="vsi-args-")
        p = vsi.Problem.from_file(OBJECT, resolution=24, coarse_resolution=0, max_iterations=5)
        cls.problem = p
        cls.result = p.solve()

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def bad(self, fn, *args, exc=(TypeError, ValueError, vsi.VsiError, KeyError), **kw):
        with self.assertRaises(exc, msg="%s%r" % (getattr(fn, "__name__", fn), args)) as cm:
            fn(*args, **kw)
        self.assertTrue(str(cm.exception), "empty message")
        self.count += 1
        return cm.exception

    def setUp(self):
        self.count = 0

    def test_vectors(self):
        p = vsi.Problem()
        for v in BAD_VECTORS:
            self.bad(p.add_point, v)
            self.bad(p.add_normal, [0, 0, 5], v, [0, 0, 1])
            self.bad(p.add_specular, v, [0, 0, -1], [0, 0, 1])
            self.bad(p.add_contour, [0, 0, 5], [0, 0, -1], v)
            self.bad(p.set_domain, v, [1, 1, 1])
        self.assertEqual(len(p), 0)  # nothing bad was added
        # the library's own checks, with its message
        e = self.bad(p.add_point, [NAN, 0, 0], exc=vsi.InvalidArgument)
        self.assertEqual(e.status, 1)
        self.bad(p.add_normal, [0, 0, 5], [0, 0, 0], [0, 0, 1], exc=vsi.InvalidArgument)
        self.bad(p.add_specular, [0, 0, 5], [0, 0, -1], [0, 0, -1], exc=vsi.InvalidArgument)
        self.bad(p.add_contour, [0, 0, 5], [0, 0, -1], [0, 0, 1], exc=vsi.InvalidArgument)
        self.bad(p.add_normal, [0, 0, 5], [0, 0, -1], [1, 0, 0], exc=vsi.InvalidArgument)
        self.bad(p.set_domain, [1, 1, 1], [0, 0, 0], exc=vsi.InvalidArgument)
        self.bad(p.add_points, [[0, 0, 0], [1, 2]])
        self.bad(p.add_points, None, exc=TypeError)
        if vsi._np is not None:
            np = vsi._np
            self.bad(p.add_point, np.zeros(4), exc=vsi.InvalidArgument)
            self.bad(p.add_point, np.zeros((3, 1)), exc=vsi.InvalidArgument)
            self.bad(p.add_points, np.zeros((4, 2)), exc=vsi.InvalidArgument)
            self.bad(p.add_point, np.array([np.nan, 0, 0]), exc=vsi.InvalidArgument)
        self.assertEqual(len(p), 1)  # the good point of the add_points above
        self.assertGreaterEqual(self.count, 20)

    def test_params(self):
        p = vsi.Problem()
        self.bad(p.set_param, "nope", 1, exc=KeyError)
        self.bad(p.set_param, 3, 1, exc=TypeError)
        self.bad(p.set_param, None, 1, exc=TypeError)
        self.bad(p.set_param, "alpha", "x", exc=TypeError)
        self.bad(p.set_param, "alpha", None, exc=TypeError)
        self.bad(p.set_param, "alpha", True, exc=TypeError)
        self.bad(p.set_param, "alpha", NAN, exc=vsi.InvalidArgument)
        self.bad(p.set_param, "alpha", INF, exc=vsi.InvalidArgument)
        self.bad(p.set_param, "alpha", -1, exc=vsi.InvalidArgument)
        self.bad(p.set_param, "alpha", 10 ** 400, exc=vsi.InvalidArgument)
        self.bad(p.set_param, "resolution", 10.5, exc=vsi.InvalidArgument)
        self.bad(p.set_param, "resolution", 1, exc=vsi.InvalidArgument)
        self.bad(p.set_param, "init", "bogus", exc=vsi.InvalidArgument)
        self.bad(p.set_param, "init", 17, exc=vsi.InvalidArgument)
        self.bad(p.params.__getitem__, "nope", exc=KeyError)
        self.bad(vsi.param_bounds, "nope", exc=KeyError)
        self.bad(vsi.Problem, bogus=1, exc=KeyError)
        self.bad(p.solve, progress=5, exc=TypeError)
        self.bad(p.constraint, 0, exc=vsi.InvalidArgument)
        self.bad(p.constraint, -1, exc=vsi.InvalidArgument)
        self.bad(p.constraint, 2 ** 70, exc=vsi.InvalidArgument)
        self.bad(p.constraint, "0", exc=TypeError)
        self.assertEqual(p.params["alpha"], 0.1)  # nothing was set

    def test_files(self):
        d = self.tmp.name
        bad = os.path.join(d, "bad.txt")
        with open(bad, "w") as f:
            f.write("point 0 0 0\nnormal 0 0 1  0 0 -1  nan 0 1\n")
        e = self.bad(vsi.Problem.from_file, bad, exc=vsi.InvalidArgument)
        self.assertIn("bad.txt:2", str(e))
        self.bad(vsi.Problem.from_file, None, exc=TypeError)
        self.bad(vsi.Problem.from_file, 42, exc=TypeError)
        self.bad(vsi.Problem.from_file, "", exc=vsi.InvalidArgument)
        self.bad(vsi.Problem.from_file, "a\0b", exc=vsi.InvalidArgument)
        self.bad(vsi.Problem.from_file, os.path.join(d, "missing.txt"), exc=vsi.IOError_)
        self.bad(vsi.Problem.from_file, d, exc=vsi.VsiError)
        self.bad(vsi.Problem.from_string, None, exc=TypeError)
        self.bad(vsi.Problem.from_string, "point 0 0 0\0\n", exc=vsi.InvalidArgument)
        self.bad(vsi.Problem.from_string, "", exc=vsi.InvalidArgument)  # no constraints
        self.bad(vsi.Problem.from_string, "bogus 1 2 3", exc=vsi.InvalidArgument)
        self.bad(vsi.read_vdb, bad, exc=vsi.IOError_)
        self.bad(vsi.read_vdb, None, exc=TypeError)
        self.bad(vsi.read_vdb, bad, problem="x", exc=TypeError)
        self.bad(vsi.describe_vdb, os.path.join(d, "missing.vdb"), exc=vsi.IOError_)
        p = vsi.Problem()
        self.bad(p.set_init_vdb, bad, exc=vsi.IOError_)
        # random bytes never crash the reader
        rng = random.Random(14)
        for _ in range(50):
            data = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 200)))
            try:
                vsi.Problem.from_string(data)
            except vsi.VsiError:
                pass

    def test_result(self):
        r, d = self.result, self.tmp.name
        self.bad(r.write_vdb, os.path.join(d, "x.txt"), exc=vsi.InvalidArgument)
        self.bad(r.write_vdb, None, exc=TypeError)
        self.bad(r.write_vdb, os.path.join(d, "no", "such", "dir", "x.vdb"), exc=vsi.IOError_)
        self.bad(r.write_mesh, os.path.join(d, "x.stl"), exc=vsi.InvalidArgument)
        self.bad(r.write_report, os.path.join(d, "x.json"), extra="not json",
                 exc=vsi.InvalidArgument)
        self.bad(r.write_report, os.path.join(d, "x.json"), extra=[1, 2],
                 exc=vsi.InvalidArgument)
        self.bad(r.write_report, os.path.join(d, "x.json"), extra="{}\0",
                 exc=vsi.InvalidArgument)
        self.bad(r.render, os.path.join(d, "x.png"), width=0, exc=vsi.InvalidArgument)
        self.bad(r.render, os.path.join(d, "x.png"), width="a", exc=TypeError)
        self.bad(r.render, os.path.join(d, "x.png"), eye=[0, 0, 1], exc=vsi.InvalidArgument)
        self.bad(r.render, os.path.join(d, "x.png"), eye=[0, 0, 1], target=[NAN, 0, 0])
        self.bad(r.render, os.path.join(d, "x.bmp"), width=8, height=8)
        for v in BAD_VECTORS:
            if isinstance(v, list) and (v == [] or isinstance(v[0], list)):
                continue  # zero or one row: a list of points, answered with a list
            self.bad(r.sample, v)
        self.bad(r.sample, [[0, 0, 0], [NAN, 0, 0]], exc=vsi.InvalidArgument)
        self.bad(r.dense, [0, 0, 0], [-1, 0, 0], exc=vsi.InvalidArgument)
        self.bad(r.dense, [0, 0, 0], [10 ** 4, 10 ** 4, 10 ** 4], exc=vsi.OutOfMemory)
        self.bad(vsi.Result, 12345, exc=TypeError)  # no Result from a raw pointer
        self.assertGreaterEqual(self.count, 20)

    def test_closed_handles(self):
        p = vsi.Problem.from_file(OBJECT, resolution=24, coarse_resolution=0, max_iterations=2)
        r = p.solve()
        r.close()
        r.close()  # twice is fine
        self.assertTrue(r.closed)
        d = self.tmp.name
        for call in (lambda: r.write_vdb(os.path.join(d, "c.vdb")), lambda: r.summary,
                     lambda: r.residuals, lambda: r.mesh(), lambda: r.sample([0, 0, 0]),
                     lambda: r.energies, lambda: r.dense(), lambda: r.index_bounds()):
            self.bad(call, exc=vsi.InvalidArgument)
        with vsi.Problem() as q:
            q.add_point([0, 0, 0])
        for call in (lambda: q.add_point([0, 0, 0]), lambda: q.solve(), lambda: len(q),
                     lambda: q.params["alpha"], lambda: vsi.read_vdb(os.path.join(d, "c.vdb"), q)):
            self.bad(call, exc=vsi.InvalidArgument)
        del r, p  # garbage collection of closed handles is quiet

    def test_still_sound(self):
        # after all of the above, a normal solve still works in this process
        p = vsi.Problem.from_file(OBJECT, resolution=24, coarse_resolution=0, max_iterations=5)
        r = p.solve()
        self.assertEqual(len(r.residuals), len(p))
        self.assertFalse(math.isnan(r.summary.voxel_size))


if __name__ == "__main__":
    unittest.main(verbosity=2)
