# compare_records.awk — the point and specular records of two constraint
# files, in order (contour, normal and domain records are skipped):
#
#   awk -v tol=1e-9 -f compare_records.awk A.txt B.txt
#
# Prints the largest difference of the points' coordinates, the rays'
# origins, their unit directions and the unit light directions; exits 1 if
# the files hold different records or a difference exceeds tol.
function unit(f, k, o,   a, b, c, n) {
    a = v[f, k, o]; b = v[f, k, o + 1]; c = v[f, k, o + 2]; n = sqrt(a * a + b * b + c * c)
    u[1] = a / n; u[2] = b / n; u[3] = c / n
}
function absd(x) { return x < 0 ? -x : x }
FNR == 1 { f++ }
{ sub(/#.*/, "") }
$1 == "point" || $1 == "specular" {
    k = ++n[f]; kind[f, k] = $1
    for (i = 2; i <= NF; i++) v[f, k, i] = $i + 0
}
END {
    if (n[1] != n[2]) { printf "records: %d and %d\n", n[1], n[2]; exit 1 }
    mp = mo = md = ml = 0
    for (k = 1; k <= n[1]; k++) {
        if (kind[1, k] != kind[2, k]) { printf "record %d: %s and %s\n", k, kind[1, k], kind[2, k]; exit 1 }
        if (kind[1, k] == "point") {
            for (i = 2; i <= 4; i++) if (absd(v[1, k, i] - v[2, k, i]) > mp) mp = absd(v[1, k, i] - v[2, k, i])
            continue
        }
        for (i = 2; i <= 4; i++) if (absd(v[1, k, i] - v[2, k, i]) > mo) mo = absd(v[1, k, i] - v[2, k, i])
        for (o = 5; o <= 8; o += 3) {
            unit(1, k, o); a1 = u[1]; a2 = u[2]; a3 = u[3]
            unit(2, k, o)
            e = absd(a1 - u[1]); if (absd(a2 - u[2]) > e) e = absd(a2 - u[2]); if (absd(a3 - u[3]) > e) e = absd(a3 - u[3])
            if (o == 5 && e > md) md = e
            if (o == 8 && e > ml) ml = e
        }
    }
    printf "%d records: points %.2g, origins %.2g, directions %.2g, lights %.2g\n", n[1], mp, mo, md, ml
    worst = mp; if (mo > worst) worst = mo; if (md > worst) worst = md; if (ml > worst) worst = ml
    exit !(worst <= tol)
}
