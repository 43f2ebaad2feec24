#!/bin/sh
# SPDX-License-Identifier: MIT
# check_layers.sh and layers.sh --check on a copy of the tree's sources:
# the copy as it is passes; each planted include that goes up, sideways or
# to a CLI header from a port, a source file or a folder outside the map, a
# listed folder gone, and a README or Makefile whose layer map is not the
# list's must fail (and a planted include the map allows must not).
set -u
root=$(cd "$(dirname "$0")/.." && pwd)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
tar -C "$root" --exclude=./build --exclude=./.git --exclude=__pycache__ -cf - . | tar -C "$tmp" -xf -
pass=0 fail=0
try() { # name, expect (0 pass / 1 fail), file, change ("" none, "s,..,..," an edit, else a line to add), check
    if [ -n "$4" ] && [ ! -f "$tmp/$3" ]; then # a plant in a file that is gone tests nothing
        echo "[FAIL] test_layers: $1: $3 does not exist"; fail=$((fail + 1)); return; fi
    case $4 in
    "") ;;
    s,*) cp "$tmp/$3" "$tmp/saved"; sed "$4" "$tmp/saved" > "$tmp/$3" ;;
    *) cp "$tmp/$3" "$tmp/saved"; printf '%s\n' "$4" >> "$tmp/$3" ;;
    esac
    if [ -n "$4" ] && cmp -s "$tmp/saved" "$tmp/$3"; then got="no change planted"
    elif [ "$5" = layers ]; then sh "$root/host/tools/check_layers.sh" "$tmp" > "$tmp/out" 2>&1; got=$?
    else sh "$root/host/tools/layers.sh" --check "$tmp" > "$tmp/out" 2>&1; got=$?; fi
    [ -z "$4" ] || mv "$tmp/saved" "$tmp/$3"
    # a failure must be the planted one: the check's verdict naming the file (an include's at the line's start)
    if [ "$got" = "$2" ] && { [ "$2" -eq 0 ] || { grep -q "^\[FAIL\]" "$tmp/out" &&
         { [ "$5" = copies ] || grep -q "^$3: " "$tmp/out"; } && { [ "$5" = layers ] || grep -qF -- "$3" "$tmp/out"; }; }; }
    then pass=$((pass + 1)); else
        echo "[FAIL] test_layers: $1: $got, want $2: $(cat "$tmp/out")"; fail=$((fail + 1)); fi
}
try tree 0 - "" layers
try copies 0 - "" copies
try port_includes_cli 1 ports/replay.c '#include "cmds.h"' layers
try port_up_relative 1 ports/sim/simrig.h '#include "../../host/cli/opts.h"' layers
try core_sideways 1 src/calib/calib.c '#include "align/align_int.h"' layers
try core_up 1 src/base/status.c '#include "linalg/linalg_int.h"' layers
try core_to_host 1 src/linalg/lsq.c '#include "pgm.h"' layers
try io_up 1 host/io/pgm.c '#include "replay.h"' layers
try rig_down 0 src/rig/routine.c '#include "align/align_int.h"' layers
try cli_down 0 host/cli/ptcal.c '#include "replay.h"' layers
try test_any 0 tests/test_pgm.c '#include "calib/calib_int.h"' layers
mkdir -p "$tmp/src/extra" && echo 'int x;' > "$tmp/src/extra/x.c"
try unmapped_folder 1 src/extra/x.c "" layers
rm -r "$tmp/src/extra"
try readme_edited 1 README.md 's,^\(| `ports/` .*\) |$,\1 `host/cli/` |,' copies
try makefile_edited 1 Makefile 's,^\(#   ports/ .*\)$,\1 host/cli/,' copies
try list_edited 1 host/tools/layers.txt 's,^ports/: ,ports/: host/cli/ ,' copies
mkdir -p "$tmp/planted" && echo "X := 1" > "$tmp/planted/extra.mk"
try unlisted_folder 1 "folder planted/ is not in" "" copies
rm -r "$tmp/planted"
mv "$tmp/docs" "$tmp/host/data/docs"
try listed_folder_gone 1 "docs/ in host/tools/layers.txt holds no file" "" copies
mv "$tmp/host/data/docs" "$tmp/docs"
try copies_again 0 - "" copies
echo "test_layers: $pass passed, $fail failed"
[ "$fail" -eq 0 ]
