#!/bin/sh
# SPDX-License-Identifier: MIT
# The layer map's two copies, written from its one list (host/tools/layers.txt):
#   layers.sh --readme [ROOT]     the README's table (between its "layers.txt: begin/end" lines)
#   layers.sh --makefile [ROOT]   the Makefile's comment (the same)
#   layers.sh --check [ROOT]      fail when either copy differs from the list (make check)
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
    [ $bad -eq 0 ] || exit 1
    if [ "$mode" = --check ]; then echo "layers: the README's and the Makefile's layer maps are host/tools/layers.txt's"; fi
    ;;
*) echo "usage: layers.sh --readme|--makefile|--check|--update [ROOT]" >&2; exit 2 ;;
esac
