#!/usr/bin/python3
# SPDX-License-Identifier: MIT
"""No file is written through another user's link (issue 26, item 1), and
two outputs naming one file are refused (item 5).

As root, a second user (nobody, uid 65534, through setpriv) plants links in
a sticky world-writable directory, as in the issue's reproducer:
    mkdir -m1777 S; mkdir -m700 R; echo s > R/secret; chmod 600 R/secret
    (as nobody) ln -s R/secret S/calib.yaml
    ptcal rig ... --out S/calib.yaml
and every command that writes (rig --out/--ros/--report, frames --report,
align --overlay, record's directory) must leave the secret byte-identical, mode included, with
fs.protected_symlinks 0 and 1 (set for the test where /proc/sys is
writable, restored after).  A user's own link keeps working (its target is
replaced, the link kept), also for an unprivileged user.  Without root the
second-user cases are skipped with a message; the same-file cases run.

usage: test_safety.py PTCAL
"""
import os
import shutil
import stat
import subprocess
import sys
import tempfile

PTCAL = os.path.abspath(sys.argv[1])
HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "host", "data")
SEQ = os.path.join(DATA, "seq_astronaut")
RIG = ["rig", "--camera", "sim", "--pan", "sim", "--tilt", "sim", "--settle", "0", "--quiet"]
NOBODY = ["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups"]
PROC = "/proc/sys/fs/protected_symlinks"
SECRET = b"s\n"

failed = 0
passed = 0


def check(cond, what):
    global failed, passed
    if cond:
        passed += 1
    else:
        failed += 1
        print("[FAIL] safety: " + what)


def run(args, as_nobody=False):
    cmd = ([*NOBODY] if as_nobody else []) + [PTCAL] + args
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


def nobody(*cmd):
    subprocess.run(NOBODY + list(cmd), check=True)


def secret_ok(path):
    st = os.lstat(path)
    return open(path, "rb").read() == SECRET and stat.S_IMODE(st.st_mode) == 0o600 and st.st_uid == 0


def listing(d):
    return sorted(os.listdir(d))


def attacks(base, label):
    """The planted links, each through one writer; the secret untouched."""
    s, r = os.path.join(base, "s"), os.path.join(base, "r")
    os.mkdir(s)
    os.chmod(s, 0o1777)
    os.mkdir(r, 0o700)
    secret = os.path.join(r, "secret")
    with open(secret, "wb") as f:
        f.write(SECRET)
    os.chmod(secret, 0o600)
    link = os.path.join(s, "calib.yaml")
    nobody("ln", "-s", secret, link)
    dirlink = os.path.join(s, "d")  # a directory component: S/d -> R
    nobody("ln", "-s", r, dirlink)
    # nobody's own (non-sticky) directory with nobody's link in it: refused
    # too (a write as root through it is as dangerous)
    home = os.path.join(s, "home")
    nobody("mkdir", "-m", "755", home)
    homelink = os.path.join(home, "c.yaml")
    nobody("ln", "-s", secret, homelink)
    ok = os.path.join(base, "ok.yaml")
    cases = [
        ("rig --out", RIG + ["--out", link], link, True),
        ("rig --ros", RIG + ["--out", ok, "--ros", link], link, True),
        ("rig --report", RIG + ["--out", ok, "--report", link], link, True),
        ("rig --out through a directory link", RIG + ["--out", os.path.join(dirlink, "secret")], dirlink, True),
        ("rig --out, a new file under a directory link", RIG + ["--out", os.path.join(dirlink, "new.yaml")],
         dirlink, True),
        ("rig --out, the link in the other user's own directory", RIG + ["--out", homelink], homelink, False),
        ("record --out under a directory link", ["record"] + RIG[1:] + ["--out", os.path.join(dirlink, "seq")],
         dirlink, True),
        ("frames --report", ["frames", SEQ, "--report", link], link, True),
        ("align --overlay", ["align", os.path.join(SEQ, "ref.pgm"), os.path.join(SEQ, "frame01.pgm"), "--overlay",
                             link], link, True),
    ]
    for what, args, named, sticky in cases:
        with open(secret, "wb") as f:  # as it was, whatever an earlier case did
            f.write(SECRET)
        os.chmod(secret, 0o600)
        for n in listing(r):
            if n != "secret":
                shutil.rmtree(os.path.join(r, n)) if os.path.isdir(os.path.join(r, n)) else os.unlink(os.path.join(r, n))
        r_ = run(args)
        where = "%s (%s)" % (what, label)
        check(r_.returncode != 0, "%s: exit %d" % (where, r_.returncode))
        check(secret_ok(secret), "%s: the secret changed: %r" % (where, open(secret, "rb").read()[:40]))
        check(listing(r) == ["secret"], "%s: %s holds %s" % (where, r, listing(r)))
        check(os.path.islink(link) and os.readlink(link) == secret, "%s: the planted link changed" % where)
        check(not any(n.startswith(".ptcal-tmp") for n in listing(s)), "%s: temporaries left in %s" % (where, s))
        msg = r_.stderr
        check(named in msg and "symbolic link of another user (uid 65534" in msg and "refusing to follow" in msg,
              "%s: the message does not name the link and the reason: %r" % (where, msg))
        check(("world-writable sticky directory" in msg) == sticky, "%s: the sticky directory said or not: %r"
              % (where, msg))
        if what.startswith(("rig", "record")):
            # refused before the run: nothing written, no JSON
            check(r_.returncode == 1 and r_.stdout == "" and not os.path.exists(ok),
                  "%s: exit %d, stdout %r, %s written" % (where, r_.returncode, r_.stdout[:40], ok))


def own_links(base):
    """A user's own link works: the target replaced, the link kept."""
    # root's own link in the sticky directory, to a root file
    s = os.path.join(base, "s")
    os.mkdir(s)
    os.chmod(s, 0o1777)
    target = os.path.join(base, "mine.yaml")
    with open(target, "w") as f:
        f.write("old\n")
    link = os.path.join(s, "calib.yaml")
    os.symlink(target, link)
    r_ = run(RIG + ["--out", link])
    check(r_.returncode == 0, "root's own link in a sticky directory: %s" % r_.stderr)
    check(os.path.islink(link) and open(target).read().startswith("%YAML:1.0"), "root's own link: target not written")
    # an unprivileged user: their own link in their own directory (as
    # --out ~/calib.yaml, a link to ~/cal/calib.yaml), and root's link (a
    # system link) on the way to their directory
    home = os.path.join(base, "home")
    os.mkdir(home, 0o755)
    os.chown(home, 65534, 65534)
    nobody("mkdir", "-m", "755", os.path.join(home, "cal"))
    real = os.path.join(home, "cal", "calib.yaml")
    nobody("sh", "-c", "echo old > '%s'" % real)
    mylink = os.path.join(home, "calib.yaml")
    nobody("ln", "-s", "cal/calib.yaml", mylink)
    r_ = run(RIG + ["--out", mylink], as_nobody=True)
    check(r_.returncode == 0, "nobody's own link: exit %d: %s" % (r_.returncode, r_.stderr))
    check(os.path.islink(mylink) and os.readlink(mylink) == "cal/calib.yaml", "nobody's own link: not kept")
    check(open(real).read().startswith("%YAML:1.0") and os.stat(real).st_uid == 65534,
          "nobody's own link: its target not written as nobody's")
    check(listing(home) == ["cal", "calib.yaml"] and listing(os.path.join(home, "cal")) == ["calib.yaml"],
          "nobody's own link: left %s" % listing(home))
    syslink = os.path.join(base, "sys")
    os.symlink(home, syslink)
    r_ = run(RIG + ["--out", os.path.join(syslink, "calib.yaml"), "--ros", os.path.join(syslink, "ros.yaml")],
             as_nobody=True)
    check(r_.returncode == 0 and os.path.exists(os.path.join(home, "ros.yaml")),
          "nobody through root's directory link: exit %d: %s" % (r_.returncode, r_.stderr))


def third_user(base):
    """An unprivileged caller is protected too: uid 65533 (no account
    needed with setpriv) plants a link in a sticky directory to nobody's
    file; ptcal run as nobody refuses it."""
    s = os.path.join(base, "s")
    os.mkdir(s)
    os.chmod(s, 0o1777)
    home = os.path.join(base, "home")
    os.mkdir(home, 0o755)
    os.chown(home, 65534, 65534)
    mine = os.path.join(home, "nobody.yaml")
    with open(mine, "w") as f:
        f.write("nobody's\n")
    os.chown(mine, 65534, 65534)
    link = os.path.join(s, "calib.yaml")
    subprocess.run(["setpriv", "--reuid=65533", "--regid=65533", "--clear-groups", "ln", "-s", mine, link], check=True)
    r_ = run(RIG + ["--out", link], as_nobody=True)
    check(r_.returncode == 1 and "symbolic link of another user (uid 65533; you are uid 65534)" in r_.stderr,
          "a third user's link, ptcal as nobody: exit %d, %r" % (r_.returncode, r_.stderr))
    check(open(mine).read() == "nobody's\n", "a third user's link: nobody's file changed")


def same_file(base):
    """--out, --ros and --report naming one file: refused before the run."""
    x = os.path.join(base, "x.yaml")
    for args, what in (([x, "--ros", x], "--out X --ros X (new)"),
                       ([x, "--report", os.path.join(base, ".", "x.yaml")], "--out X --report ./X (new)"),
                       ([os.path.join(base, "y.yaml"), "--ros", x, "--report", x], "--ros X --report X (new)")):
        r_ = run(RIG + ["--out"] + args)
        check(r_.returncode == 1 and "name the same file" in r_.stderr and r_.stdout == "",
              "%s: exit %d, %r" % (what, r_.returncode, r_.stderr))
        check(listing(base) == [], "%s: wrote %s" % (what, listing(base)))
    with open(x, "w") as f:
        f.write("previous\n")
    hard = os.path.join(base, "hard.yaml")
    os.link(x, hard)
    soft = os.path.join(base, "soft.yaml")
    os.symlink("x.yaml", soft)
    for other, what in ((hard, "a hard link"), (soft, "the user's own symlink")):
        r_ = run(RIG + ["--out", x, "--ros", other])
        check(r_.returncode == 1 and "name the same file" in r_.stderr,
              "--out X --ros %s to X: exit %d, %r" % (what, r_.returncode, r_.stderr))
        check(open(x).read() == "previous\n", "--out X --ros %s to X: X changed" % what)
    check(listing(base) == ["hard.yaml", "soft.yaml", "x.yaml"], "same file: left %s" % listing(base))
    # different files in one directory still work
    r_ = run(RIG + ["--out", x, "--ros", os.path.join(base, "ros.yaml")])
    check(r_.returncode == 0 and open(x).read().startswith("%YAML:1.0"), "two files: %s" % r_.stderr)


def main():
    root = os.geteuid() == 0
    with tempfile.TemporaryDirectory() as t:
        same_file(t)
    if not root:
        print("safety: not root: the second-user cases (setpriv to nobody) are skipped")
    else:
        try:
            orig = open(PROC).read().strip()
        except OSError:
            orig = None
        writable = orig is not None and os.access(PROC, os.W_OK)
        if writable:
            try:
                with open(PROC, "w") as f:
                    f.write(orig)
            except OSError:
                writable = False
        settings = ["0", "1"] if writable else [orig]
        if not writable:
            print("safety: %s not writable: only with protected_symlinks = %s" % (PROC, orig))
        try:
            for v in settings:
                if writable:
                    with open(PROC, "w") as f:
                        f.write(v)
                with tempfile.TemporaryDirectory() as t:
                    os.chmod(t, 0o755)  # nobody walks into it
                    attacks(t, "protected_symlinks=%s" % v)
        finally:
            if writable:
                with open(PROC, "w") as f:
                    f.write(orig)
        for f in (own_links, third_user):
            with tempfile.TemporaryDirectory() as t:
                os.chmod(t, 0o755)
                f(t)
    print("safety: %d checks, %s" % (passed + failed, "ok" if not failed else "%d FAILED" % failed))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
