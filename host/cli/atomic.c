/* SPDX-License-Identifier: MIT */
/* All-or-nothing file writes: see atomic.h. */
#define _GNU_SOURCE /* renameat2, O_PATH */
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
#define MAX_LINKS 40 /* as the kernel's ELOOP limit */
#define NAME_CAP 256 /* NAME_MAX + 1 */

typedef struct {
    int dfd;             /* the target's directory, reached without another's link */
    int readable;        /* dfd opened O_RDONLY (it can be listed and synced) */
    struct stat dst;     /* that directory */
    char name[NAME_CAP]; /* the target's name in it (a link followed) */
    char tmp[NAME_CAP];  /* staged new bytes; after an exchange, the old ones */
    int have_tmp;
    int existed;
    struct stat fst;     /* the existing target */
    int swapped;         /* 1 exchanged, 2 renamed (no old file), 3 through a link */
    char keep[NAME_CAP]; /* swapped == 3: the hard link holding the old file */
} item;

static void fail_msg(char *err, size_t errlen, const char *what, const char *path)
{
    if (err && errlen)
        snprintf(err, errlen, "%s %s: %s", what, path, strerror(errno));
}

/* A link may be followed when it cannot have been planted by someone else:
 * it is the caller's own, or root's (only root makes a link root's). */
static int trusted(const struct stat *ls) { return ls->st_uid == geteuid() || ls->st_uid == 0; }

/* a + "/" + b into out (a textual path, for messages only) */
static void join(char *out, size_t cap, const char *a, const char *b)
{
    const size_t al = strlen(a), bl = strlen(b), sl = al && a[al - 1] != '/';
    if (al + sl + bl >= cap) { /* the walk's own buffers are as long: never here */
        out[0] = 0;
        return;
    }
    memmove(out, a, al);
    memcpy(out + al, "/", sl);
    memcpy(out + al + sl, b, bl + 1);
}

/* The link opened as fd (O_PATH | O_NOFOLLOW) at `shown`, in the directory
 * cur: refused (EACCES, a message) unless trusted, else its text spliced
 * in front of rest. */
static int follow(int fd, const struct stat *ls, int cur, const char *shown, const char *path, char *rest,
                  size_t restcap, int *links, char *err, size_t errlen)
{
    if (!trusted(ls)) {
        struct stat ds;
        const int sticky = fstat(cur, &ds) == 0 && (ds.st_mode & S_ISVTX) && (ds.st_mode & S_IWOTH);
        if (err && errlen)
            snprintf(err, errlen,
                     "cannot write %s: %s is a symbolic link of another user (uid %ld; you are uid %ld)%s; "
                     "refusing to follow it",
                     path, shown, (long)ls->st_uid, (long)geteuid(),
                     sticky ? " in a world-writable sticky directory" : "");
        errno = EACCES;
        return -2;
    }
    if (++*links > MAX_LINKS) {
        errno = ELOOP;
        return -1;
    }
    char text[PATH_MAX];
    /* readlinkat on the link's own descriptor: the link checked is the link read */
    const ssize_t tl = readlinkat(fd, "", text, sizeof text);
    if (tl < 0)
        return -1;
    if (tl == 0 || (size_t)tl >= sizeof text) {
        errno = tl == 0 ? ENOENT : ENAMETOOLONG;
        return -1;
    }
    const size_t rl = strlen(rest);
    if ((size_t)tl + 1 + rl >= restcap) {
        errno = ENAMETOOLONG;
        return -1;
    }
    memmove(rest + tl + (rl ? 1 : 0), rest, rl + 1);
    memcpy(rest, text, (size_t)tl);
    if (rl)
        rest[tl] = '/';
    return 0;
}

/* Walk path to the directory that holds the file to write and that file's
 * name in it, one component at a time, never through a link that is not
 * trusted (see atomic.h).  0; -2 (EACCES) a link refused, the message in
 * err; -1 otherwise, errno set (no message).  Not openat2(RESOLVE_NO_SYMLINKS):
 * it refuses every link, the user's own ~/calib.yaml and root's /var/run
 * alike, and an owner rule needs each link seen; O_PATH | O_NOFOLLOW (Linux
 * 2.6.39) does that on any kernel, with no seccomp or ENOSYS fallback. */
static int resolve(const char *path, item *it, char *err, size_t errlen)
{
    char rest[PATH_MAX], walked[PATH_MAX], shown[PATH_MAX], comp[NAME_CAP];
    int links = 0, last_link = 0, rc = -1;
    it->dfd = -1;
    if (!*path) {
        errno = ENOENT;
        return -1;
    }
    if (strlen(path) >= sizeof rest) {
        errno = ENAMETOOLONG;
        return -1;
    }
    strcpy(rest, path);
    int cur = open(path[0] == '/' ? "/" : ".", O_PATH | O_DIRECTORY | O_CLOEXEC);
    strcpy(walked, path[0] == '/' ? "/" : "");
    if (cur < 0)
        return -1;
    for (;;) {
        if (rest[0] == '/') { /* an absolute link's text: from the root again */
            const int root = open("/", O_PATH | O_DIRECTORY | O_CLOEXEC);
            if (root < 0)
                goto out;
            close(cur);
            cur = root;
            strcpy(walked, "/");
        }
        const char *p = rest;
        while (*p == '/')
            p++;
        const char *e = strchr(p, '/');
        const size_t cl = e ? (size_t)(e - p) : strlen(p);
        const char *after = p + cl;
        const char *q = after;
        while (*q == '/')
            q++;
        const int last = *q == 0;
        if (cl == 0 || (last && *after) || (last && (!strcmp(p, ".") || !strcmp(p, "..")))) {
            errno = EISDIR; /* "DIR/", "/", "..": a directory, not a file name */
            goto out;
        }
        if (cl >= NAME_CAP) {
            errno = ENAMETOOLONG;
            goto out;
        }
        memcpy(comp, p, cl);
        comp[cl] = 0;
        memmove(rest, q, strlen(q) + 1);
        join(shown, sizeof shown, walked, comp);
        if (!last && !strcmp(comp, "."))
            continue;
        const int fd = openat(cur, comp, O_PATH | O_NOFOLLOW | O_CLOEXEC);
        if (fd < 0) {
            if (last && errno == ENOENT && !last_link)
                break; /* a new file */
            goto out;  /* a missing directory, or a dangling link: ENOENT */
        }
        struct stat st;
        if (fstat(fd, &st) != 0) {
            close(fd);
            goto out;
        }
        if (S_ISLNK(st.st_mode)) {
            const int f = follow(fd, &st, cur, shown, path, rest, sizeof rest, &links, err, errlen);
            close(fd);
            if (f != 0) {
                rc = f;
                goto out;
            }
            if (last)
                last_link = 1; /* the file's own link: what it names must exist */
            continue;
        }
        if (last) {
            close(fd);
            break;
        }
        if (!S_ISDIR(st.st_mode)) {
            close(fd);
            errno = ENOTDIR;
            goto out;
        }
        close(cur);
        cur = fd;
        strcpy(walked, shown);
    }
    /* found: the name in cur; the directory readable where it can be (to
     * list the dead temporaries and to sync), else as it is */
    strcpy(it->name, comp);
    const int rfd = openat(cur, ".", O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (rfd >= 0) {
        close(cur);
        cur = rfd;
        it->readable = 1;
    } else if (errno != EACCES) {
        goto out;
    }
    if (fstat(cur, &it->dst) != 0)
        goto out;
    it->dfd = cur;
    return 0;
out:;
    const int saved = errno;
    close(cur);
    errno = saved;
    return rc;
}

/* Remove the temporary files of processes that no longer exist. */
static void clean_stale(const item *it)
{
    if (!it->readable)
        return;
    const int fd = dup(it->dfd); /* closedir closes its own */
    DIR *d = fd >= 0 ? fdopendir(fd) : NULL;
    if (!d) {
        if (fd >= 0)
            close(fd);
        return;
    }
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
        unlinkat(it->dfd, e->d_name, 0);
    }
    closedir(d);
}

/* A new empty file of a fresh name in the directory, created exclusively,
 * never through a link; its name in out. */
static int create_tmp(int dfd, char *out, size_t cap, mode_t mode)
{
    static unsigned counter;
    for (int attempt = 0; attempt < 100; attempt++) {
        struct timespec ts;
        clock_gettime(CLOCK_REALTIME, &ts);
        const unsigned r = (unsigned)ts.tv_nsec * 2654435761u ^ (++counter * 40503u) ^ (unsigned)getpid();
        snprintf(out, cap, TMP_PREFIX "%ld-%08x", (long)getpid(), r); /* < 40 bytes */
        const int fd = openat(dfd, out, O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, mode);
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

/* writable, not readable: nothing to sync by */
static int sync_dir(const item *it) { return it->readable ? fsync(it->dfd) : 0; }

/* Stage the new bytes of one file. */
static int stage(item *it, const char *path, const void *data, size_t size, char *err, size_t errlen)
{
    const struct stat *st = &it->fst;
    if (it->existed && !S_ISREG(st->st_mode)) {
        if (S_ISDIR(st->st_mode)) {
            errno = EISDIR;
            fail_msg(err, errlen, "cannot replace", path);
        } else {
            errno = EINVAL;
            if (err && errlen)
                snprintf(err, errlen, "cannot replace %s: not a regular file", path);
        }
        return -1;
    }
    mode_t mode;
    if (it->existed) {
        mode = st->st_mode & 07777;
    } else {
        const mode_t um = umask(0);
        umask(um);
        mode = 0666 & ~um;
    }
    const int fd = create_tmp(it->dfd, it->tmp, sizeof it->tmp, 0600);
    if (fd < 0) {
        fail_msg(err, errlen, "cannot write", path);
        return -1;
    }
    it->have_tmp = 1;
    int ok = fchmod(fd, mode) == 0;
    if (ok && it->existed && geteuid() == 0 && (st->st_uid != 0 || st->st_gid != 0))
        ok = fchown(fd, st->st_uid, st->st_gid) == 0;
    ok = ok && write_all(fd, data, size) == 0 && fsync(fd) == 0;
    int saved = errno;
    if (close(fd) != 0 && ok) {
        ok = 0;
        saved = errno;
    }
    errno = saved;
    if (!ok)
        fail_msg(err, errlen, "cannot write", path);
    return ok ? 0 : -1;
}

/* Swap the staged file in. */
static int swap_in(item *it)
{
    const int d = it->dfd;
    if (it->existed) {
        if (renameat2(d, it->tmp, d, it->name, RENAME_EXCHANGE) == 0) {
            it->swapped = 1;
            return 0;
        }
        if (errno != EINVAL && errno != ENOSYS)
            return -1;
        /* no exchange here: keep the old file through a second name */
        const int fd = create_tmp(d, it->keep, sizeof it->keep, 0600);
        if (fd < 0)
            return -1;
        close(fd);
        if (unlinkat(d, it->keep, 0) != 0 || linkat(d, it->name, d, it->keep, 0) != 0)
            return -1;
        if (renameat(d, it->tmp, d, it->name) != 0) {
            unlinkat(d, it->keep, 0);
            return -1;
        }
        it->have_tmp = 0;
        it->swapped = 3;
        return 0;
    }
    if (renameat(d, it->tmp, d, it->name) != 0)
        return -1;
    it->have_tmp = 0;
    it->swapped = 2;
    return 0;
}

/* Put the old file back (best effort: a roll back that fails is reported
 * by the caller's error already). */
static void swap_back(item *it)
{
    const int d = it->dfd;
    if (it->swapped == 1)
        renameat2(d, it->tmp, d, it->name, RENAME_EXCHANGE);
    else if (it->swapped == 2)
        unlinkat(d, it->name, 0);
    else if (it->swapped == 3)
        renameat(d, it->keep, d, it->name);
    it->swapped = 0;
}

static int same_dir(const item *a, const item *b)
{
    return a->dst.st_dev == b->dst.st_dev && a->dst.st_ino == b->dst.st_ino;
}

/* The first of the items in its directory (each directory is cleaned and
 * synced once, however many of the files it holds). */
static int first_in_dir(const item *items, int i)
{
    for (int k = 0; k < i; k++)
        if (same_dir(&items[k], &items[i]))
            return 0;
    return 1;
}

/* The existing file of a resolved item, if any (never through a link). */
static void look(item *it) { it->existed = fstatat(it->dfd, it->name, &it->fst, AT_SYMLINK_NOFOLLOW) == 0; }

/* Two resolved items naming one file: the same inode, or (for files yet to
 * be made) the same name in the same directory. */
static int same_file(const item *a, const item *b)
{
    if (a->existed && b->existed)
        return a->fst.st_dev == b->fst.st_dev && a->fst.st_ino == b->fst.st_ino;
    return same_dir(a, b) && !strcmp(a->name, b->name);
}

static void release(item *items, int n)
{
    for (int i = 0; i < n; i++)
        if (items[i].dfd >= 0) {
            close(items[i].dfd);
            items[i].dfd = -1;
        }
}

static void clear(item *items, int n)
{
    for (int i = 0; i < n; i++) {
        memset(&items[i], 0, sizeof items[i]);
        items[i].dfd = -1;
    }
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
    clear(items, n);
    for (i = 0; i < n; i++) {
        const int r = resolve(paths[i], &items[i], err, errlen);
        if (r != 0) {
            saved = errno;
            if (r == -1)
                fail_msg(err, errlen, "cannot write", paths[i]);
            goto out;
        }
        look(&items[i]);
        for (int k = 0; k < i; k++)
            if (same_file(&items[k], &items[i])) {
                saved = EINVAL;
                if (err && errlen)
                    snprintf(err, errlen, "cannot write %s and %s: they are the same file", paths[k], paths[i]);
                goto out;
            }
    }
    for (i = 0; i < n; i++)
        if (first_in_dir(items, i))
            clean_stale(&items[i]);
    for (i = 0; i < n; i++)
        if (stage(&items[i], paths[i], data[i], sizes[i], err, errlen) != 0) {
            saved = errno;
            goto out;
        }
    for (i = 0; i < n; i++)
        if (swap_in(&items[i]) != 0) {
            saved = errno;
            fail_msg(err, errlen, "cannot replace", paths[i]);
            goto back;
        }
    /* the renames are durable only once each directory is synced */
    for (i = 0; i < n; i++)
        if (first_in_dir(items, i) && sync_dir(&items[i]) != 0) {
            saved = errno;
            fail_msg(err, errlen, "cannot sync the directory of", paths[i]);
            goto back;
        }
    rc = 0;
    goto out;
back:
    for (int k = n - 1; k >= 0; k--)
        swap_back(&items[k]);
    for (int k = 0; k < n; k++)
        if (first_in_dir(items, k))
            sync_dir(&items[k]);
out:
    for (i = 0; i < n; i++) {
        if (items[i].dfd < 0)
            continue;
        /* staged bytes on failure; the old bytes after an exchange */
        if (items[i].have_tmp)
            unlinkat(items[i].dfd, items[i].tmp, 0);
        if (items[i].swapped == 3 || (rc != 0 && items[i].keep[0]))
            unlinkat(items[i].dfd, items[i].keep, 0);
    }
    release(items, n);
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

int atomic_check(int n, const char *const *paths, const char *const *labels, char *err, size_t errlen)
{
    item items[ATOMIC_MAX_FILES];
    int ok[ATOMIC_MAX_FILES] = {0}, rc = 0;
    if (n < 1 || n > ATOMIC_MAX_FILES) {
        errno = EINVAL;
        return -1;
    }
    clear(items, n);
    for (int i = 0; i < n && rc == 0; i++) {
        if (!paths[i])
            continue;
        const int r = resolve(paths[i], &items[i], err, errlen);
        if (r == -2) {
            rc = -1;
            break;
        }
        if (r != 0)
            continue; /* the write says what is wrong */
        ok[i] = 1;
        look(&items[i]);
        for (int k = 0; k < i; k++)
            if (ok[k] && same_file(&items[k], &items[i])) {
                if (err && errlen)
                    snprintf(err, errlen, "%s %s and %s %s name the same file", labels[k], paths[k], labels[i],
                             paths[i]);
                errno = EINVAL;
                rc = -1;
                break;
            }
    }
    const int saved = errno;
    release(items, n);
    errno = saved;
    return rc;
}
