#!/usr/bin/python3
# SPDX-License-Identifier: MIT
"""File-system faults in the calibration write (tests/fault/faultfs.c, an
LD_PRELOAD shim): `ptcal rig` writes the OpenCV and the ROS file over
existing ones while each of its file-system calls in turn fails, then while
the process is killed before each of them in turn, then killed at 20 random
times of a whole run.  After a failure both files are byte-identical to the
previous ones (mode included) and no temporary file is left; after a kill
each file is either the previous one or the new one, whole, and the next
write removes what the killed process left.

usage: test_faults.py PTCAL FAULTFS.so
"""
import os
import random
import signal
import subprocess
import sys
import tempfile
import time

PTCAL, SHIM = sys.argv[1], sys.argv[2]
OLD = {"c.yaml": b"%YAML:1.0\n---\nprevious: opencv\n", "r.yaml": b"previous: ros\n"}
MODE = 0o640


def args(d):
    return [PTCAL, "rig", "--camera", "sim", "--pan", "sim", "--tilt", "sim", "--settle", "0", "--quiet",
            "--out", os.path.join(d, "c.yaml"), "--ros", os.path.join(d, "r.yaml")]


def reset(d):
    for n in os.listdir(d):
        os.unlink(os.path.join(d, n))
    for n, b in OLD.items():
        with open(os.path.join(d, n), "wb") as f:
            f.write(b)
        os.chmod(os.path.join(d, n), MODE)


def env(d, at, kill=False):
    # SOURCE_DATE_EPOCH: the calibration's time in the file is fixed, so every run writes the same bytes
    e = dict(BASE_ENV, SOURCE_DATE_EPOCH="1800000000", LD_PRELOAD=SHIM, PTCAL_FAULT_DIR=d, PTCAL_FAULT_AT=str(at),
             PTCAL_FAULT_LOG=os.path.join(os.path.dirname(d), "fault.log"),
             ASAN_OPTIONS="verify_asan_link_order=0:" + os.environ.get("ASAN_OPTIONS", ""))
    if kill:
        e["PTCAL_FAULT_KILL"] = "1"
    return e


def contents(d):
    return {n: open(os.path.join(d, n), "rb").read() for n in OLD}


def temporaries(d):
    return sorted(n for n in os.listdir(d) if n not in OLD)


failed = 0
BASE_ENV = dict(os.environ)


def check(cond, what):
    global failed
    if not cond:
        failed += 1
        print("[FAIL] faults: " + what)


for mode in ("", " (file system without RENAME_EXCHANGE: the hard-link fallback)"):
    BASE_ENV = dict(os.environ)
    if mode:
        BASE_ENV["PTCAL_FAULT_NOEXCHANGE"] = "1"
    with tempfile.TemporaryDirectory() as t:
        d = os.path.join(t, "calib")
        os.mkdir(d)
        log = os.path.join(t, "fault.log")
        # the calls of a clean run, and the new files it writes
        reset(d)
        r = subprocess.run(args(d), env=env(d, 0), capture_output=True)
        assert r.returncode == 0, r.stderr
        calls = int(open(log).read().split()[1])
        # the shim must see the writer's calls (relative to its directory's descriptor too)
        check(calls >= 10, "only %d file-system calls counted in a write" % calls)
        new = contents(d)
        assert new != OLD and all(b.endswith(b"\n") for b in new.values())
        check(all(os.stat(os.path.join(d, n)).st_mode & 0o777 == MODE for n in OLD), "the old mode was not kept")
        check(temporaries(d) == [], "a clean run left %s" % temporaries(d))
        injected = recovered = 0
        for k in range(1, calls + 1):
            reset(d)
            r = subprocess.run(args(d), env=env(d, k), capture_output=True)
            what = open(log).read().split()[3]
            got = contents(d)
            left = temporaries(d)
            if r.returncode != 0:
                injected += 1
                check(got == OLD, "call %d (%s) failed: the files changed" % (k, what))
                check(all(os.stat(os.path.join(d, n)).st_mode & 0o777 == MODE for n in OLD),
                      "call %d (%s): mode changed" % (k, what))
                check(r.stdout == b"" and b"left as they were" in r.stderr,
                      "call %d (%s): %r" % (k, what, r.stderr))
            else:
                # a failure after the commit point (cleaning up): the new files
                check(got == new, "call %d (%s) failed and exit 0, but the files are not the new ones" % (k, what))
            if left:
                # only a failed unlink may leave one; the next write removes it
                check(what.startswith("unlink"), "call %d (%s) left %s" % (k, what, left))
                r2 = subprocess.run(args(d), env=env(d, 0), capture_output=True)
                check(r2.returncode == 0 and temporaries(d) == [], "call %d: the next write left %s" % (k, temporaries(d)))
                recovered += 1
        # killed just before each call: each file old or new, whole
        kills = 0
        for k in range(1, calls + 1):
            reset(d)
            r = subprocess.run(args(d), env=env(d, k, kill=True), capture_output=True)
            got = contents(d)
            if r.returncode == -signal.SIGKILL:
                kills += 1
            for n in OLD:
                check(got[n] in (OLD[n], new[n]), "killed before call %d: %s is neither old nor new" % (k, n))
            r2 = subprocess.run(args(d), env=env(d, 0), capture_output=True)
            check(r2.returncode == 0 and contents(d) == new and temporaries(d) == [],
                  "killed before call %d: the next write left %s" % (k, temporaries(d)))
        # 20 kills at random times of a whole run (the computation and the write)
        reset(d)
        t0 = time.monotonic()
        subprocess.run(args(d), env=env(d, 0), capture_output=True)
        whole = time.monotonic() - t0
        rnd = random.Random(20261215)
        for i in range(20):
            reset(d)
            p = subprocess.Popen(args(d), env=env(d, 0), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            time.sleep(rnd.uniform(0, whole * 1.1))
            p.send_signal(signal.SIGKILL)
            p.wait()
            got = contents(d)
            for n in OLD:
                check(got[n] in (OLD[n], new[n]), "random kill %d: %s is neither old nor new" % (i, n))
            r2 = subprocess.run(args(d), env=env(d, 0), capture_output=True)
            check(r2.returncode == 0 and temporaries(d) == [], "random kill %d: the next write left %s" % (i, temporaries(d)))
        print("faults: %d file-system calls in a write; %d injected failures left both files as they were "
              "(%d leftovers removed by the next write); %d kills before a call, 20 random kills: every file old or "
              "new, whole%s: %s" % (calls, injected, recovered, kills, mode, "ok" if not failed else "%d FAILED" % failed))
sys.exit(1 if failed else 0)
