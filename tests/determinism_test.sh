#!/usr/bin/env bash
# determinism_test.sh — the same input and options give byte-identical
# outputs, whatever --threads and however often the program is run.
#
#   bash tests/determinism_test.sh PATH/TO/vsi [SOURCE_DIR]
#
# Two shipped examples (Zhao's start, the default bending model,
# coarse-to-fine; a plane start, area, a clipped OBJ and an EXR) are
# reconstructed with --threads 1, --threads 2 and --threads 2 again (the
# window also with --stages 8, and with the bending model, its free faces),
# each
# run in its own directory with the
# same relative paths (the report records the paths it was given); every
# output (.vdb, mesh, report, picture) and a `vsi render` of the .vdb must be
# the same bytes (cmp). Then: the .vdb header's UUID is the one derived from
# the file's content (docs/report.md), OpenVDB's tools still read the file,
# and --timings adds the run-dependent fields (and only changes the .vdb and
# the report).
set -u
VSI=${1:?usage: determinism_test.sh PATH/TO/vsi [SOURCE_DIR]}
SRC=$(cd "${2:-$(dirname "$0")/..}" && pwd)
case $VSI in /*) ;; *) VSI=$PWD/$VSI ;; esac
[ -x "$VSI" ] || { echo "determinism_test: $VSI is not executable"; exit 1; }

T=$(mktemp -d "${TMPDIR:-/tmp}/vsi_determinism_test.XXXXXX")
trap 'rm -rf "$T"' EXIT
cd "$T" || exit 1
cp "$SRC/examples/object.txt" "$SRC/examples/window.txt" . || exit 1

checks=0
failures=0
ok() { checks=$((checks + 1)); }
bad() {
    checks=$((checks + 1))
    failures=$((failures + 1))
    echo "FAIL: $*"
}

# reconstruct DIR ARGS...: runs vsi in DIR (created), which must succeed.
reconstruct() {
    local dir=$1
    shift
    mkdir -p "$dir"
    if (cd "$dir" && "$VSI" reconstruct "$@" -q >"$T/stdout" 2>"$T/stderr" </dev/null); then
        ok
    else
        bad "(in $dir) vsi reconstruct $* -> exit $?: $(head -c 600 "$T/stderr")"
    fi
}

# same_outputs DIR_A DIR_B: the same files, byte for byte.
same_outputs() {
    local a=$1 b=$2 f
    if [ "$(ls -A "$a")" != "$(ls -A "$b")" ]; then
        bad "$a and $b hold different files: $(ls -A "$a" | tr '\n' ' ') / $(ls -A "$b" | tr '\n' ' ')"
        return
    fi
    for f in $(ls -A "$a"); do
        if cmp -s "$a/$f" "$b/$f"; then
            ok
        else
            bad "$a/$f and $b/$f differ: $(cmp "$a/$f" "$b/$f" 2>&1 | head -1)" \
                "$(case $f in *.json) diff "$a/$f" "$b/$f" | head -8 ;; esac)"
        fi
    done
}

OBJECT=(../object.txt -o o.vdb --mesh o.ply --report o.json --render o.png --size 160x120
    --resolution 32 --coarse 16 --iterations 60)
WINDOW=(../window.txt -o w.vdb --mesh w.obj --clip hull --report w.json --render w.exr
    --size 160x120 --resolution 24 --iterations 60 --smoothing area)

for run in t1:1 t2:2 t2again:2; do
    dir=${run%:*}
    n=${run#*:}
    reconstruct "$dir" "${OBJECT[@]}" --threads "$n"
    reconstruct "$dir" "${WINDOW[@]}" --threads "$n"
    # The super-steps too (RKL stages, the normal and point terms in each).
    reconstruct "$dir" ../window.txt -o s.vdb --report s.json --resolution 24 --smoothing area --stages 8 \
        --iterations 40 --threads "$n"
    # The bending model on an open sheet (its free faces).
    reconstruct "$dir" ../window.txt -o b.vdb --report b.json --resolution 32 --coarse 0 \
        --iterations 30 --threads "$n"
    (cd "$dir" && "$VSI" render o.vdb -o r.png --constraints ../object.txt --size 120x90 -q) ||
        bad "(in $dir) vsi render o.vdb failed"
done
for f in o.vdb o.ply o.json o.png w.vdb w.obj w.json w.exr r.png s.vdb s.json; do
    [ -s "t1/$f" ] && ok || bad "t1/$f not written"
done
same_outputs t1 t2      # 1 and 2 threads
same_outputs t2 t2again # a repeat run

# The runs were what they claim to be: the examples' starts and smoothings,
# coarse-to-fine for the first, and the report does not hold the thread count.
if command -v python3 >/dev/null; then
    python3 - t1/o.json t1/w.json <<'EOF' && ok || bad "report content"
import json, sys
o = json.load(open(sys.argv[1]))
w = json.load(open(sys.argv[2]))
assert o["summary"]["init_used"] == "zhao" and o["summary"]["smoothing_used"] == "bending", o["summary"]
assert o["summary"]["coarse_levels"] >= 1, o["summary"]
assert w["summary"]["init_used"] == "plane" and w["summary"]["smoothing_used"] == "area", w["summary"]
for d in (o, w):
    assert "threads" not in d["parameters"], d["parameters"]
    assert "seconds_init" not in d["summary"] and "seconds_flow" not in d["summary"], d["summary"]
    assert "threads" not in d["run"] and "cores" not in d["run"], d["run"]
    assert "--threads" not in d["run"]["argv"] and "-q" not in d["run"]["argv"], d["run"]["argv"]
    assert d["run"]["argv"][2] in ("../object.txt", "../window.txt"), d["run"]["argv"]
EOF
fi

# The .vdb header's UUID (36 characters at byte 21) is the name-based UUID
# (version 5, SHA-1) of the file's bytes with the nil UUID in its place,
# under vsi's namespace; two different results get different UUIDs.
if command -v python3 >/dev/null; then
    python3 - t1/o.vdb t1/w.vdb <<'EOF' && ok || bad "the .vdb UUID is not the content UUID"
import hashlib, sys, uuid
ns = uuid.UUID("e00c5d43-2950-466a-87e3-3fad74646406")
seen = set()
for path in sys.argv[1:]:
    b = bytearray(open(path, "rb").read())
    written = b[21:57].decode("ascii")
    b[21:57] = str(uuid.UUID(int=0)).encode("ascii")
    want = uuid.UUID(bytes=hashlib.sha1(ns.bytes + bytes(b)).digest()[:16], version=5)
    assert written == str(want), (path, written, str(want))
    seen.add(written)
assert len(seen) == 2, seen
EOF
fi
"$VSI" info t1/o.vdb >info.txt 2>&1 && grep -qF "grid 0 'surface'" info.txt && ok ||
    bad "vsi info cannot read t1/o.vdb: $(head -c 300 info.txt)"
if command -v vdb_print >/dev/null; then
    vdb_print -l t1/o.vdb >vdbp.txt 2>&1 && grep -qE "^Name: surface" vdbp.txt && ok ||
        bad "vdb_print cannot read t1/o.vdb: $(head -c 300 vdbp.txt)"
fi

# --timings records what varies: the report's wall times, thread and core
# counts and the full command line, the .vdb's vsi_seconds_* and
# vsi_param_threads. The mesh and the picture do not change.
reconstruct timings "${OBJECT[@]}" --threads 1 --timings
for f in o.ply o.png; do
    cmp -s "t1/$f" "timings/$f" && ok || bad "--timings changed $f"
done
"$VSI" info timings/o.vdb >info.txt 2>&1
for k in vsi_seconds_init vsi_seconds_flow vsi_param_threads; do
    grep -qF "$k" info.txt && ok || bad "--timings: the .vdb lacks $k"
    grep -qF "$k" <("$VSI" info t1/o.vdb) && bad "without --timings the .vdb has $k" || ok
done
if command -v python3 >/dev/null; then
    python3 - timings/o.json <<'EOF' && ok || bad "--timings: report content"
import json, sys
d = json.load(open(sys.argv[1]))
assert d["parameters"]["threads"] == 1, d["parameters"]
assert d["summary"]["seconds_init"] > 0 and d["summary"]["seconds_flow"] > 0, d["summary"]
assert d["run"]["threads"] == 1 and d["run"]["cores"] >= 1, d["run"]
assert d["run"]["argv"][-4:] == ["--threads", "1", "--timings", "-q"], d["run"]["argv"]
EOF
fi

echo "determinism_test: $checks checks, $failures failures"
[ "$failures" = 0 ]
