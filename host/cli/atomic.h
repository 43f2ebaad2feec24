/* SPDX-License-Identifier: MIT */
/*
 * Atomic, all-or-nothing file writes (host code), for the calibration
 * files and anything else a command writes as its result.
 *
 *   atomic_write(n, paths, data, sizes)
 *
 * writes n files so that either every one holds its new bytes or every
 * one is as it was (byte-identical, or still absent):
 *  - each new file is staged in a temporary file of its own directory,
 *    created O_EXCL | O_NOFOLLOW (no pre-planted name or link is used),
 *    written, fsync'd;
 *  - then swapped in: renameat2(RENAME_EXCHANGE) over an existing file (the
 *    temporary name then holds the old bytes until the end, for the roll
 *    back), rename() where there was none; the directories are fsync'd;
 *  - any failure up to and including that fsync swaps every file back and
 *    removes every temporary file;
 *  - the mode is an existing file's (and, as root, its owner), else what
 *    the umask gives a new file (0644 under 022);
 *  - no link another user could have planted is followed: the path is
 *    walked one component at a time (openat O_PATH | O_NOFOLLOW from "/" or
 *    the working directory), and a symbolic link anywhere on it, the file
 *    itself or a directory above it, is followed only when it belongs to
 *    the caller (the effective uid) or to root; any other is refused
 *    (EACCES, the message naming the link, its owner and, where it is so,
 *    its world-writable sticky directory) and nothing is written.  This is
 *    the rule fs.protected_symlinks applies in sticky directories, applied
 *    everywhere and whatever that setting is (a write as root through
 *    another user's link in their own directory is as dangerous);
 *  - a path that is such a followed link writes its target (the link was
 *    asked for, and stays a link); a dangling one is an error;
 *  - everything after the walk is relative to the descriptor of the
 *    target's directory (openat, renameat2, linkat, unlinkat, fsync), so a
 *    name swapped in the meantime redirects nothing: a rename replaces a
 *    directory entry and never writes through one;
 *  - two of the n paths naming one file (the same device and inode, or the
 *    same name in the same directory when it does not exist yet) is an
 *    error (EINVAL) before anything is written;
 *  - a target that exists and is not a regular file is an error (EISDIR
 *    for a directory, "not a regular file" otherwise);
 *  - temporary names are short (".ptcal-tmp-PID-XXXXXXXX", whatever the
 *    target's length) and the temporary files of a process that died
 *    before cleaning up (killed mid-write) are removed by the next write
 *    into the same directory.
 * Where the file system cannot exchange (EINVAL, ENOSYS), the old file is
 * kept through a hard link instead; the guarantee is the same.
 *
 * Returns 0, or -1 with errno set and a message naming the failing path in
 * err (errlen bytes).
 */
#ifndef PTCAL_HOST_ATOMIC_H
#define PTCAL_HOST_ATOMIC_H

#include <stddef.h>

#define ATOMIC_MAX_FILES 4

int atomic_write(int n, const char *const *paths, const void *const *data, const size_t *sizes, char *err,
                 size_t errlen);

/* One text file. */
int atomic_write_text(const char *path, const char *text, char *err, size_t errlen);

/* Before a long run, what atomic_write would refuse at its end: a link not
 * to be followed on any of the n paths, or two of them (NULLs skipped)
 * naming one file.  labels name them in the message (e.g. "--out").  Other
 * problems (a missing directory, a dangling link) are left to the write,
 * which reports them.  0, or -1 with errno set and the message in err. */
int atomic_check(int n, const char *const *paths, const char *const *labels, char *err, size_t errlen);

#endif
