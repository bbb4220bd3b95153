"""The Python module (io/python/vsi) against the built library and program.

Run by ctest ('python') with VSI_LIBRARY = the built libvsi, PYTHONPATH =
io/python, VSI_CLI = the built program, VSI_SOURCE_DIR = the checkout.
Standard library unittest; numpy is used when present (and the list path is
run too, in a subprocess with VSI_NO_NUMPY=1).
"""
import ctypes
import filecmp
import math
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
import unittest

import vsi

SRC = os.environ.get("VSI_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "..", ".."))
CLI = os.environ.get("VSI_CLI", os.path.join(SRC, "build", "vsi"))
WINDOW = os.path.join(SRC, "examples", "window.txt")
OBJECT = os.path.join(SRC, "examples", "object.txt")


def ply_counts(path):
    nv = nf = None
    with open(path, "rb") as f:
        for line in f:
            w = line.split()
            if w[:2] == [b"element", b"vertex"]:
                nv = int(w[2])
            elif w[:2] == [b"element", b"face"]:
                nf = int(w[2])
            elif w == [b"end_header"]:
                break
    return nv, nf


class Base(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory(prefix="vsi-py-")
        self.d = self.tmp.name

    def tearDown(self):
        self.tmp.cleanup()

    def path(self, name):
        return os.path.join(self.d, name)


class TestLayout(unittest.TestCase):
    """The ctypes structs have vsi.h's sizes and offsets (tests/python/layout.c)."""

    @unittest.skipUnless(os.environ.get("VSI_LAYOUT"), "VSI_LAYOUT (the py_layout program) not set")
    def test_structs(self):
        c = vsi._c
        types = {"vsi_constraint_info": c.ConstraintInfo, "vsi_progress": c.ProgressInfo,
                 "vsi_summary": c.SummaryC, "vsi_energy_record": c.EnergyC,
                 "vsi_residual": c.ResidualC, "vsi_render_options": c.RenderOptions}
        out = subprocess.run([os.environ["VSI_LAYOUT"]], capture_output=True, text=True,
                             check=True).stdout.split("\n")
        n = 0
        for line in filter(None, out):
            name, value = line.split()
            t, _, field = name.partition(".")
            got = getattr(types[t], field).offset if field else ctypes.sizeof(types[t])
            self.assertEqual(got, int(value), name)
            n += 1
        self.assertGreaterEqual(n, 18)


class TestParams(Base):
    def test_names_and_bounds(self):
        names = vsi.param_names()
        self.assertEqual(names[0], "alpha")
        self.assertIn("resolution", names)
        self.assertEqual(vsi.param_bounds("alpha")[2], 0.1)
        p = vsi.Problem()
        for n in names:
            self.assertEqual(p.params[n], vsi.param_bounds(n)[2], n)

    def test_set_by_name(self):
        p = vsi.Problem(resolution=64)
        p.params["alpha"] = 0.2
        p.set_param("init", "sphere")
        p.params.update(max_stages=16)
        self.assertEqual(p.params["alpha"], 0.2)
        self.assertEqual(p.params["resolution"], 64)
        self.assertEqual(p.params["init"], 2)
        self.assertEqual(p.params["max_stages"], 16)
        with self.assertRaises(vsi.InvalidArgument) as cm:
            p.params["alpha"] = -1
        self.assertIn("alpha", str(cm.exception))  # the library's message, with the bounds
        p.reset_params()
        self.assertEqual(p.params["alpha"], 0.1)


class TestWindow(Base):
    """The done-when check: the module writes the program's bytes."""

    def test_same_bytes_as_the_program(self):
        cli_vdb, cli_ply = self.path("cli.vdb"), self.path("cli.ply")
        # the defaults (the bending model: about 15 s at 96 across)
        subprocess.run([CLI, "reconstruct", WINDOW, "-o", cli_vdb, "--mesh", cli_ply, "-q"],
                       check=True)
        p = vsi.Problem.from_file(WINDOW)
        self.assertEqual(len(p), len(p.lines))
        r = p.solve()
        r.write_vdb(self.path("py.vdb"))
        r.write_mesh(self.path("py.ply"))
        self.assertTrue(filecmp.cmp(cli_vdb, self.path("py.vdb"), shallow=False))
        self.assertTrue(filecmp.cmp(cli_ply, self.path("py.ply"), shallow=False))
        # the mesh read back has the PLY's counts
        v, t = r.mesh()
        self.assertEqual((len(v), len(t)), ply_counts(cli_ply))
        s = r.summary
        self.assertIn(s.stop_reason, vsi.STOP_REASONS)
        self.assertTrue(math.isnan(s.volume))  # an open surface has no volume
        self.assertEqual(len(r.residuals), len(p))
        self.assertEqual(s.rays_total, sum(1 for c in p.constraints if c.kind != "point"))
        # fog: a second grid 'density', the level set unchanged
        r.write_vdb(self.path("fog.vdb"), fog=True)
        text = vsi.describe_vdb(self.path("fog.vdb"))
        self.assertIn("'surface'", text)
        self.assertIn("'density'", text)
        self.assertIn("class fog volume", text)
        back = vsi.read_vdb(self.path("fog.vdb"), p)  # reads 'surface'
        back.write_mesh(self.path("back.ply"))
        self.assertTrue(filecmp.cmp(cli_ply, self.path("back.ply"), shallow=False))
        r.write_report(self.path("r.json"), extra={"tool": "python"})
        import json
        with open(self.path("r.json")) as f:
            self.assertEqual(json.load(f)["run"], {"tool": "python"})
        r.render(self.path("r.png"), width=64, height=48)
        self.assertGreater(os.path.getsize(self.path("r.png")), 100)


class TestSolve(Base):
    def small(self, **kw):
        kw = dict(dict(resolution=40, coarse_resolution=0), **kw)
        return vsi.Problem.from_file(OBJECT, **kw)

    def test_closed_surface_has_a_volume(self):
        s = self.small(max_iterations=20).solve().summary
        self.assertGreater(s.volume, 0.5)  # the ellipsoid's 4/3 pi 0.35 = 1.47, roughly

    def test_cancel_from_callback(self):
        seen = []

        def cb(info):
            seen.append(info)
            return len(seen) >= 5

        r = self.small().solve(progress=cb)
        self.assertEqual(len(seen), 5)
        self.assertEqual(r.summary.stop_reason, "cancelled")
        self.assertIsInstance(seen[0], vsi.Progress)

    def test_callback_exception_propagates(self):
        def cb(info):
            raise RuntimeError("from the callback")

        with self.assertRaises(RuntimeError) as cm:
            self.small().solve(progress=cb)
        self.assertEqual(cm.exception.vsi_result.summary.stop_reason, "cancelled")

    def test_refused_size(self):
        p = self.small(resolution=4096, memory_limit_mb=1)
        with self.assertRaises(vsi.OutOfMemory) as cm:
            p.solve()
        self.assertTrue(str(cm.exception))

    def test_bad_file_line(self):
        bad = self.path("bad.txt")
        with open(bad, "w") as f:
            f.write("point 0 0 0\npoint 1 2\n")
        with self.assertRaises(vsi.InvalidArgument) as cm:
            vsi.Problem.from_file(bad)
        self.assertIn("bad.txt:2:", str(cm.exception))
        with self.assertRaises(vsi.IOError_):
            vsi.Problem.from_file(self.path("missing.txt"))

    def test_from_string_and_api(self):
        with open(OBJECT) as f:
            text = f.read()
        a = vsi.Problem.from_string(text, name="object")
        b = vsi.Problem()
        for c in a.constraints:
            if c.kind == "point":
                b.add_point(c.position)
        self.assertEqual(len(b), sum(1 for c in a.constraints if c.kind == "point"))

    def test_sample_dense(self):
        r = self.small(max_iterations=50).solve()
        lo, hi = r.index_bounds()
        h = r.summary.voxel_size
        phi = r.sample([0.5 * (lo[0] + hi[0]) * h, 0.5 * (lo[1] + hi[1]) * h,
                        0.5 * (lo[2] + hi[2]) * h])
        self.assertLess(phi, 0)  # the ellipsoid's centre is inside
        many = r.sample([[0, 0, 0], [100, 100, 100]])
        self.assertEqual(len(many), 2)
        if vsi._np is not None:
            d = r.dense()
            self.assertEqual(d.shape, (hi[2] - lo[2] + 1, hi[1] - lo[1] + 1, hi[0] - lo[0] + 1))
            self.assertLess(d.min(), 0)

    def test_numerical_fault(self):
        p = self.small(cfl=50, max_iterations=400)
        with self.assertRaises(vsi.NumericalError) as cm:
            p.solve()
        if cm.exception.result is not None:
            self.assertEqual(cm.exception.result.summary.stop_reason, "fault")

    def test_two_threads_same_bytes(self):
        def run(path, out, threads=0):
            # the thread counts differ: TBB's limit is process-wide while a solve
            # runs, and results do not depend on it
            p = vsi.Problem.from_file(OBJECT, resolution=48, max_stages=16, threads=threads)
            r = p.solve()
            r.write_vdb(path)
            out.append(path)

        seq = []
        run(self.path("seq0.vdb"), seq)
        par = []
        ts = [threading.Thread(target=run, args=(self.path("par%d.vdb" % i), par, i + 1))
              for i in range(2)]
        ticks = []
        stop = threading.Event()

        def ticker():  # runs while the solves hold no GIL
            while not stop.is_set():
                ticks.append(1)
                time.sleep(0.001)

        tk = threading.Thread(target=ticker)
        tk.start()
        for t in ts:
            t.start()
        for t in ts:
            t.join()
        stop.set()
        tk.join()
        self.assertEqual(len(par), 2)
        for f in par:
            self.assertTrue(filecmp.cmp(self.path("seq0.vdb"), f, shallow=False), f)
        self.assertGreater(len(ticks), 10)

    def test_problem_busy_while_solving(self):
        p = self.small()
        errors = []

        def cb(info):
            try:
                p.add_point([0, 0, 0])
            except vsi.VsiError as e:
                errors.append(e)
            return True

        p.solve(progress=cb)
        self.assertEqual(len(errors), 1)
        self.assertIn("in use", str(errors[0]))

    def test_ctrl_c(self):
        code = (
            "import sys, os, signal, vsi\n"
            "p = vsi.Problem.from_file(sys.argv[1], resolution=64, coarse_resolution=0,\n"
            "                          max_iterations=100000, tolerance=0)\n"
            "n = [0]\n"
            "def cb(i):\n"
            "    n[0] += 1\n"
            "    if n[0] == 3: os.kill(os.getpid(), signal.SIGINT)\n"
            "try:\n"
            "    p.solve(progress=cb)\n"
            "    print('no interrupt')\n"
            "except KeyboardInterrupt as e:\n"
            "    print('interrupted', e.vsi_result.summary.stop_reason, n[0])\n")
        out = subprocess.run([sys.executable, "-c", code, OBJECT], capture_output=True,
                             text=True, timeout=120)
        self.assertEqual(out.returncode, 0, out.stderr)
        self.assertTrue(out.stdout.startswith("interrupted cancelled"), out.stdout)

    def test_without_numpy(self):
        code = ("import vsi\n"
                "assert vsi._np is None\n"
                "p = vsi.Problem.from_file(%r, resolution=32, coarse_resolution=0,"
                " max_iterations=20)\n"
                "r = p.solve()\n"
                "v, t = r.mesh()\n"
                "assert isinstance(v, list) and len(v[0]) == 3 and isinstance(t[0][0], int)\n"
                "assert max(max(x) for x in t) < len(v)\n"
                "a, shape = r.dense()\n"
                "assert len(a) == shape[0] * shape[1] * shape[2]\n"
                "print('ok', len(v), len(t))\n" % OBJECT)
        env = dict(os.environ, VSI_NO_NUMPY="1")
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             env=env, timeout=120)
        self.assertEqual(out.returncode, 0, out.stderr)
        self.assertTrue(out.stdout.startswith("ok"), out.stdout)


if __name__ == "__main__":
    unittest.main(verbosity=2)
