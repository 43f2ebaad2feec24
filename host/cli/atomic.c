/* SPDX-License-Identifier: MIT */
/* All-or-nothing file writes: see atomic.h. */
#define _GNU_SOURCE /* renameat2 */
#include "atomic.h"

#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#define TMP_PREFIX ".ptcal-tmp-"

typedef struct {
    char target[PATH_MAX]; /* the file written (a symlink resolved) */
    char dir[PATH_MAX];
    char tmp[PATH_MAX];    /* staged new bytes; after an exchange, the old ones */
    int have_tmp;
    int existed;
    int swapped;   /* 1 exchanged, 2 renamed (no old file), 3 through a link */
    char keep[PATH_MAX]; /* swapped == 3: the hard link holding the old file */
} item;

static void fail_msg(char *err, size_t errlen, const char *what, const char *path)
{
    if (err && errlen)
        snprintf(err, errlen, "%s %s: %s", what, path, strerror(errno));
}

/* The file to write for path: path itself, or the target of a symlink. */
static int resolve(const char *path, item *it)
{
    struct stat st;
    if (lstat(path, &st) == 0 && S_ISLNK(st.st_mode)) {
        if (!realpath(path, it->target))
            return -1; /* dangling: ENOENT */
    } else {
        if (strlen(path) >= sizeof it->target) {
            errno = ENAMETOOLONG;
            return -1;
        }
        strcpy(it->target, path);
    }
    const char *slash = strrchr(it->target, '/');
    if (!slash)
        strcpy(it->dir, ".");
    else if (slash == it->target)
        strcpy(it->dir, "/");
    else {
        const size_t dl = (size_t)(slash - it->target); /* < sizeof dir: target is as long */
        memcpy(it->dir, it->target, dl);
        it->dir[dl] = 0;
    }
    return 0;
}

/* Remove the temporary files of processes that no longer exist. */
static void clean_stale(const char *dir)
{
    DIR *d = opendir(dir);
    if (!d)
        return;
    const struct dirent *e;
    const size_t pl = strlen(TMP_PREFIX);
    while ((e = readdir(d)) != NULL) {
        if (strncmp(e->d_name, TMP_PREFIX, pl) != 0)
            continue;
        char *end;
        const long pid = strtol(e->d_name + pl, &end, 10);
        if (end == e->d_name + pl || *end != '-' || pid <= 0 || pid == (long)getpid())
            continue;
        if (kill((pid_t)pid, 0) == 0 || errno != ESRCH)
            continue; /* alive, or not ours to judge */
        char p[PATH_MAX];
        if (snprintf(p, sizeof p, "%s/%s", dir, e->d_name) < (int)sizeof p)
            unlink(p);
    }
    closedir(d);
}

/* A new empty file of a fresh name in dir, created exclusively, never
 * through a link; its name in out. */
static int create_tmp(const char *dir, char *out, size_t cap, mode_t mode)
{
    static unsigned counter;
    for (int attempt = 0; attempt < 100; attempt++) {
        struct timespec ts;
        clock_gettime(CLOCK_REALTIME, &ts);
        const unsigned r = (unsigned)ts.tv_nsec * 2654435761u ^ (++counter * 40503u) ^ (unsigned)getpid();
        if (snprintf(out, cap, "%s/" TMP_PREFIX "%ld-%08x", dir, (long)getpid(), r) >= (int)cap) {
            errno = ENAMETOOLONG;
            return -1;
        }
        const int fd = open(out, O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, mode);
        if (fd >= 0 || errno != EEXIST)
            return fd;
    }
    errno = EEXIST;
    return -1;
}

static int write_all(int fd, const unsigned char *p, size_t n)
{
    while (n > 0) {
        const ssize_t w = write(fd, p, n);
        if (w < 0 && errno == EINTR)
            continue;
        if (w <= 0) {
            if (w == 0)
                errno = EIO;
            return -1;
        }
        p += w;
        n -= (size_t)w;
    }
    return 0;
}

static int sync_dir(const char *dir)
{
    const int fd = open(dir, O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (fd < 0)
        return errno == EACCES ? 0 : -1; /* writable, not readable: nothing to sync by */
    const int rc = fsync(fd);
    const int saved = errno;
    close(fd);
    errno = saved;
    return rc;
}

/* Stage the new bytes of one file. */
static int stage(item *it, const void *data, size_t size, char *err, size_t errlen)
{
    struct stat st;
    it->existed = stat(it->target, &st) == 0;
    if (it->existed && !S_ISREG(st.st_mode)) {
        errno = EISDIR;
        fail_msg(err, errlen, "cannot replace", it->target);
        return -1;
    }
    mode_t mode;
    if (it->existed) {
        mode = st.st_mode & 07777;
    } else {
        const mode_t um = umask(0);
        umask(um);
        mode = 0666 & ~um;
    }
    const int fd = create_tmp(it->dir, it->tmp, sizeof it->tmp, 0600);
    if (fd < 0) {
        fail_msg(err, errlen, "cannot write", it->target);
        return -1;
    }
    it->have_tmp = 1;
    int ok = fchmod(fd, mode) == 0;
    if (ok && it->existed && geteuid() == 0 && (st.st_uid != 0 || st.st_gid != 0))
        ok = fchown(fd, st.st_uid, st.st_gid) == 0;
    ok = ok && write_all(fd, data, size) == 0 && fsync(fd) == 0;
    int saved = errno;
    if (close(fd) != 0 && ok) {
        ok = 0;
        saved = errno;
    }
    errno = saved;
    if (!ok)
        fail_msg(err, errlen, "cannot write", it->target);
    return ok ? 0 : -1;
}

/* Swap the staged file in. */
static int swap_in(item *it)
{
    if (it->existed) {
        if (renameat2(AT_FDCWD, it->tmp, AT_FDCWD, it->target, RENAME_EXCHANGE) == 0) {
            it->swapped = 1;
            return 0;
        }
        if (errno != EINVAL && errno != ENOSYS)
            return -1;
        /* no exchange here: keep the old file through a second name */
        const int fd = create_tmp(it->dir, it->keep, sizeof it->keep, 0600);
        if (fd < 0)
            return -1;
        close(fd);
        if (unlink(it->keep) != 0 || link(it->target, it->keep) != 0)
            return -1;
        if (rename(it->tmp, it->target) != 0) {
            unlink(it->keep);
            return -1;
        }
        it->have_tmp = 0;
        it->swapped = 3;
        return 0;
    }
    if (rename(it->tmp, it->target) != 0)
        return -1;
    it->have_tmp = 0;
    it->swapped = 2;
    return 0;
}

/* Put the old file back (best effort: a roll back that fails is reported
 * by the caller's error already). */
static void swap_back(item *it)
{
    if (it->swapped == 1)
        renameat2(AT_FDCWD, it->tmp, AT_FDCWD, it->target, RENAME_EXCHANGE);
    else if (it->swapped == 2)
        unlink(it->target);
    else if (it->swapped == 3)
        rename(it->keep, it->target);
    it->swapped = 0;
}

/* The first of the items in its directory (each directory is cleaned and
 * synced once, however many of the files it holds). */
static int first_in_dir(const item *items, int i)
{
    for (int k = 0; k < i; k++)
        if (!strcmp(items[k].dir, items[i].dir))
            return 0;
    return 1;
}

int atomic_write(int n, const char *const *paths, const void *const *data, const size_t *sizes, char *err,
                 size_t errlen)
{
    static item items[ATOMIC_MAX_FILES];
    if (n < 1 || n > ATOMIC_MAX_FILES) {
        errno = EINVAL;
        return -1;
    }
    int i, rc = -1, saved = 0;
    for (i = 0; i < n; i++)
        memset(&items[i], 0, sizeof items[i]);
    for (i = 0; i < n; i++)
        if (resolve(paths[i], &items[i]) != 0) {
            saved = errno;
            fail_msg(err, errlen, "cannot write", paths[i]);
            goto out;
        }
    for (i = 0; i < n; i++)
        if (first_in_dir(items, i))
            clean_stale(items[i].dir);
    for (i = 0; i < n; i++)
        if (stage(&items[i], data[i], sizes[i], err, errlen) != 0) {
            saved = errno;
            goto out;
        }
    for (i = 0; i < n; i++)
        if (swap_in(&items[i]) != 0) {
            saved = errno;
            fail_msg(err, errlen, "cannot replace", items[i].target);
            goto back;
        }
    /* the renames are durable only once each directory is synced */
    for (i = 0; i < n; i++)
        if (first_in_dir(items, i) && sync_dir(items[i].dir) != 0) {
            saved = errno;
            fail_msg(err, errlen, "cannot sync the directory of", items[i].target);
            goto back;
        }
    rc = 0;
    goto out;
back:
    for (int k = n - 1; k >= 0; k--)
        swap_back(&items[k]);
    for (int k = 0; k < n; k++)
        if (first_in_dir(items, k))
            sync_dir(items[k].dir);
out:
    for (i = 0; i < n; i++) {
        /* staged bytes on failure; the old bytes after an exchange */
        if (items[i].have_tmp)
            unlink(items[i].tmp);
        if (items[i].swapped == 3 || (rc != 0 && items[i].keep[0]))
            unlink(items[i].keep);
    }
    if (rc != 0)
        errno = saved;
    return rc;
}

int atomic_write_text(const char *path, const char *text, char *err, size_t errlen)
{
    const char *const p[1] = {path};
    const void *const d[1] = {text};
    const size_t s[1] = {strlen(text)};
    return atomic_write(1, p, d, s, err, errlen);
}
