/* SPDX-License-Identifier: MIT */
/*
 * File-system fault injection for the tests (an LD_PRELOAD shim, as
 * SQLite's tests do with their VFS): the calls a command makes on paths
 * under PTCAL_FAULT_DIR, and on the descriptors it opened there, are
 * counted; the PTCAL_FAULT_AT-th fails (EIO; ENOSPC for write), or with
 * PTCAL_FAULT_KILL the process is killed just before it.  The count and
 * what failed go to PTCAL_FAULT_LOG at exit: "calls N failed NAME".
 * Counted: open openat write fsync fdatasync close fchmod fchown rename
 * renameat renameat2 link linkat unlink unlinkat (a name relative to a
 * directory descriptor by that directory's path).  PTCAL_FAULT_NOEXCHANGE
 * makes renameat2(RENAME_EXCHANGE) fail with EINVAL, uncounted, as on a
 * file system without it (the writer's fallback path).
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/syscall.h>
#include <unistd.h>

#define MAXFD 4096

static int tracked[MAXFD];
static long calls, at = -1;
static int kill_mode;
static const char *dir;
static size_t dirlen;
static const char *failed = "none";

static void init(void)
{
    static int done;
    if (done)
        return;
    done = 1;
    dir = getenv("PTCAL_FAULT_DIR");
    dirlen = dir ? strlen(dir) : 0;
    const char *a = getenv("PTCAL_FAULT_AT");
    at = a ? atol(a) : -1;
    kill_mode = getenv("PTCAL_FAULT_KILL") != NULL;
}

static int under(const char *path)
{
    init();
    return dir && path && strncmp(path, dir, dirlen) == 0 && (path[dirlen] == '/' || path[dirlen] == 0);
}

/* A name relative to a directory descriptor (the writer works through
 * one): under the directory when the descriptor's own path is. */
static int under_at(int dfd, const char *path)
{
    if (!path || path[0] == '/' || dfd == AT_FDCWD)
        return under(path);
    char proc[64], full[8192];
    snprintf(proc, sizeof proc, "/proc/self/fd/%d", dfd);
    const ssize_t n = readlink(proc, full, sizeof full - 1);
    if (n <= 0 || (size_t)n + 1 + strlen(path) >= sizeof full)
        return 0;
    full[n] = '/';
    strcpy(full + n + 1, path);
    return under(full);
}

static int fd_tracked(int fd) { return fd >= 0 && fd < MAXFD && tracked[fd]; }

/* 1 when this counted call is to fail (errno set) */
static int fault(const char *name, int err)
{
    calls++;
    if (calls != at)
        return 0;
    failed = name;
    if (kill_mode)
        raise(SIGKILL);
    errno = err;
    return 1;
}

#define REAL(ret, name, ...)                                                                                          \
    static ret (*real_##name)(__VA_ARGS__);                                                                           \
    if (!real_##name)                                                                                                 \
        real_##name = (ret(*)(__VA_ARGS__))dlsym(RTLD_NEXT, #name)

int open(const char *path, int flags, ...)
{
    REAL(int, open, const char *, int, ...);
    va_list ap;
    va_start(ap, flags);
    const mode_t mode = (flags & (O_CREAT | O_TMPFILE)) ? (mode_t)va_arg(ap, int) : 0;
    va_end(ap);
    const int u = under(path);
    if (u && fault("open", EIO))
        return -1;
    const int fd = real_open(path, flags, mode);
    if (u && fd >= 0 && fd < MAXFD)
        tracked[fd] = 1;
    return fd;
}

int openat(int dfd, const char *path, int flags, ...)
{
    REAL(int, openat, int, const char *, int, ...);
    va_list ap;
    va_start(ap, flags);
    const mode_t mode = (flags & (O_CREAT | O_TMPFILE)) ? (mode_t)va_arg(ap, int) : 0;
    va_end(ap);
    const int u = under_at(dfd, path);
    if (u && fault("openat", EIO))
        return -1;
    const int fd = real_openat(dfd, path, flags, mode);
    if (u && fd >= 0 && fd < MAXFD)
        tracked[fd] = 1;
    return fd;
}

ssize_t write(int fd, const void *buf, size_t n)
{
    REAL(ssize_t, write, int, const void *, size_t);
    if (fd_tracked(fd) && fault("write", ENOSPC))
        return -1;
    return real_write(fd, buf, n);
}

int fsync(int fd)
{
    REAL(int, fsync, int);
    if (fd_tracked(fd) && fault("fsync", EIO))
        return -1;
    return real_fsync(fd);
}

int fdatasync(int fd)
{
    REAL(int, fdatasync, int);
    if (fd_tracked(fd) && fault("fdatasync", EIO))
        return -1;
    return real_fdatasync(fd);
}

int close(int fd)
{
    REAL(int, close, int);
    if (fd_tracked(fd)) {
        tracked[fd] = 0;
        if (fault("close", EIO)) {
            real_close(fd); /* as Linux does: the descriptor is gone either way */
            errno = EIO;
            return -1;
        }
    }
    return real_close(fd);
}

int fchmod(int fd, mode_t mode)
{
    REAL(int, fchmod, int, mode_t);
    if (fd_tracked(fd) && fault("fchmod", EIO))
        return -1;
    return real_fchmod(fd, mode);
}

int fchown(int fd, uid_t u, gid_t g)
{
    REAL(int, fchown, int, uid_t, gid_t);
    if (fd_tracked(fd) && fault("fchown", EIO))
        return -1;
    return real_fchown(fd, u, g);
}

int rename(const char *a, const char *b)
{
    REAL(int, rename, const char *, const char *);
    if ((under(a) || under(b)) && fault("rename", EIO))
        return -1;
    return real_rename(a, b);
}

int renameat(int da, const char *a, int db, const char *b)
{
    REAL(int, renameat, int, const char *, int, const char *);
    if ((under_at(da, a) || under_at(db, b)) && fault("renameat", EIO))
        return -1;
    return real_renameat(da, a, db, b);
}

int renameat2(int da, const char *a, int db, const char *b, unsigned flags)
{
    REAL(int, renameat2, int, const char *, int, const char *, unsigned);
    if ((flags & RENAME_EXCHANGE) && (under_at(da, a) || under_at(db, b)) && getenv("PTCAL_FAULT_NOEXCHANGE")) {
        errno = EINVAL;
        return -1;
    }
    if ((under_at(da, a) || under_at(db, b)) && fault("renameat2", EIO))
        return -1;
    return real_renameat2(da, a, db, b, flags);
}

int link(const char *a, const char *b)
{
    REAL(int, link, const char *, const char *);
    if ((under(a) || under(b)) && fault("link", EIO))
        return -1;
    return real_link(a, b);
}

int linkat(int da, const char *a, int db, const char *b, int flags)
{
    REAL(int, linkat, int, const char *, int, const char *, int);
    if ((under_at(da, a) || under_at(db, b)) && fault("linkat", EIO))
        return -1;
    return real_linkat(da, a, db, b, flags);
}

int unlink(const char *p)
{
    REAL(int, unlink, const char *);
    if (under(p) && fault("unlink", EIO))
        return -1;
    return real_unlink(p);
}

int unlinkat(int d, const char *p, int flags)
{
    REAL(int, unlinkat, int, const char *, int);
    if (under_at(d, p) && fault("unlinkat", EIO))
        return -1;
    return real_unlinkat(d, p, flags);
}

__attribute__((destructor)) static void report(void)
{
    const char *log = getenv("PTCAL_FAULT_LOG");
    if (!log)
        return;
    char line[128];
    const int n = snprintf(line, sizeof line, "calls %ld failed %s\n", calls, failed);
    /* raw syscalls: the log is not ours to count */
    const int fd = (int)syscall(SYS_openat, AT_FDCWD, log, O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd >= 0) {
        syscall(SYS_write, fd, line, (size_t)n);
        syscall(SYS_close, fd);
    }
}
