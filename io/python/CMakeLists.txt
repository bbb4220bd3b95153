# The Python module vsi (ctypes over libvsi; docs/vfx.md) and the Blender
# add-on built from it (io/blender).
include(GNUInstallDirs)
find_program(VSI_PYTHON3 python3)

set(VSI_PYTHON_INSTALL_DIR "${CMAKE_INSTALL_LIBDIR}/python3/dist-packages" CACHE STRING
    "Where 'cmake --install' puts the vsi Python package, relative to the prefix")
# The installed module finds the installed library by a path relative to
# itself (vsi/_install.py), so that 'cmake --install --prefix P' keeps working.
file(RELATIVE_PATH _vsi_lib_rel "/p/${VSI_PYTHON_INSTALL_DIR}/vsi" "/p/${CMAKE_INSTALL_LIBDIR}/libvsi.so.0")
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/_install.py
     "# Written by the CMake install rule: libvsi relative to this package.\nLIBRARY = \"${_vsi_lib_rel}\"\n")
install(FILES vsi/__init__.py vsi/_lib.py ${CMAKE_CURRENT_BINARY_DIR}/_install.py
        DESTINATION ${VSI_PYTHON_INSTALL_DIR}/vsi COMPONENT python)

# build/vsi_blender.zip: the add-on with the module and libvsi bundled
# (Blender: Edit > Preferences > Add-ons > Install...).
if(VSI_PYTHON3)
  add_custom_target(vsi_blender_zip
    COMMAND ${VSI_PYTHON3} ${CMAKE_SOURCE_DIR}/io/blender/make_addon.py $<TARGET_FILE:vsi>
            ${CMAKE_BINARY_DIR}/vsi_blender.zip
    DEPENDS vsi
    COMMENT "Blender add-on: ${CMAKE_BINARY_DIR}/vsi_blender.zip")
endif()
