"""Builds the installable Blender add-on: vsi_blender.zip holding the add-on,
the Python module vsi and a copy of libvsi (found "next to the module").

    python3 io/blender/make_addon.py build/libvsi.so build/vsi_blender.zip

(CMake: the target vsi_blender_zip.) Install it in Blender with
Edit > Preferences > Add-ons > Install..., then enable "vsi reconstruction".
"""
import os
import sys
import zipfile

HERE = os.path.dirname(os.path.abspath(__file__))
MODULE = os.path.join(HERE, "..", "python", "vsi")


def main(lib, out):
    lib = os.path.realpath(lib)
    if not os.path.isfile(lib):
        sys.exit("make_addon: no library at %s" % lib)
    tmp = out + ".tmp"
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        z.write(os.path.join(HERE, "vsi_blender", "__init__.py"), "vsi_blender/__init__.py")
        for f in sorted(os.listdir(MODULE)):
            if f.endswith(".py") and f != "_install.py":
                z.write(os.path.join(MODULE, f), "vsi_blender/vsi/" + f)
        z.write(lib, "vsi_blender/vsi/libvsi.so")
    os.replace(tmp, out)


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit("usage: make_addon.py LIBVSI OUT.zip")
    main(sys.argv[1], sys.argv[2])
