"""Runs inside Blender (blender -b --factory-startup --python-exit-code 1 --python
this -- ADDON.zip SOURCE_DIR VSI_CLI OUT_DIR); driven by tests/blender/run.sh.

Installs and enables the add-on, reconstructs examples/object.txt through its
operator and checks the scene: the mesh has the PLY's vertex and triangle
counts (the PLY written by the program with the same settings); the volume's
Volume to Mesh result has the same topology, and sits where the PLY is (the
half-voxel shift measured, then undone by the volume object's location); a
Cycles render (denoising off) is not empty where the object is. Then a fog
.vdb imported as a user would (no material, no setting) renders as smoke.
Pictures: OUT_DIR/blender_object.png, OUT_DIR/blender_fog.png.
"""
import os
import subprocess
import sys
import tempfile

import bpy

argv = sys.argv[sys.argv.index("--") + 1:]
ZIP, SRC, CLI, OUT = argv
OBJECT = os.path.join(SRC, "examples", "object.txt")
RES = 56
os.makedirs(OUT, exist_ok=True)
tmp = tempfile.mkdtemp(prefix="vsi-blender-", dir=os.environ.get("VSI_TEST_TMP"))
failures = []


def check(ok, what):
    print(("ok   " if ok else "FAIL ") + what, flush=True)
    if not ok:
        failures.append(what)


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


def ply_mean(path):
    import struct
    nv, _ = ply_counts(path)
    data = open(path, "rb").read()
    body = data[data.index(b"end_header\n") + 11:]
    s = [0.0, 0.0, 0.0]
    for k in range(nv):
        x = struct.unpack_from("<3f", body, 24 * k)
        for a in range(3):
            s[a] += x[a]
    return [c / nv for c in s]


def evaluated_mesh(obj):
    dg = bpy.context.evaluated_depsgraph_get()
    dg.update()
    ev = obj.evaluated_get(dg)
    m = ev.to_mesh()
    mw = obj.matrix_world
    nv = len(m.vertices)
    tri = sum(len(p.vertices) - 2 for p in m.polygons)
    mean = [0.0, 0.0, 0.0]
    for v in m.vertices:
        w = mw @ v.co
        for a in range(3):
            mean[a] += w[a] / max(nv, 1)
    ev.to_mesh_clear()
    return nv, tri, mean


def look_at(cam, target, offset):
    from mathutils import Vector
    cam.location = Vector(target) + Vector(offset)
    cam.rotation_euler = (Vector(target) - cam.location).to_track_quat("-Z", "Y").to_euler()


def render(path, size=(160, 120), samples=16):
    sc = bpy.context.scene
    sc.render.engine = "CYCLES"
    sc.cycles.device = "CPU"
    sc.cycles.samples = samples
    sc.cycles.use_denoising = False  # Debian's Cycles has no OpenImageDenoise
    sc.cycles.use_adaptive_sampling = False
    sc.render.resolution_x, sc.render.resolution_y = size
    sc.render.resolution_percentage = 100
    sc.render.image_settings.file_format = "PNG"
    sc.render.filepath = path
    bpy.ops.render.render(write_still=True)
    img = bpy.data.images.load(path)
    w, h = img.size
    px = list(img.pixels)
    bpy.data.images.remove(img)
    lum = [0.3 * px[4 * i] + 0.59 * px[4 * i + 1] + 0.11 * px[4 * i + 2] for i in range(w * h)]
    return w, h, lum


def non_empty(w, h, lum, background):
    """Fraction of the picture's middle third that differs from the background."""
    n = d = 0
    for y in range(h // 3, 2 * h // 3):
        for x in range(w // 3, 2 * w // 3):
            n += 1
            d += abs(lum[y * w + x] - background) > 0.02
    return d / n


# ---- the add-on ------------------------------------------------------------
bpy.ops.preferences.addon_install(filepath=ZIP, overwrite=True)
bpy.ops.preferences.addon_enable(module="vsi_blender")
check("vsi_blender" in bpy.context.preferences.addons, "add-on installed and enabled")
check(hasattr(bpy.ops.vsi, "reconstruct_file"), "operator vsi.reconstruct_file registered")

for o in list(bpy.data.objects):
    if o.type == "MESH":  # the factory cube; camera and light stay
        bpy.data.objects.remove(o)

ret = bpy.ops.vsi.reconstruct_file(filepath=OBJECT, resolution=RES, output_dir=tmp)
check(ret == {"FINISHED"}, "reconstruct_file finished (%s)" % ret)
mesh_obj = bpy.data.objects["object_mesh"]
vol_obj = bpy.data.objects["object_volume"]
vm_obj = bpy.data.objects["object_volume_mesh"]
vdb = os.path.join(tmp, "object.vdb")
check(os.path.exists(vdb), "the .vdb was written to the output directory")

# the program, same settings
ply = os.path.join(tmp, "cli.ply")
subprocess.run([CLI, "reconstruct", OBJECT, "-o", os.path.join(tmp, "cli.vdb"), "--mesh", ply,
                "--resolution", str(RES), "-q"], check=True)
nv, nf = ply_counts(ply)
check((len(mesh_obj.data.vertices), len(mesh_obj.data.polygons)) == (nv, nf),
      "mesh: %d vertices, %d triangles; the program's PLY: %d, %d" % (
          len(mesh_obj.data.vertices), len(mesh_obj.data.polygons), nv, nf))
with open(vdb, "rb") as a, open(os.path.join(tmp, "cli.vdb"), "rb") as b:
    check(a.read() == b.read(), "the add-on's .vdb has the program's bytes")

# Volume to Mesh: topology and position
mod = vm_obj.modifiers["Volume to Mesh"]
check((mod.grid_name, mod.threshold, mod.resolution_mode) == ("surface", 0.0, "GRID"),
      "Volume to Mesh: grid 'surface', threshold 0, resolution Grid")
vm_obj.hide_viewport = False  # hidden objects are not evaluated
import vsi_blender  # noqa: E402 (installed above)

vsi = vsi_blender.vsi_module()
h = vsi.read_vdb(vdb).summary.voxel_size
mean_ply = ply_mean(ply)
vnv, vtri, mean_fixed = evaluated_mesh(vm_obj)
check(vnv == nv and vtri == nf,
      "Volume to Mesh: %d vertices, %d triangles after triangulation (PLY %d, %d)" % (
          vnv, vtri, nv, nf))
loc = tuple(vol_obj.location)
vol_obj.location = (0, 0, 0)
_, _, mean_raw = evaluated_mesh(vm_obj)
vol_obj.location = loc
raw = [(mean_raw[a] - mean_ply[a]) / h for a in range(3)]
fixed = [(mean_fixed[a] - mean_ply[a]) / h for a in range(3)]
print("half-voxel shift (mean vertex offset from the PLY, voxels): at location 0: "
      "%.4f %.4f %.4f; at location -h/2: %.4f %.4f %.4f (h = %g)" % (*raw, *fixed, h))
check(all(abs(r - 0.5) < 0.01 for r in raw), "Blender's mesher is +h/2 off on each axis")
check(all(abs(f) < 0.01 for f in fixed), "the volume's location -h/2 undoes it")
vm_obj.hide_viewport = True

# Cycles: the mesh, lit
cam = bpy.data.objects["Camera"]
look_at(cam, (0, 0, 0), (1.2, -3.6, 2.2))
light = bpy.data.objects["Light"]
light.location = (3, -3, 5)
bpy.context.scene.world.color = (0.05, 0.05, 0.05)
w, hh, lum = render(os.path.join(OUT, "blender_object.png"))
frac = non_empty(w, hh, lum, lum[0])
check(frac > 0.5, "Cycles: %.0f%% of the picture's middle differs from the background" %
      (100 * frac))

# the UI path's worker: a solve in a thread, cancelled as Esc does
solve = vsi_blender._Solve(vsi.Problem.from_file(OBJECT, resolution=RES))
seen = []
solve.progress_ui = solve.progress
solve.progress = lambda info: seen.append(info) or solve.progress_ui(info) or len(seen) >= 3
solve.start()
solve.thread.join(60)
check(not solve.thread.is_alive() and solve.result is not None and
      solve.result.summary.stop_reason == "cancelled" and solve.text.startswith("vsi: "),
      "threaded solve: progress text '%s', cancelled" % solve.text)

# from the selection: a sphere's vertices as points, an empty as a normal
bpy.ops.mesh.primitive_uv_sphere_add(radius=0.8, segments=12, ring_count=6, location=(0, 0, 0))
sphere = bpy.context.active_object
bpy.ops.object.empty_add(type="SINGLE_ARROW", location=(0, -0.8, 0), rotation=(1.5708, 0, 0))
empty = bpy.context.active_object
sphere.select_set(True)
ret = bpy.ops.vsi.reconstruct_selected(resolution=32, output_dir=tmp)
sel = bpy.data.objects.get("vsi_selection_mesh")
check(ret == {"FINISHED"} and sel is not None and len(sel.data.vertices) > 100,
      "reconstruct_selected: %s, %d vertices" % (ret, len(sel.data.vertices) if sel else 0))
for o in (sphere, empty):
    bpy.data.objects.remove(o)

# fog: a 'density' .vdb imported with no manual step renders as smoke
fog = os.path.join(tmp, "fog.vdb")
vsi.read_vdb(vdb).write_vdb(fog, fog=True)
for o in list(bpy.data.objects):
    if o.type in ("MESH", "VOLUME"):
        bpy.data.objects.remove(o)
bpy.ops.object.volume_import(filepath=fog, directory=tmp, files=[{"name": "fog.vdb"}])
vols = [o for o in bpy.data.objects if o.type == "VOLUME"]
check(len(vols) == 1 and len(vols[0].data.materials) == 0,
      "fog .vdb imported as a volume object, no material")
grids = vols[0].data.grids
grids.load()
names = sorted(g.name for g in grids)
check(names == ["density", "surface"], "fog .vdb grids: %s" % names)
w, hh, lum = render(os.path.join(OUT, "blender_fog.png"))
frac = non_empty(w, hh, lum, lum[0])
check(frac > 0.5, "Cycles, fog as imported: %.0f%% of the middle differs from the background" %
      (100 * frac))

if failures:
    print("blender test: %d FAILED: %s" % (len(failures), "; ".join(failures)))
    sys.exit(1)
print("blender test: all passed")
