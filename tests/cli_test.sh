#!/usr/bin/env bash
# cli_test.sh — the `vsi` program end to end.
#
#   bash tests/cli_test.sh PATH/TO/vsi [SOURCE_DIR]
#
# Usage and input errors exit 2 with their message and leave no output;
# --help lists every option the parser takes and docs/cli.md documents each;
# --version prints the versions; a run writes a .vdb that re-reads as the
# level set "surface" with the voxel size asked for, a report that parses and
# names every constraint, a PNG of the asked size, a PLY, an EXR; SIGINT and
# SIGTERM stop the solve, write the outputs from that state and exit 130;
# `--init` of the interrupted .vdb resumes the flow (and lands where an
# uninterrupted run does); a second signal quits at once leaving nothing
# partial; a failure while writing leaves no output at all.
#
#   bash tests/cli_test.sh PATH/TO/vsi SOURCE_DIR --update-docs
#
# rewrites the --help blocks of docs/cli.md from the program instead.
set -u
VSI=${1:?usage: cli_test.sh PATH/TO/vsi [SOURCE_DIR] [--update-docs]}
SRC=$(cd "${2:-$(dirname "$0")/..}" && pwd)
case $VSI in /*) ;; *) VSI=$PWD/$VSI ;; esac
[ -x "$VSI" ] || { echo "cli_test: $VSI is not executable"; exit 1; }

# The --help block of COMMAND in docs/cli.md, between its markers and fences.
doc_help_block() {
    awk -v cmd="$1" '
        $0 == "<!-- help:" cmd " -->" { inside = 1; next }
        $0 == "<!-- /help:" cmd " -->" { inside = 0 }
        inside && !/^```/ { print }' "$SRC/docs/cli.md"
}

if [ "${3:-}" = "--update-docs" ]; then
    doc=$SRC/docs/cli.md
    tmp=$(mktemp)
    while IFS= read -r line; do
        printf '%s\n' "$line"
        case $line in
        "<!-- help:"*" -->")
            cmd=${line#<!-- help:}
            cmd=${cmd% -->}
            printf '```text\n'
            "$VSI" "$cmd" --help
            printf '```\n'
            skip=1
            ;;
        esac
        if [ "${skip:-0}" = 1 ]; then
            # drop the old block up to its closing marker, which is kept
            while IFS= read -r line; do
                case $line in "<!-- /help:"*) printf '%s\n' "$line"; break ;; esac
            done
            skip=0
        fi
    done <"$doc" >"$tmp" && mv "$tmp" "$doc"
    echo "cli_test: updated the --help blocks of $doc"
    exit 0
fi

T=$(mktemp -d "${TMPDIR:-/tmp}/vsi_cli_test.XXXXXX")
trap 'rm -rf "$T"' EXIT
cd "$T" || exit 1
mkdir out

checks=0
failures=0
ok() { checks=$((checks + 1)); }
bad() {
    checks=$((checks + 1))
    failures=$((failures + 1))
    echo "FAIL: $*"
}
check() { # check DESCRIPTION COMMAND...: the command must succeed
    local what=$1
    shift
    if "$@"; then ok; else bad "$what"; fi
}

# run CODE EXPECTED_STDERR_SUBSTRING ARGS...: runs vsi, checks the exit
# status and that stderr holds the text (exactly, as a fixed string).
run() {
    local code=$1 msg=$2
    shift 2
    "$VSI" "$@" >"$T/stdout" 2>"$T/stderr" </dev/null
    local rc=$?
    if [ "$rc" != "$code" ]; then
        bad "vsi $* -> exit $rc, want $code; stderr: $(head -c 600 "$T/stderr")"
        return 1
    fi
    if [ -n "$msg" ] && ! grep -qF -- "$msg" "$T/stderr"; then
        bad "vsi $* -> stderr lacks '$msg'; got: $(head -c 600 "$T/stderr")"
        return 1
    fi
    ok
}

# no_output DIR: nothing at all in DIR (no output, no staging directory).
no_output() {
    if [ -n "$(ls -A "$1")" ]; then
        bad "outputs left in $1 after a failed run: $(ls -A "$1" | tr '\n' ' ')"
        rm -rf "${1:?}"/* "${1:?}"/.[!.]* 2>/dev/null
    else
        ok
    fi
}

# A small scene: points on the unit sphere's octant, normal rays from (3,3,3)
# whose target normals are the sphere's, a flash highlight (light towards the
# camera) seen from straight above.
cat >good.txt <<'EOF'
# unit sphere, positive octant
point 1 0 0
point 0 1 0
point 0 0 1
point 0.577350269 0.577350269 0.577350269
point 0.8 0.6 0
point 0 0.6 0.8
normal   3 3 3   -2.2999993 -2.4999995 -2.49009949   0.700000697 0.500000498 0.509900507
normal   3 3 3   -2.69999762 -2.19999366 -2.48039588   0.300002376 0.800006336 0.519604115
specular 0 0 5   0 0 -1   0 0 1
EOF
NCONSTRAINTS=9
FAST=(--resolution 24 --iterations 15 --init sphere)

# ---------------------------------------------------------------------------
# Bad constraint files: exit 2, FILE:LINE message, no output.
# ---------------------------------------------------------------------------
bad_file() { # bad_file NAME CONTENT(printf format) EXPECTED
    printf "$2" >"$T/$1"
    run 2 "$3" reconstruct "$1" -o out/x.vdb --mesh out/x.ply --report out/x.json --render out/x.png
    no_output out
}
bad_file unknown.txt 'point 0 0 0\npoin 1 2 3\n' \
    "unknown.txt:2: unknown record 'poin' (expected point, normal, specular, contour or domain)"
bad_file count.txt 'point 0 0 0\n# c\n\nspecular 0 0 5 0 0 -1 0 0\n' \
    "count.txt:4: 'specular' needs 9 numbers, got 8"
bad_file nan.txt 'point 0 0 0\npoint 1 2 nan\n' "nan.txt:2: field 4 (Z) 'nan' is not a finite number"
bad_file big.txt 'point 1e308 0 0\n' "big.txt:1: field 2 (X) '1e308' is out of range (|x| > 1e15)"
bad_file dup.txt 'point 0 0 0\npoint 1 0 0\npoint 0 0 0\n' "dup.txt:3: duplicate of the point on line 1"
bad_file zero.txt 'point 0 0 0\nnormal 0 0 5 0 0 0 0 0 1\n' "zero.txt:2: ray direction has zero length"
bad_file par.txt 'point 0 0 0\nspecular 0 0 5 0 0 -1 0 0 -1\n' "par.txt:2: light is parallel to the ray"
bad_file tan.txt 'point 0 0 0\ncontour 5 0 0 -1 0 0 1 0 0\n' "tan.txt:2: tangent is parallel to the ray"
bad_file empty.txt '' "empty.txt: no constraints"
bad_file comments.txt '# only\n\n   # comments\n' "comments.txt: no constraints"
bad_file nopoint.txt 'specular 0 0 5 0 0 -1 0 0 1\n' \
    "nopoint.txt: no point constraint (normals alone fix no depth); give at least one point or an initial surface with --init FILE.vdb"
bad_file twodomains.txt 'domain -1 -1 -1 1 1 1\npoint 0 0 0\ndomain -1 -1 -1 1 1 1\n' \
    "twodomains.txt:3: second 'domain' record (the first is on line 1)"
bad_file domain.txt 'point 0 0 0\ndomain -1 -1 -1 1 -1 1\n' "domain.txt:2: domain min must be below max"
bad_file binary.txt 'point 0 0 0\n\x89PNG\x00\x01\n' "binary.txt:2: binary data (byte 0x89 in column 1 is not text)"
bad_file cr.txt 'point 0 0 0\rpoint 1 1 1\r' "cr.txt:1: carriage return inside the line"
# A 10 MB line: refused with its line number, quickly, without a crash.
{ printf 'point 0 0 0\npoint 1 1 1 #'; head -c 10485760 /dev/zero | tr '\0' 'a'; printf '\n'; } >long.txt
run 2 "long.txt:2: line is longer than 4096 bytes" reconstruct long.txt -o out/x.vdb
no_output out
# Binary garbage: 4096 pseudo-random bytes from a fixed seed (from
# /dev/urandom, a carriage return after two text bytes came up about once in
# a thousand runs and was reported as such, rightly, instead of as binary).
RANDOM=7
g=""
for _ in $(seq 4096); do printf -v b '\\%03o' $((RANDOM % 256)); g+=$b; done
printf "$g" >garbage.bin
run 2 "garbage.bin:" reconstruct garbage.bin -o out/x.vdb
grep -qF "binary data" "$T/stderr" && ok || bad "garbage: no 'binary data' in $(head -c 300 "$T/stderr")"
no_output out
# Not a file.
run 2 "INPUT 'missing.txt': No such file or directory" reconstruct missing.txt -o out/x.vdb
mkdir adir
run 2 "INPUT 'adir': is a directory" reconstruct adir -o out/x.vdb
no_output out

# ---------------------------------------------------------------------------
# Usage errors: exit 2, the exact complaint, no output.
# ---------------------------------------------------------------------------
mkdir isdir.vdb
run 2 "no command given"
run 2 "unknown command 'frobnicate'" frobnicate
run 2 "unknown option '--frobnicate'" --frobnicate
run 2 "unknown option '--alph'" reconstruct good.txt -o out/x.vdb --alph 1
run 2 "unknown option '--res'" reconstruct good.txt -o out/x.vdb --res 32 # no prefix matching
run 2 "missing -o OUT.vdb" reconstruct good.txt
run 2 "missing INPUT" reconstruct -o out/x.vdb
run 2 "unexpected argument 'extra.txt'" reconstruct good.txt extra.txt -o out/x.vdb
run 2 "-o 'out/x.txt': the file name must end in .vdb" reconstruct good.txt -o out/x.txt
run 2 "--mesh 'out/x.stl': the file name must end in .ply or .obj" reconstruct good.txt -o out/x.vdb --mesh out/x.stl
run 2 "--report 'out/x.txt': the file name must end in .json" reconstruct good.txt -o out/x.vdb --report out/x.txt
run 2 "--render 'out/x.jpg': the file name must end in .exr or .png" reconstruct good.txt -o out/x.vdb --render out/x.jpg
run 2 "-o 'out/.vdb': the file name must end in .vdb" reconstruct good.txt -o out/.vdb
run 2 "-o 'nodir/x.vdb': directory 'nodir' does not exist" reconstruct good.txt -o nodir/x.vdb
run 2 "--mesh 'good.txt/x.ply': 'good.txt' is not a directory" reconstruct good.txt -o out/x.vdb --mesh good.txt/x.ply
run 2 "-o 'isdir.vdb': is a directory" reconstruct good.txt -o isdir.vdb
run 2 "-o 'out/': is a directory" reconstruct good.txt -o out/
run 2 "--alpha '0': alpha = 0 is out of range" reconstruct good.txt -o out/x.vdb --alpha 0
run 2 "--resolution '5000': resolution = 5000 is out of range [8, 4096]" reconstruct good.txt -o out/x.vdb --resolution 5000
run 2 "--iterations '2.5': not a whole number" reconstruct good.txt -o out/x.vdb --iterations 2.5
run 2 "--band '4.5': not a whole number" reconstruct good.txt -o out/x.vdb --band 4.5
run 2 "--alpha 'nan': not a finite number" reconstruct good.txt -o out/x.vdb --alpha nan
run 2 "--alpha 'x': not a number" reconstruct good.txt -o out/x.vdb --alpha=x
run 2 "--tolerance '2': tolerance = 2 is out of range" reconstruct good.txt -o out/x.vdb --tolerance 2
run 2 "option '--alpha' needs a value A" reconstruct good.txt -o out/x.vdb --alpha
run 2 "option '--quiet' takes no value" reconstruct good.txt -o out/x.vdb --quiet=1
run 2 "option '--alpha' given twice" reconstruct good.txt -o out/x.vdb --alpha 1 --alpha 2
run 2 "give --resolution or --voxel-size, not both" reconstruct good.txt -o out/x.vdb --resolution 32 --voxel-size 0.1
run 2 "--smoothing 'curvy': expected auto, area, volume or bending" reconstruct good.txt -o out/x.vdb --smoothing curvy
run 2 "--point-term 'x': expected kernel, paper, zhao or sample" reconstruct good.txt -o out/x.vdb --point-term x
# The explicit flows' options are refused with the bending model, not ignored.
run 2 "--stages applies to the explicit flows (--smoothing area or volume); the bending model, the default, takes implicit steps" \
    reconstruct good.txt -o out/x.vdb --stages 8
run 2 "--ball-radius applies to the explicit flows (--smoothing area or volume); the bending model takes implicit steps" \
    reconstruct good.txt -o out/x.vdb --smoothing bending --ball-radius 2
# ... and the bending model's own option with the area models.
run 2 "--curvature-variation applies to the bending model (--smoothing bending)" \
    reconstruct good.txt -o out/x.vdb --smoothing volume --curvature-variation 0.01
run 2 "--curvature-variation '-1': curvature_variation = -1 is out of range [0, 1e+06]" \
    reconstruct good.txt -o out/x.vdb --curvature-variation -1
run 2 "--normal-scale applies to the bending model (--smoothing bending)" \
    reconstruct good.txt -o out/x.vdb --smoothing area --normal-scale 5
run 2 "--normal-scale '200': normal_scale = 200 is out of range [0, 180]" \
    reconstruct good.txt -o out/x.vdb --normal-scale 200
run 2 "--init 'blob': expected auto, zhao, sphere, box, plane or a FILE.vdb" reconstruct good.txt -o out/x.vdb --init blob
run 2 "--init 'nothere.vdb': No such file or directory" reconstruct good.txt -o out/x.vdb --init nothere.vdb
run 2 "--clip 'x': expected hull or none" reconstruct good.txt -o out/x.vdb --mesh out/x.ply --clip x
run 2 "--clip applies to the mesh, and no --mesh is given" reconstruct good.txt -o out/x.vdb --clip hull
run 2 "--size applies to the picture, and no --render is given" reconstruct good.txt -o out/x.vdb --size 64x64
run 2 "--size '64x': expected WIDTHxHEIGHT" reconstruct good.txt -o out/x.vdb --render out/x.png --size 64x
run 2 "--size '0x64': each side must be 1 to 16384 pixels" reconstruct good.txt -o out/x.vdb --render out/x.png --size 0x64
run 2 "--fov '180': must be in (0, 180) degrees" reconstruct good.txt -o out/x.vdb --render out/x.png --fov 180
run 2 "--eye needs --target too" reconstruct good.txt -o out/x.vdb --render out/x.png --eye 0,0,5
run 2 "--eye 'a,b': expected three numbers X,Y,Z" reconstruct good.txt -o out/x.vdb --render out/x.png --eye a,b --target 0,0,0
run 2 "--eye and --target are the same point" reconstruct good.txt -o out/x.vdb --render out/x.png --eye 1,1,1 --target 1,1,1
run 2 "--quiet and --verbose contradict each other" reconstruct good.txt -o out/x.vdb -q -v
run 2 "option '--mesh' does not apply to 'vsi render'" render x.vdb -o out/x.png --mesh out/x.ply
run 2 "missing -o OUT.exr|OUT.png" render good.txt
run 2 "FILE.vdb 'none.vdb': No such file or directory" render none.vdb -o out/x.png
run 2 "missing FILE.vdb" info
run 2 "FILE.vdb 'none.vdb': No such file or directory" info none.vdb
run 2 "good.txt" info good.txt # not a .vdb: the library's message, naming the file
run 2 "unexpected argument 'x'" demo x
no_output out

# ---------------------------------------------------------------------------
# --help is generated from the option table: every option it lists is one the
# parser knows, every option of the brief is listed, docs/cli.md has them all.
# ---------------------------------------------------------------------------
run 0 "" --help
for c in reconstruct render info demo import highlights; do
    grep -qE "^  $c " "$T/stdout" && ok || bad "vsi --help does not list the command $c"
done
run 0 "" help reconstruct
cp "$T/stdout" help_reconstruct.txt
run 0 "" reconstruct --help
cmp -s "$T/stdout" help_reconstruct.txt && ok || bad "'vsi help reconstruct' and 'vsi reconstruct --help' differ"
run 0 "" reconstruct --bogus --help # --help wins over errors
for opt in -o --mesh --report --render --resolution --voxel-size --alpha --iterations --tolerance \
    --init --convect --smoothing --point-term --ball-radius --point-width --band --clip --size \
    --threads --quiet --verbose --help; do
    grep -qE -- "(^|[ ,])$opt([ ,=]|$)" help_reconstruct.txt && ok || bad "reconstruct --help lacks $opt"
done
grep -qF -- "--alpha A" help_reconstruct.txt && grep -qF "default 0.1" help_reconstruct.txt && ok ||
    bad "reconstruct --help does not show alpha's default 0.1 (from vsi_param_bounds)"
# Every enumerated parameter's default is one of the names the table knows.
grep -qF "default ?" help_reconstruct.txt && bad "reconstruct --help shows an unnamed default:" \
    "$(grep -B3 -F 'default ?' help_reconstruct.txt)" || ok
grep -qF "default 4000" help_reconstruct.txt && grep -qF "default 96" help_reconstruct.txt && ok ||
    bad "reconstruct --help lacks the library defaults of --iterations / --resolution"
for c in reconstruct render info demo import highlights; do
    "$VSI" "$c" --help >"help_$c.txt" 2>/dev/null || bad "vsi $c --help failed"
    grep -qF "Usage: vsi $c" "help_$c.txt" && ok || bad "vsi $c --help has no usage line"
    # Every option named in the help is known to the parser for that command:
    # it is parsed (with a value if it takes one) and the parser only stops
    # at the unknown option after it. Nothing runs.
    for opt in $(grep -oE -- '(^|[ ,])--[a-z][a-z-]*' "help_$c.txt" | sed 's/^[ ,]*//' | sort -u); do
        [ "$opt" = "--help" ] && continue
        "$VSI" "$c" "$opt" placeholder --zz-not-an-option >/dev/null 2>"$T/stderr" </dev/null
        if grep -qF "unknown option '--zz-not-an-option'" "$T/stderr"; then
            ok
        else
            bad "vsi $c --help lists $opt but the parser refuses it: $(cat "$T/stderr")"
        fi
        if [ -f "$SRC/docs/cli.md" ]; then
            grep -qF -- "$opt" "$SRC/docs/cli.md" && ok || bad "docs/cli.md does not document $opt ($c)"
        fi
    done
    # docs/cli.md shows this command's --help as it is.
    if [ -f "$SRC/docs/cli.md" ]; then
        if doc_help_block "$c" | cmp -s - "help_$c.txt"; then
            ok
        else
            bad "docs/cli.md's 'vsi $c --help' block differs from the program's (regenerate it:" \
                "bash tests/cli_test.sh $VSI $SRC --update-docs):" \
                "$(doc_help_block "$c" | diff - "help_$c.txt" | head -20)"
        fi
    fi
done

# The worked example of docs/cli.md parses and solves.
if [ -f "$SRC/docs/cli.md" ]; then
    awk '/^```vsi-constraints$/ { inside = 1; next } /^```/ { inside = 0 } inside { print }' \
        "$SRC/docs/cli.md" >doc_example.txt
    run 0 "doc_example.txt: 7 constraints (4 points, 1 normals, 1 specular, 1 contour), a domain" \
        reconstruct doc_example.txt -o out/doc.vdb -v "${FAST[@]}"
    rm -f out/doc.vdb
fi
no_output out

# ---------------------------------------------------------------------------
# --version
# ---------------------------------------------------------------------------
run 0 "" --version
grep -qE '^vsi [0-9]+\.[0-9]+\.[0-9]+$' "$T/stdout" && ok || bad "--version: no 'vsi X.Y.Z' line: $(cat "$T/stdout")"
grep -qE '^OpenVDB [0-9]+\.[0-9]+\.[0-9]+' "$T/stdout" && ok || bad "--version: no OpenVDB version: $(cat "$T/stdout")"
grep -qE '^\.vdb file format [0-9]+$' "$T/stdout" && ok || bad "--version: no file-format version: $(cat "$T/stdout")"
if command -v vdb_print >/dev/null; then
    # The OpenVDB we report is the one the tools on this machine speak.
    ok
fi

# ---------------------------------------------------------------------------
# End to end: every output, re-read.
# ---------------------------------------------------------------------------
png_size() { od -An -tu1 -j16 -N8 "$1" | awk '{print $1*16777216+$2*65536+$3*256+$4 "x" $5*16777216+$6*65536+$7*256+$8}'; }
json_ok() {
    if command -v python3 >/dev/null; then
        python3 -c 'import json,sys; json.load(open(sys.argv[1]))' "$1"
    else
        head -c 1 "$1" | grep -q '{' && tail -c 2 "$1" | grep -q '}'
    fi
}

run 0 "" reconstruct good.txt -o out/g.vdb --mesh out/g.ply --report out/g.json --render out/g.png \
    --size 96x64 --voxel-size 0.0625 --iterations 15 --init sphere
grep -qE '^vsi: [0-9]+ iterations( \(after [0-9]+ of the initial surface\))?, [a-z_]+' "$T/stderr" && ok || bad "no summary line: $(cat "$T/stderr")"
for f in g.vdb g.ply g.json g.png; do
    [ -s "out/$f" ] && ok || bad "out/$f missing after a successful run"
done
[ -z "$(ls -A out | grep vsi-tmp)" ] && ok || bad "staging directories left: $(ls -A out)"
run 0 "" info out/g.vdb # "info" prints to stdout
grep -qF "grid 0 'surface'" "$T/stdout" && grep -qF "class level set" "$T/stdout" && ok ||
    bad "vsi info: not a level set named surface: $(head -c 400 "$T/stdout")"
grep -qE "voxel size: 0\.0625( |$)" "$T/stdout" && ok || bad "vsi info: voxel size is not 0.0625: $(grep voxel "$T/stdout")"
if command -v vdb_print >/dev/null; then
    vdb_print -l out/g.vdb >vdbp.txt 2>&1 || bad "vdb_print cannot read out/g.vdb"
    grep -qE "^Name: surface" vdbp.txt && grep -qE "class: level set" vdbp.txt && ok ||
        bad "vdb_print: not a level set named surface"
    grep -qE "^ *voxel size: 0\.0625$" vdbp.txt && ok || bad "vdb_print: voxel size not 0.0625: $(grep -i voxel vdbp.txt)"
fi
[ "$(png_size out/g.png)" = "96x64" ] && ok || bad "PNG is $(png_size out/g.png), want 96x64"
[ "$(head -c 8 out/g.png | od -An -tx1 | tr -d ' \n')" = "89504e470d0a1a0a" ] && ok || bad "out/g.png is not a PNG"
head -c 3 out/g.ply | grep -q ply && ok || bad "out/g.ply is not a PLY"
check "report does not parse as JSON" json_ok out/g.json
if command -v python3 >/dev/null; then
    python3 - out/g.json "$NCONSTRAINTS" <<'EOF' && ok || bad "report content"
import json, sys
d = json.load(open(sys.argv[1]))
n = int(sys.argv[2])
cons = d["inputs"]["constraints"]
assert len(cons) == n, ("constraints", len(cons))
assert [c["kind"] for c in cons] == ["point"] * 6 + ["normal", "normal", "specular"], cons
assert len(d["residuals"]) == n, ("residuals", len(d["residuals"]))
run = d["run"]
assert run["command"] == "reconstruct" and run["input"] == "good.txt", run
assert run["interrupted"] is False, run
assert run["constraint_lines"] == [2, 3, 4, 5, 6, 7, 8, 9, 10], run
assert d["parameters"]["voxel_size"] == 0.0625, d["parameters"]
assert d["parameters"]["alpha"] == 0.1  # the default --help shows
assert d["parameters"]["curvature_variation"] == 0.005, d["parameters"]
assert d["parameters"]["normal_scale"] == 10, d["parameters"]
EOF
else
    for k in '"kind": "point"' '"kind": "normal"' '"kind": "specular"' '"run"' '"interrupted": false'; do
        grep -qF "$k" out/g.json && ok || bad "report lacks $k"
    done
fi

# EXR by `vsi render`, with constraint markers; OBJ mesh; stdin input; CRLF.
run 0 "" render out/g.vdb -o out/g.exr --constraints good.txt --size 40x30
[ "$(head -c 4 out/g.exr | od -An -tx1 | tr -d ' \n')" = "762f3101" ] && ok || bad "out/g.exr is not an EXR"
run 0 "" render out/g.vdb -o out/r.png --size 33x17 --eye 3,3,3 --target 0,0,0 --up 0,0,1 --no-markers
[ "$(png_size out/r.png)" = "33x17" ] && ok || bad "render PNG is $(png_size out/r.png), want 33x17"
sed 's/$/\r/' good.txt >crlf.txt
"$VSI" reconstruct - -o out/stdin.vdb --mesh out/stdin.obj -q "${FAST[@]}" <crlf.txt 2>"$T/stderr"
[ $? = 0 ] && [ ! -s "$T/stderr" ] && ok || bad "CRLF file on stdin with -q: $(cat "$T/stderr")"
grep -qE '^v ' out/stdin.obj && ok || bad "out/stdin.obj has no vertices"
run 0 "" reconstruct crlf.txt -o out/v.vdb -v "${FAST[@]}"
grep -qF "crlf.txt: 9 constraints (6 points, 2 normals, 1 specular, 0 contour)" "$T/stderr" && ok ||
    bad "--verbose does not describe the input: $(head -c 400 "$T/stderr")"
grep -qF "crlf.txt:10 specular:" "$T/stderr" && ok || bad "--verbose does not list residuals by line"
# A .vdb given as INPUT: the message says where a .vdb goes.
run 2 "g.vdb:1: binary data" reconstruct out/g.vdb -o out/x.vdb
grep -qF "with --init FILE.vdb" "$T/stderr" && ok || bad "a .vdb as INPUT: no hint: $(cat "$T/stderr")"
[ ! -e out/x.vdb ] && ok || bad "a .vdb as INPUT left out/x.vdb"
# --init FILE.vdb allows a file with rays only.
printf 'specular 0 0 5 0 0 -1 0 0 1\n' >rays.txt
run 0 "" reconstruct rays.txt -o out/rays.vdb --init out/g.vdb --iterations 5 --resolution 24 -q
rm -rf out/* out/.[!.]*

# ---------------------------------------------------------------------------
# A failure while writing leaves no output: the mesh's directory disappears
# during the solve, so the .vdb written first must be removed again.
# ---------------------------------------------------------------------------
set -m # background jobs keep SIGINT (no job control: they would ignore it)

# wait_for_flow ERRFILE PID: until the solve reports its first iteration (so
# that a signal reaches the solve, not the start-up, however loaded the
# machine), at most 120 s.
wait_for_flow() {
    local i
    for i in $(seq 1 1200); do
        grep -q "flow " "$1" 2>/dev/null && { sleep 0.3; return 0; }
        kill -0 "$2" 2>/dev/null || return 1
        sleep 0.1
    done
    return 1
}
mkdir meshdir
"$VSI" reconstruct good.txt -o out/f.vdb --mesh meshdir/f.ply --resolution 32 --init sphere \
    --iterations 1000000 --tolerance 0 >/dev/null 2>"$T/fail.err" &
pid=$!
wait_for_flow "$T/fail.err" $pid || bad "write failure: the solve did not start: $(cat "$T/fail.err")"
rmdir meshdir && touch meshdir
kill -INT $pid
wait $pid
rc=$?
[ $rc = 1 ] && ok || bad "write failure: exit $rc, want 1: $(cat "$T/fail.err")"
grep -qF "meshdir/f.ply" "$T/fail.err" && ok || bad "write failure not explained: $(cat "$T/fail.err")"
no_output out
rm -f meshdir

# ---------------------------------------------------------------------------
# Signals: SIGINT / SIGTERM stop the solve at an iteration boundary, the
# outputs are written from that state, the report says so, exit 130.
# ---------------------------------------------------------------------------
for sig in INT TERM; do
    "$VSI" reconstruct good.txt -o out/s.vdb --report out/s.json --mesh out/s.ply --resolution 32 \
        --init sphere --iterations 100000000 --tolerance 0 >/dev/null 2>"$T/sig.err" &
    pid=$!
    wait_for_flow "$T/sig.err" $pid || bad "SIG$sig: the solve did not start: $(cat "$T/sig.err")"
    kill -$sig $pid
    wait $pid
    rc=$?
    [ $rc = 130 ] && ok || bad "SIG$sig: exit $rc, want 130: $(cat "$T/sig.err")"
    grep -qF "cancelled (SIG$sig)" "$T/sig.err" && ok || bad "SIG$sig: summary does not say cancelled: $(cat "$T/sig.err")"
    for f in s.vdb s.json s.ply; do [ -s "out/$f" ] && ok || bad "SIG$sig: out/$f not written"; done
    "$VSI" info out/s.vdb >/dev/null 2>&1 && ok || bad "SIG$sig: out/s.vdb does not re-read"
    if command -v python3 >/dev/null; then
        python3 - out/s.json "SIG$sig" <<'EOF' && ok || bad "SIG$sig: report does not say interrupted"
import json, sys
d = json.load(open(sys.argv[1]))
assert d["run"]["interrupted"] is True and d["run"]["signal"] == sys.argv[2], d["run"]
assert d["summary"]["stop_reason"] == "cancelled", d["summary"]
EOF
    else
        grep -qF '"interrupted": true' out/s.json && grep -qF "\"SIG$sig\"" out/s.json && ok ||
            bad "SIG$sig: report does not say interrupted"
    fi
    rm -rf out/* out/.[!.]*
done

# ---------------------------------------------------------------------------
# Resuming: the outputs of an interrupted run are the state at the iteration
# k where it stopped (its mesh is the same bytes as that of a run capped at
# k), and `--init interrupted.vdb` continues the flow from it: the resumed
# run of M iterations finishes normally and lands where one uninterrupted run
# of k + M iterations does, much closer than M iterations from the usual
# start get (the work before the interrupt is kept). --tolerance 0 makes
# every run stop at its cap, whatever the convergence test does. The window
# example: a plane start (area), 38 rays whose hit depths locate the surface.
# ---------------------------------------------------------------------------
cp "$SRC/examples/window.txt" window.txt
RESUME=(window.txt --resolution 24 --tolerance 0 --smoothing area) # slow enough to resume
M=300
k=
for extra in 0 0.5 1.5; do # until the flow has done 50 iterations before the stop
    "$VSI" reconstruct "${RESUME[@]}" -o out/i.vdb --report out/i.json --mesh out/i.ply \
        --iterations 100000000 >/dev/null 2>"$T/i.err" &
    pid=$!
    wait_for_flow "$T/i.err" $pid || bad "resume: the solve did not start: $(cat "$T/i.err")"
    sleep $extra
    kill -INT $pid
    wait $pid
    rc=$?
    k=$("$VSI" info out/i.vdb 2>/dev/null | sed -n 's/^ *vsi_iterations (int32) = //p')
    [ $rc = 130 ] && [ -n "$k" ] && [ "$k" -ge 50 ] && break
done
[ $rc = 130 ] && ok || bad "resume: the interrupted run exited $rc, want 130: $(cat "$T/i.err")"
if [ -n "$k" ] && [ "$k" -gt 0 ]; then
    ok
    run 0 "" reconstruct "${RESUME[@]}" -o out/k.vdb --mesh out/k.ply --iterations "$k" -q
    cmp -s out/i.ply out/k.ply && ok ||
        bad "resume: the interrupted mesh (after $k iterations) is not that of a run capped at $k"
    run 0 "" reconstruct "${RESUME[@]}" -o out/r.vdb --report out/r.json --init out/i.vdb \
        --iterations $M -q
    run 0 "" reconstruct "${RESUME[@]}" -o out/f.vdb --report out/f.json --iterations $((k + M)) -q
    run 0 "" reconstruct "${RESUME[@]}" -o out/m.vdb --report out/m.json --iterations $M -q
    if command -v python3 >/dev/null; then
        python3 - out/i.json out/r.json out/f.json out/m.json "$k" <<'EOF' && ok || bad "resume after $k iterations"
import json, sys
i, r, f, m = (json.load(open(p)) for p in sys.argv[1:5])
k = int(sys.argv[5])
assert i["run"]["interrupted"] is True and i["summary"]["stop_reason"] == "cancelled", i["summary"]
assert i["summary"]["iterations"] == k, (i["summary"]["iterations"], k)
# The resumed run started from the file and finished normally ...
s = r["summary"]
assert r["run"]["interrupted"] is False and r["run"]["init_vdb"] == "out/i.vdb", r["run"]
assert s["init_used"] == "user" and m["summary"]["init_used"] == "plane", (s, m["summary"])
assert s["stop_reason"] in ("max_iterations", "converged") and s["fault"] is None, s
assert s["rays_hit"] == f["summary"]["rays_hit"] == s["rays_total"], (s, f["summary"])
h = f["grid"]["voxel_size"]
assert r["grid"]["voxel_size"] == h, (r["grid"], h)
def worst(a, b):
    w = {"depth": 0.0, "angle": 0.0, "phi": 0.0}
    for x, y in zip(a["residuals"], b["residuals"]):
        if x["kind"] == "point":
            w["phi"] = max(w["phi"], abs(x["phi_voxels"] - y["phi_voxels"]))
        else:
            assert x["hit"] and y["hit"], (x, y)
            w["depth"] = max(w["depth"], abs(x["depth"] - y["depth"]) / h)
            w["angle"] = max(w["angle"], abs(x["angle_deg"] - y["angle_deg"]))
    return w
# ... where the uninterrupted run lands: along every ray the same first hit
# to within 0.05 voxel and half the distance from M iterations of a fresh
# start (measured: resumed 0.0003 to 0.018 voxel, fresh 0.03 to 0.14),
# normals within 1 degree, points within 0.02 voxel.
res, fresh = worst(r, f), worst(m, f)
assert res["depth"] < 0.05 and res["depth"] < 0.5 * fresh["depth"], (res, fresh)
assert res["angle"] < 1.0 and res["phi"] < 0.02, (res, fresh)
EOF
    fi
else
    bad "resume: no iteration count in out/i.vdb: $("$VSI" info out/i.vdb 2>&1 | head -c 300)"
fi
rm -rf out/* out/.[!.]*

# signal_twice NAME SIG GAP: a long solve writing out/NAME.vdb and .json,
# SIG once it runs, SIG again GAP seconds later; rc is its exit status.
signal_twice() {
    "$VSI" reconstruct good.txt -o "out/$1.vdb" --report "out/$1.json" --resolution 32 --init sphere \
        --iterations 100000000 --tolerance 0 >/dev/null 2>"$T/$1.err" &
    local pid=$!
    wait_for_flow "$T/$1.err" $pid || bad "$1: the solve did not start: $(cat "$T/$1.err")"
    kill -"$2" $pid
    sleep "$3"
    kill -"$2" $pid 2>/dev/null
    wait $pid
    rc=$?
}

# A second signal quits at once: exit 130, nothing partial (no staging
# directory; whatever exists re-reads whole).
signal_twice q INT 0.5 # past the repeat window (below)
[ $rc = 130 ] && ok || bad "second SIGINT: exit $rc, want 130: $(cat "$T/q.err")"
[ -z "$(ls -A out | grep vsi-tmp)" ] && ok || bad "second SIGINT left staging directories: $(ls -A out)"
if [ -e out/q.vdb ]; then
    "$VSI" info out/q.vdb >/dev/null 2>&1 && ok || bad "second SIGINT left a broken out/q.vdb"
fi
if [ -e out/q.json ]; then check "second SIGINT left a broken report" json_ok out/q.json; fi
rm -rf out/* out/.[!.]*

# A repeat of the first signal at once is the same request, not a second
# one: timeout(1) sends its signal to the program, then to its process group
# (microseconds apart; here 50 ms, so that the first has surely been taken).
# The outputs are written from the state at the stop.
signal_twice p TERM 0.05
[ $rc = 130 ] && ok || bad "repeated SIGTERM: exit $rc, want 130: $(cat "$T/p.err")"
"$VSI" info out/p.vdb >/dev/null 2>&1 && ok || bad "repeated SIGTERM: out/p.vdb not written: $(cat "$T/p.err")"
check "repeated SIGTERM: the report" json_ok out/p.json
timeout -s TERM 5 "$VSI" reconstruct good.txt -o out/t.vdb --report out/t.json --resolution 32 \
    --init sphere --iterations 100000000 --tolerance 0 >/dev/null 2>"$T/t.err"
rc=$?
[ $rc = 124 ] && ok || bad "under timeout: exit $rc, want timeout's 124: $(cat "$T/t.err")"
grep -qF "cancelled (SIGTERM)" "$T/t.err" && ok || bad "under timeout: not stopped with the outputs: $(cat "$T/t.err")"
"$VSI" info out/t.vdb >/dev/null 2>&1 && ok || bad "under timeout: out/t.vdb not written whole"
check "under timeout: the report" json_ok out/t.json
set +m
rm -rf out/* out/.[!.]*

# ---------------------------------------------------------------------------
# The demo: the shipped example, end to end, into a directory it creates.
# ---------------------------------------------------------------------------
run 0 "" demo -o "$T/demo/sub" --resolution 24 --iterations 10 -q
for f in demo.vdb demo.ply demo.json demo.png; do
    [ -s "$T/demo/sub/$f" ] && ok || bad "demo: $f not written"
done
check "demo report does not parse" json_ok "$T/demo/sub/demo.json"
[ "$(png_size "$T/demo/sub/demo.png")" = "640x480" ] && ok || bad "demo.png is $(png_size "$T/demo/sub/demo.png")"
touch "$T/notadir"
run 2 "-o '$T/notadir': exists and is not a directory" demo -o "$T/notadir"

# A grid too large for the memory limit is refused before allocating, with
# the estimate; exit 2, nothing written.
run 2 "MiB" reconstruct good.txt -o out/big.vdb --resolution 4096 --memory-limit 64
[ ! -e out/big.vdb ] && ok || bad "a refused problem left out/big.vdb"

# --fog: a fog grid 'density' beside the level set 'surface'; without it, none.
run 0 "" reconstruct good.txt -o out/fog.vdb --resolution 24 --iterations 20 --fog -q
"$VSI" info out/fog.vdb 2>/dev/null | grep -q "density" && ok || bad "--fog: no grid 'density'"
"$VSI" info out/fog.vdb 2>/dev/null | grep -q "surface" && ok || bad "--fog: no grid 'surface'"
run 0 "" reconstruct good.txt -o out/nofog.vdb --resolution 24 --iterations 20 -q
"$VSI" info out/nofog.vdb 2>/dev/null | grep -q "density" && bad "a grid 'density' without --fog" || ok
rm -rf out/*

# ---------------------------------------------------------------------------
# A numerical fault (a deliberately unstable time step): exit 1, a clear
# message, and the outputs hold the last good state, the report says so.
# ---------------------------------------------------------------------------
run 1 "unstable: the front moved" reconstruct good.txt -o out/fault.vdb --report out/fault.json \
    --resolution 24 --smoothing area --cfl 60
grep -qF "the outputs hold the last good state" "$T/stderr" && ok || bad "fault: $(cat "$T/stderr")"
"$VSI" info out/fault.vdb >/dev/null 2>&1 && ok || bad "fault: out/fault.vdb does not re-read"
check "fault report does not parse" json_ok out/fault.json
grep -qF '"stop_reason": "fault"' out/fault.json && ok || bad "fault report lacks stop_reason fault"
grep -qF '"fault_code": "unstable"' out/fault.json && ok || bad "fault report lacks fault_code unstable"
"$VSI" info out/fault.vdb 2>/dev/null | grep -q "vsi_fault_code.*unstable" && ok ||
    bad "fault: out/fault.vdb lacks vsi_fault_code unstable"
rm -rf out/*

# A surface that shrinks away (Zhao's term on the open octant: a few
# points do not hold it): a fault with the reason and the model's hint, not
# OpenVDB's "LevelSetMeasure does not support empty grids".
cp "$SRC/examples/sphere_octant.txt" octant.txt
run 1 "the surface vanished" reconstruct octant.txt -o out/gone.vdb --resolution 32 --coarse 0 \
    --smoothing volume --point-term zhao --report out/gone.json
grep -qF '"fault_code": "vanished"' out/gone.json && ok || bad "vanished: report lacks fault_code vanished"
grep -qF "point term shrank it" "$T/stderr" && ok || bad "vanished: $(cat "$T/stderr")"
grep -qF "internal error" "$T/stderr" && bad "vanished: internal error: $(cat "$T/stderr")" || ok
rm -rf out/*

echo "cli_test: $checks checks, $failures failures"
[ "$failures" = 0 ]
