#!/usr/bin/env bash
# ctest 'blender': the add-on in a real, headless Blender (tests/blender/test_addon.py).
# usage: run.sh LIBVSI VSI_CLI SOURCE_DIR OUT_DIR. Skips (exit 0, "SKIPPED") without blender.
set -euo pipefail
lib=$1 cli=$2 src=$3 out=$4
if ! command -v blender >/dev/null 2>&1; then
  echo "SKIPPED: blender is not on PATH (Debian: apt-get install blender)"
  exit 0
fi
tmp=$(mktemp -d /tmp/vsi-blender-test.XXXX)
trap 'rm -rf "$tmp"' EXIT
python3 "$src/io/blender/make_addon.py" "$lib" "$tmp/vsi_blender.zip"
# Blender's user directories in the temporary one: installing the add-on
# leaves nothing in $HOME.
export BLENDER_USER_SCRIPTS=$tmp/scripts BLENDER_USER_CONFIG=$tmp/config
unset VSI_LIBRARY  # the bundled copy is what is tested
export VSI_TEST_TMP=$tmp
rc=0
blender -b --factory-startup --python-exit-code 1 \
  --python "$src/tests/blender/test_addon.py" -- "$tmp/vsi_blender.zip" "$src" "$cli" "$out" \
  >"$tmp/log" 2>&1 || rc=$?
grep -v "^Read prefs\|^Blender quit\|^$\|^Fra:" "$tmp/log" || true
exit $rc
