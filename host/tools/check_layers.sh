#!/bin/sh
# SPDX-License-Identifier: MIT
# make check: every #include "..." of the tree's C and C++ files against the
# layer map (host/tools/layers.txt).  The named file (the includer's
# neighbour, else every tree file whose path ends so) must sit in the
# includer's own folder or in one it may include from; a source file in no
# folder of the map fails too.  Exit 1 on either.   sh check_layers.sh [ROOT]
cd "${1:-$(dirname "$0")/../..}" || exit 2
find . \( -name build -o -name .git \) -prune -o -type f \( -name '*.[ch]' -o -name '*.[ch]pp' \) -print |
sed 's|^\./||' | sort | awk '
NR == FNR { if ($0 ~ /^[^# \t]/) { sub(/:$/, "", $1); d[++n] = $1; for (i = 2; i <= NF; i++) ok[$1 " " $i] } next }
{ f[++m] = $0; is[$0] }
function layer(p,  i, b) { for (i = 1; i <= n; i++) if (index(p, d[i]) == 1 && length(d[i]) > length(b)) b = d[i]; return b }
function hit(a, t, s) { if (a != layer(t) && !((a " " layer(t)) in ok) && !((a " *") in ok)) {
    printf "%s: #include \"%s\" reaches %s, which %s may not include\n", f[j], s, layer(t), a; bad = 1 } }
END { for (j = 1; j <= m; j++) { a = layer(f[j]); here = f[j]; sub(/[^\/]*$/, "", here)
        if (a == "") { print f[j] ": in no folder of host/tools/layers.txt"; bad = 1 }
        while ((getline s < f[j]) > 0) {
            if (s !~ /^[ \t]*#[ \t]*include[ \t]*"/) continue
            split(s, q, "\""); t = q[2]; if ((here t) in is) { hit(a, here t, t); continue }
            while (sub(/^\.\.?\//, "", t)) ;
            for (k = 1; k <= m; k++) if (f[k] == t || substr(f[k], length(f[k]) - length(t)) == "/" t) hit(a, f[k], q[2]) }
        close(f[j]) }
    if (bad) print "[FAIL] layers: an #include against host/tools/layers.txt (above)"
    else print "layers: every #include \"...\" of " m " files keeps to host/tools/layers.txt"
    exit bad }' host/tools/layers.txt -
