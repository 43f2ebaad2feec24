/* SPDX-License-Identifier: MIT */
/* libFuzzer: the harness camera's stream reader (ports/harness_cam.c), fed
 * the input as what a rig emulator sends over its socket (a socketpair
 * whose other end then shuts down).  Invariants: a grabbed frame has the
 * size its header gave, within 16..8192 a side, and every byte readable;
 * a bad or short stream is a device status, never a frame. */
#define _DEFAULT_SOURCE
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <unistd.h>

#include "harness_cam.h"

int LLVMFuzzerTestOneInput(const unsigned char *d, size_t n)
{
    if (n > 60000) /* what one socketpair buffer takes without a reader */
        return 0;
    int sv[2];
    if (socketpair(AF_UNIX, SOCK_STREAM, 0, sv) != 0)
        return 0;
    size_t off = 0;
    while (off < n) {
        const ssize_t w = write(sv[1], d + off, n - off);
        if (w <= 0)
            break;
        off += (size_t)w;
    }
    shutdown(sv[1], SHUT_WR); /* the emulator says no more: EOF after the data */
    harness_cam c;
    if (harness_cam_open("/nonexistent", &c) != PTCAL_OK)
        __builtin_trap();
    c.fd = sv[0]; /* connected already (start would connect by path) */
    for (int k = 0; k < 8; k++) {
        ptcal_image f;
        const ptcal_status st = harness_cam_ops.grab(&c, &f, 50);
        if (st != PTCAL_OK) {
            if (st != PTCAL_ERR_DEVICE && st != PTCAL_ERR_NO_DEVICE && st != PTCAL_ERR_TIMEOUT)
                __builtin_trap();
            break;
        }
        if (f.width < 16 || f.height < 16 || f.width > 8192 || f.height > 8192 || f.stride != f.width || !f.data)
            __builtin_trap();
        unsigned sum = 0;
        for (size_t i = 0; i < (size_t)f.width * (size_t)f.height; i++)
            sum += f.data[i];
        (void)sum;
    }
    harness_cam_ops.stop(&c); /* closes sv[0], frees */
    close(sv[1]);
    return 0;
}
