#!/usr/bin/python3
# SPDX-License-Identifier: MIT
"""Worst-case stack depth of the core from GCC's -fcallgraph-info=su output.

Reads every *.ci file in DIR (one per object), builds the call graph with
each function's frame size, and prints the deepest path from --entry (and
the worst over all public entry points).  Calls to functions outside the
core (libm) are counted with the frame sizes GCC does not know as 0 and
listed.  Fails (exit 1) on recursion or a dynamic/bounded frame, which the
core must not have.

Usage: stack_usage.py DIR [--entry NAME] [--label TEXT] [--limit BYTES] [--brief]
(--brief: the entry's line only)
"""
import glob
import os
import re
import sys

NODE = re.compile(r'node: \{ title: "([^"]+)" label: "[^\\]*\\n[^\\"]*(?:\\n(\d+) bytes \((\w+)\))?')
EDGE = re.compile(r'edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"')


def main(argv):
    d = argv[1]
    entry = None
    label = ""
    limit = None
    brief = False
    i = 2
    while i < len(argv):
        if argv[i] == "--entry":
            entry = argv[i + 1]
            i += 2
        elif argv[i] == "--label":
            label = argv[i + 1]
            i += 2
        elif argv[i] == "--limit":
            limit = int(argv[i + 1])
            i += 2
        elif argv[i] == "--brief":
            brief = True
            i += 1
        else:
            sys.exit("stack_usage: unknown argument %s" % argv[i])
    frame, kind, calls = {}, {}, {}
    for f in glob.glob(os.path.join(d, "**", "*.ci"), recursive=True):
        for line in open(f):
            m = NODE.search(line)
            if m:
                name = m.group(1)
                if m.group(2) is not None:
                    frame[name] = int(m.group(2))
                    kind[name] = m.group(3)
                else:
                    frame.setdefault(name, None)
                continue
            m = EDGE.search(line)
            if m:
                calls.setdefault(m.group(1), set()).add(m.group(2))
    bad = [n for n, k in kind.items() if k != "static"]
    if bad:
        print("stack_usage: non-static frames: %s" % ", ".join(sorted(bad)))
        return 1
    memo, external = {}, set()

    def depth(n, stack):
        if n in stack:
            raise RuntimeError("recursion through %s" % n)
        if n in memo:
            return memo[n]
        own = frame.get(n)
        if own is None:
            external.add(n)
            own = 0
        best, path = 0, []
        for c in calls.get(n, ()):
            dd, pp = depth(c, stack | {n})
            if dd > best:
                best, path = dd, pp
        memo[n] = (own + best, [n] + path)
        return memo[n]

    try:
        roots = [entry] if entry else [n for n in frame if frame[n] is not None and n.startswith("ptcal_")
                                       and not n.startswith("ptcal__")]
        worst = max((depth(r, frozenset()) for r in roots), key=lambda t: t[0])
        allpub = [n for n in frame if frame[n] is not None and not n.startswith("ptcal__") and n.startswith("ptcal_")]
        overall = max((depth(r, frozenset()) for r in allpub), key=lambda t: t[0])
    except RuntimeError as e:
        print("stack_usage: %s" % e)
        return 1
    print("cross (%s): worst stack from %s: %d bytes via %s" % (label, roots[0] if entry else "any",
                                                                  worst[0], " > ".join(worst[1])))
    if brief:
        return 1 if limit is not None and worst[0] > limit else 0
    print("cross (%s): worst stack over all public functions: %d bytes (%s)" % (label, overall[0], overall[1][0]))
    ext = sorted(e for e in external if not e.startswith("ptcal"))
    if ext:
        print("cross (%s): library calls counted as 0 bytes: %s" % (label, " ".join(ext)))
    if limit is not None and worst[0] > limit:
        print("stack_usage: %d bytes exceeds the limit of %d" % (worst[0], limit))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
