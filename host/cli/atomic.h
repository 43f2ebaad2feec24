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
 *  - a path that is a symlink writes its target (the link was asked for,
 *    and stays a link); a dangling one is an error;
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

#endif
