"""vsi for Blender: reconstruct a surface from sparse points and normals.

File > Import > vsi reconstruction (.txt): a constraint file (docs/cli.md).
Object > vsi: reconstruct from selection: the selected meshes' vertices as
points; optionally each selected Empty as a normal seen from the scene camera
(ray from the camera to the empty, outward normal the empty's +Z axis).

The solve runs in a thread; the status bar shows its progress and Esc cancels
(in background mode, blender -b, it runs to the end in the call). The result
is added as a collection "vsi NAME" holding
  - NAME_mesh: vsi's own triangle mesh of the zero set, with a material;
  - NAME_volume: the .vdb (grid "surface", the level set; with "Fog grid",
    grid "density" too, rendered as smoke), moved by -h/2 on each axis so that
    Blender's cell-centred sampling lines up with OpenVDB's vertex-centred
    grid (docs/vfx.md, "The half-voxel shift");
  - NAME_volume_mesh: a mesh made live by a Volume to Mesh modifier from
    NAME_volume (grid "surface", threshold 0, resolution Grid), hidden.

The Python module vsi is the bundled copy (vsi_blender/vsi, with libvsi.so
inside, as the CMake target vsi_blender_zip builds it)
or, if the add-on's preference "vsi module directory" is set, the `vsi`
package found there (e.g. <checkout>/io/python; VSI_LIBRARY then names
libvsi if it is not in the build tree).
"""

bl_info = {
    "name": "vsi reconstruction",
    "author": "vsi",
    "version": (0, 1, 0),
    "blender": (3, 4, 0),
    "location": "File > Import > vsi reconstruction; Object > vsi",
    "description": "Variational surface interpolation from sparse points and normals "
                   "(Solem & Heyden): a mesh and an OpenVDB level set",
    "category": "Import-Export",
}

import importlib
import os
import sys
import threading
import time

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, StringProperty
from bpy_extras.io_utils import ImportHelper

_vsi = None


def vsi_module():
    """The vsi Python module: the preference's directory, else the bundled copy."""
    global _vsi
    if _vsi is not None:
        return _vsi
    prefs = None
    try:
        prefs = bpy.context.preferences.addons[__name__].preferences
    except (KeyError, AttributeError):
        pass
    path = getattr(prefs, "module_dir", "") if prefs else ""
    if path:
        path = bpy.path.abspath(path)
        if path not in sys.path:
            sys.path.insert(0, path)
        _vsi = importlib.import_module("vsi")
    else:
        _vsi = importlib.import_module(__name__ + ".vsi")
    return _vsi


class VSI_AddonPreferences(bpy.types.AddonPreferences):
    bl_idname = __name__
    module_dir: StringProperty(
        name="vsi module directory", subtype="DIR_PATH", default="",
        description="A directory holding the vsi Python package (e.g. <checkout>/io/python); "
                    "empty: the copy bundled with the add-on")

    def draw(self, context):
        self.layout.prop(self, "module_dir")


# ---- the scene side --------------------------------------------------------


def _material(name, volume=False):
    m = bpy.data.materials.get(name)
    if m is not None:
        return m
    m = bpy.data.materials.new(name)
    m.use_nodes = True
    nt = m.node_tree
    if volume:
        for n in list(nt.nodes):
            if n.type == "BSDF_PRINCIPLED":
                nt.nodes.remove(n)
        out = next(n for n in nt.nodes if n.type == "OUTPUT_MATERIAL")
        pv = nt.nodes.new("ShaderNodeVolumePrincipled")
        pv.inputs["Density"].default_value = 5.0  # 'density' runs 0..1: a dense smoke
        nt.links.new(pv.outputs["Volume"], out.inputs["Volume"])
    else:
        bsdf = next(n for n in nt.nodes if n.type == "BSDF_PRINCIPLED")
        bsdf.inputs["Base Color"].default_value = (0.8, 0.55, 0.3, 1.0)
        bsdf.inputs["Roughness"].default_value = 0.4
    return m


def add_to_scene(context, result, vdb_path, name, fog):
    """Adds the collection described in the module's docstring; returns it."""
    vsi = vsi_module()
    coll = bpy.data.collections.new("vsi " + name)
    context.scene.collection.children.link(coll)

    verts, tris = result.mesh()
    me = bpy.data.meshes.new(name + "_mesh")
    nv, nt = len(verts), len(tris)
    me.vertices.add(nv)
    me.loops.add(3 * nt)
    me.polygons.add(nt)
    if vsi._np is not None:
        me.vertices.foreach_set("co", verts.reshape(-1))
        me.loops.foreach_set("vertex_index", tris.reshape(-1))
    else:
        me.vertices.foreach_set("co", [c for v in verts for c in v])
        me.loops.foreach_set("vertex_index", [i for t in tris for i in t])
    me.polygons.foreach_set("loop_start", range(0, 3 * nt, 3))
    me.polygons.foreach_set("loop_total", [3] * nt)
    me.polygons.foreach_set("use_smooth", [True] * nt)
    me.update(calc_edges=True)
    me.validate()
    me.materials.append(_material("vsi surface"))
    mesh_obj = bpy.data.objects.new(name + "_mesh", me)
    coll.objects.link(mesh_obj)

    h = result.summary.voxel_size
    vol = bpy.data.volumes.new(name + "_volume")
    vol.filepath = vdb_path
    vol_obj = bpy.data.objects.new(name + "_volume", vol)
    vol_obj.location = (-0.5 * h, -0.5 * h, -0.5 * h)  # the half-voxel shift, undone
    vol.materials.append(_material("vsi smoke", volume=True))
    vol_obj.hide_render = not fog  # a level set alone renders as nothing anyway
    vol_obj.display_type = "WIRE" if not fog else "TEXTURED"
    coll.objects.link(vol_obj)

    vm = bpy.data.meshes.new(name + "_volume_mesh")
    vm_obj = bpy.data.objects.new(name + "_volume_mesh", vm)
    mod = vm_obj.modifiers.new("Volume to Mesh", "VOLUME_TO_MESH")
    mod.object = vol_obj
    mod.grid_name = "surface"
    mod.threshold = 0.0
    mod.resolution_mode = "GRID"
    mod.use_smooth_shade = True
    vm.materials.append(_material("vsi surface"))
    vm_obj.hide_viewport = vm_obj.hide_render = True
    coll.objects.link(vm_obj)

    for o in context.view_layer.objects:
        o.select_set(False)
    mesh_obj.select_set(True)
    context.view_layer.objects.active = mesh_obj
    return coll


# ---- the operators ---------------------------------------------------------


class _Solve:
    """One solve in a thread: progress text, cancel flag, the result or error."""

    def __init__(self, problem):
        self.problem = problem
        self.cancel = False
        self.text = "vsi: starting"
        self.fraction = 0.0
        self.result = None
        self.error = None
        self.thread = None

    def progress(self, info):
        self.text = "vsi: %s %d/%d, mean speed %.2g voxels/it, rays hit %d/%d  (Esc: cancel)" % (
            "initial surface" if info.stage == "init" else "flow", info.iteration,
            info.max_iterations, info.mean_speed, info.rays_hit, info.rays_total)
        if info.max_iterations:
            self.fraction = min(1.0, info.iteration / info.max_iterations)
        return self.cancel

    def run(self):
        try:
            self.result = self.problem.solve(progress=self.progress)
        except BaseException as e:  # reported on the main thread
            self.error = e

    def start(self):
        self.thread = threading.Thread(target=self.run, name="vsi solve", daemon=True)
        self.thread.start()


class _ReconstructBase:
    resolution: IntProperty(name="Resolution", default=96, min=8, max=4096,
                            description="Voxels across the domain's longest side")
    alpha: FloatProperty(name="Smoothing (alpha)", default=0.1, min=1e-6, max=1e6,
                         description="Smoothing weight alpha of (12)")
    smoothing: EnumProperty(
        name="Smoothing",
        items=[("auto", "Bending (default)",
                "The bending energy (thin plate and its curvature variation), implicit steps: "
                "the accuracy study's pick"),
               ("volume", "Area at fixed volume", "The paper's model for a closed surface"),
               ("area", "Area", "The paper's model: mean-curvature motion")],
        default="auto")
    curvature_variation: FloatProperty(
        name="Curvature variation", default=0.005, min=0.0, max=1e6, precision=4,
        description="Bending only: weight of the curvature variation beside the thin plate "
                    "(0: the thin plate alone)")
    normal_scale: FloatProperty(
        name="Normal scale", default=10.0, min=0.0, max=180.0, precision=1,
        description="Bending only: robust scale of the normals, degrees: a normal far off "
                    "the surface where its ray meets it pulls less (0: all at full weight)")
    max_stages: IntProperty(name="Super-step stages", default=16, min=1, max=64,
                            description="Area models only: Runge-Kutta-Legendre stages per "
                                        "iteration (1: explicit; 16: much faster, same rest "
                                        "states)")
    fog: BoolProperty(name="Fog grid", default=False,
                      description="Also write a 'density' grid and render the volume as smoke")
    output_dir: StringProperty(name="Output directory", subtype="DIR_PATH", default="",
                               description="Where the .vdb goes (empty: next to the input, "
                                           "or Blender's temporary directory)")

    _solve = None
    _timer = None

    def problem(self, context):
        raise NotImplementedError

    def out_path(self, name, near=None):
        d = bpy.path.abspath(self.output_dir) if self.output_dir else (
            near or bpy.app.tempdir or "/tmp")
        return os.path.join(d, name + ".vdb")

    def configure(self, p):
        p.params["resolution"] = self.resolution
        # Blender's FloatProperty is single precision: 0.1 arrives as
        # 0.100000001; its 7 significant digits are what the user typed.
        p.params["alpha"] = float("%.7g" % self.alpha)
        if self.smoothing != "auto":  # the explicit flows' super-steps
            p.set_param("smoothing", self.smoothing)
            p.params["max_stages"] = self.max_stages
        else:
            p.params["curvature_variation"] = float("%.7g" % self.curvature_variation)
            p.params["normal_scale"] = float("%.7g" % self.normal_scale)

    def finish(self, context, result):
        path, name = self._paths
        result.write_vdb(path, fog=self.fog)
        add_to_scene(context, result, path, name, self.fog)
        s = result.summary
        self.report({"INFO"}, "vsi: %s after %d iterations, %s written" %
                    (s.stop_reason, s.iterations, path))

    def execute(self, context):
        vsi = vsi_module()
        try:
            p, name, near = self.problem(context)
            self.configure(p)
        except (vsi.VsiError, ValueError, TypeError, OSError) as e:
            self.report({"ERROR"}, "vsi: %s" % e)
            return {"CANCELLED"}
        self._paths = (self.out_path(name, near), name)
        self._solve = _Solve(p)
        if bpy.app.background or context.window is None:
            self._solve.run()  # no event loop: solve in the call
            return self.done(context)
        self._solve.start()
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.2, window=context.window)
        wm.modal_handler_add(self)
        wm.progress_begin(0.0, 1.0)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        s = self._solve
        if event.type == "ESC":
            s.cancel = True
            context.workspace.status_text_set("vsi: cancelling...")
            return {"RUNNING_MODAL"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        if s.thread.is_alive():
            context.workspace.status_text_set(s.text)
            context.window_manager.progress_update(s.fraction)
            return {"RUNNING_MODAL"}
        wm = context.window_manager
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        context.workspace.status_text_set(None)
        return self.done(context)

    def done(self, context):
        s, vsi = self._solve, vsi_module()
        if s.cancel and s.result is not None and s.result.summary.stop_reason == "cancelled":
            self.report({"WARNING"}, "vsi: cancelled, nothing added")
            return {"CANCELLED"}
        if s.error is not None:
            self.report({"ERROR"}, "vsi: %s" % s.error)
            return {"CANCELLED"}
        try:
            self.finish(context, s.result)
        except (vsi.VsiError, OSError) as e:
            self.report({"ERROR"}, "vsi: %s" % e)
            return {"CANCELLED"}
        return {"FINISHED"}


class VSI_OT_reconstruct_file(_ReconstructBase, bpy.types.Operator, ImportHelper):
    """Reconstruct a surface from a vsi constraint file (points, normals, highlights, contours)"""
    bl_idname = "vsi.reconstruct_file"
    bl_label = "vsi reconstruction"
    bl_options = {"REGISTER", "UNDO"}
    filename_ext = ".txt"
    filter_glob: StringProperty(default="*.txt", options={"HIDDEN"})

    def problem(self, context):
        vsi = vsi_module()
        path = bpy.path.abspath(self.filepath)
        name = os.path.splitext(os.path.basename(path))[0] or "vsi"
        return vsi.Problem.from_file(path), name, os.path.dirname(path)


class VSI_OT_reconstruct_selected(_ReconstructBase, bpy.types.Operator):
    """Reconstruct a surface through the selected meshes' vertices (and, optionally, the
    normals of the selected empties seen from the scene camera)"""
    bl_idname = "vsi.reconstruct_selected"
    bl_label = "vsi: reconstruct from selection"
    bl_options = {"REGISTER", "UNDO"}
    use_empties: BoolProperty(
        name="Empties as normals", default=True,
        description="Each selected Empty: a normal constraint on the ray from the scene "
                    "camera to it, the outward normal its +Z axis")

    def problem(self, context):
        vsi = vsi_module()
        p = vsi.Problem()
        cam = context.scene.camera
        n = 0
        for o in context.selected_objects:
            if o.type == "MESH":
                mw = o.matrix_world
                for v in o.data.vertices:
                    p.add_point(tuple(mw @ v.co))
                    n += 1
            elif o.type == "EMPTY" and self.use_empties:
                if cam is None:
                    raise ValueError("empties as normals need a scene camera")
                origin = cam.matrix_world.translation
                target = o.matrix_world.translation
                z = o.matrix_world.to_3x3().col[2]
                p.add_normal(tuple(origin), tuple(target - origin), tuple(z))
        if n == 0:
            raise ValueError("select one or more meshes: their vertices are the points")
        near = bpy.path.abspath("//") if bpy.data.filepath else None
        return p, "vsi_selection", near

    def invoke(self, context, event):
        return self.execute(context)


def _menu_import(self, context):
    self.layout.operator(VSI_OT_reconstruct_file.bl_idname, text="vsi reconstruction (.txt)")


def _menu_object(self, context):
    self.layout.operator(VSI_OT_reconstruct_selected.bl_idname)


_classes = (VSI_AddonPreferences, VSI_OT_reconstruct_file, VSI_OT_reconstruct_selected)


def register():
    for c in _classes:
        bpy.utils.register_class(c)
    bpy.types.TOPBAR_MT_file_import.append(_menu_import)
    bpy.types.VIEW3D_MT_object.append(_menu_object)


def unregister():
    bpy.types.VIEW3D_MT_object.remove(_menu_object)
    bpy.types.TOPBAR_MT_file_import.remove(_menu_import)
    for c in reversed(_classes):
        bpy.utils.unregister_class(c)
