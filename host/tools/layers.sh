#!/bin/sh
# SPDX-License-Identifier: MIT
# The layer map's two copies, written from its one list (host/tools/layers.txt):
#   layers.sh --readme [ROOT]     the README's table (between its "layers.txt: begin/end" lines)
#   layers.sh --makefile [ROOT]   the Makefile's comment (the same)
#   layers.sh --check [ROOT]      fail when either copy differs from the list, or the list
#                                 misses a folder of the tree or names one without files (make check)
#   layers.sh --update [ROOT]     rewrite both copies
set -eu
mode=${1:-}
root=${2:-$(dirname "$0")/../..}
map=$root/host/tools/layers.txt
gen() { # readme | makefile
    awk -v how="$1" '
    /^#/ || /^[ \t]*$/ { next }
    /^[ \t]/ { sub(/^[ \t]+/, ""); what[n] = what[n] (what[n] == "" ? "" : " ") $0; next }
    { n++; sub(/:$/, "", $1); dir[n] = $1; from[n] = ""
      for (i = 2; i <= NF; i++) from[n] = from[n] (i > 2 ? " " : "") $i
      if (from[n] == "-") from[n] = ""; else if (from[n] == "*") from[n] = "any folder" }
    END {
        if (how == "readme") print "| folder | what is here | may include from (besides itself) |\n|---|---|---|"
        else print "# The layer map, generated from host/tools/layers.txt (make check holds every\n" \
                   "# #include \"...\" to it): each folder <- the folders it may include from."
        for (i = 1; i <= n; i++) {
            if (how == "readme") {
                f = from[i]; if (f == "") f = "-"; else if (f != "any folder") { gsub(/ /, "` `", f); f = "`" f "`" }
                printf "| `%s` | %s | %s |\n", dir[i], what[i], f
            } else {
                printf "#   %-15s <- %s\n", dir[i], from[i] == "" ? "(only itself)" : from[i]
            }
        }
    }' "$map"
}
copy() { # file: the lines between its begin and end markers
    awk '/layers\.txt: end/ { p = 0 } p { print } /layers\.txt: begin/ { p = 1 }' "$1"
}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
case $mode in
--readme) gen readme ;;
--makefile) gen makefile ;;
--check | --update)
    bad=0
    for f in README.md:readme Makefile:makefile; do
        file=$root/${f%%:*}
        gen "${f#*:}" > "$tmp/want"
        grep -q 'layers\.txt: begin' "$file" && grep -q 'layers\.txt: end' "$file" ||
            { echo "[FAIL] layers: ${f%%:*} has no layers.txt: begin/end lines"; exit 1; }
        if [ "$mode" = --update ]; then
            awk -v want="$tmp/want" '/layers\.txt: end/ { p = 0 } !p { print }
                /layers\.txt: begin/ { p = 1; while ((getline s < want) > 0) print s }' "$file" > "$tmp/new"
            cat "$tmp/new" > "$file"
        elif ! copy "$file" | diff -u "$tmp/want" - > "$tmp/diff"; then
            echo "[FAIL] layers: ${f%%:*}'s layer map is not host/tools/layers.txt's" \
                 "(sh host/tools/layers.sh --update writes it):"
            cat "$tmp/diff"; bad=1
        fi
    done
    # and the list names every folder: each listed one holds a file, each file is in a listed one
    if [ "$mode" = --check ]; then
        { git -C "$root" ls-files 2>/dev/null | grep . ||
          (cd "$root" && find . \( -name build -o -name .git -o -name __pycache__ \) -prune -o -type f -print |
           sed 's|^\./||'); } |
        awk 'NR == FNR { if ($0 ~ /^[^# \t]/) { sub(/:$/, "", $1); d[++n] = $1 } next }
             { p = $0; sub(/[^\/]*$/, "", p); if (p == "") next; ok = 0
               for (i = 1; i <= n; i++) if (index(p, d[i]) == 1) { ok = 1; used[i] = 1 } else if (index(d[i], p) == 1) ok = 1
               if (!ok && !(p in told)) { told[p]; print "[FAIL] layers: folder " p " is not in host/tools/layers.txt"; bad = 1 } }
             END { for (i = 1; i <= n; i++) if (!used[i]) { print "[FAIL] layers: " d[i] " in host/tools/layers.txt holds no file"; bad = 1 }
                   exit bad }' "$map" - || bad=1
    fi
    [ $bad -eq 0 ] || exit 1
    if [ "$mode" = --check ]; then
        echo "layers: host/tools/layers.txt names every folder; the README's and the Makefile's maps are its own"
    fi
    ;;
*) echo "usage: layers.sh --readme|--makefile|--check|--update [ROOT]" >&2; exit 2 ;;
esac
