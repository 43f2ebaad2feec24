/* SPDX-License-Identifier: MIT */
/*
 * V4L2 capture through libv4l2 behind ptcal_camera_ops: grey frames (the
 * camera's GREY format when it lists one, otherwise libv4lconvert's YUV420
 * and its Y plane), mmap streaming, poll with a timeout, DQBUF/QBUF, exposure
 * / gain / white-balance lock and restore, dropped-frame counting.
 */
#define _DEFAULT_SOURCE
#include "v4l2cam.h"

#include "errmap.h"

#include <errno.h>
#include <fcntl.h>
#include <libv4l2.h>
#include <linux/videodev2.h>
#include <poll.h>
#include <string.h>
#include <sys/mman.h>

static int xioctl(int fd, unsigned long req, void *arg)
{
    int r;
    do
        r = v4l2_ioctl(fd, req, arg);
    while (r < 0 && errno == EINTR);
    return r;
}

/* EAGAIN from a non-blocking dequeue is "no frame yet": a timeout */
static ptcal_status errno_status(int e) { return e == EAGAIN ? PTCAL_ERR_TIMEOUT : ptcal_status_from_errno(e); }

/* An mmap capture buffer descriptor for index i. */
static struct v4l2_buffer mmap_buffer(unsigned i)
{
    struct v4l2_buffer b;
    memset(&b, 0, sizeof b);
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = i;
    return b;
}

static void unmap_all(ptcal_v4l2 *c)
{
    for (int i = 0; i < c->nbuf; i++)
        if (c->buf[i].start && c->buf[i].start != MAP_FAILED)
            v4l2_munmap(c->buf[i].start, c->buf[i].length);
    c->nbuf = 0;
}

/* open: the device, its capabilities and the grey format (controls can be
 * set from here on, before streaming starts) */
ptcal_status ptcal_v4l2_open(const ptcal_v4l2_config *cfg, ptcal_v4l2 *c)
{
    if (!cfg || !c || !cfg->path || cfg->width < 16 || cfg->height < 16)
        return PTCAL_ERR_ARG;
    memset(c, 0, sizeof *c);
    c->path = cfg->path;
    c->want_width = cfg->width;
    c->want_height = cfg->height;
    c->fd = v4l2_open(c->path, O_RDWR | O_NONBLOCK);
    if (c->fd < 0)
        return errno_status(errno);
    struct v4l2_capability cap;
    memset(&cap, 0, sizeof cap);
    if (xioctl(c->fd, VIDIOC_QUERYCAP, &cap) != 0)
        goto fail_errno;
    unsigned caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
    if (!(caps & V4L2_CAP_VIDEO_CAPTURE) || !(caps & V4L2_CAP_STREAMING)) {
        v4l2_close(c->fd);
        c->fd = -1;
        return PTCAL_ERR_DEVICE;
    }
    /* GREY when the camera offers it, else YUV420 (libv4lconvert) */
    unsigned fmt = V4L2_PIX_FMT_YUV420;
    for (unsigned i = 0;; i++) {
        struct v4l2_fmtdesc d;
        memset(&d, 0, sizeof d);
        d.index = i;
        d.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        if (xioctl(c->fd, VIDIOC_ENUM_FMT, &d) != 0)
            break;
        if (d.pixelformat == V4L2_PIX_FMT_GREY)
            fmt = V4L2_PIX_FMT_GREY;
    }
    struct v4l2_format f;
    memset(&f, 0, sizeof f);
    f.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    f.fmt.pix.width = (unsigned)c->want_width;
    f.fmt.pix.height = (unsigned)c->want_height;
    f.fmt.pix.pixelformat = fmt;
    f.fmt.pix.field = V4L2_FIELD_NONE;
    if (xioctl(c->fd, VIDIOC_S_FMT, &f) != 0)
        goto fail_errno;
    if (f.fmt.pix.pixelformat != fmt || f.fmt.pix.width < 16 || f.fmt.pix.height < 16) {
        v4l2_close(c->fd);
        c->fd = -1;
        return PTCAL_ERR_DEVICE;
    }
    /* what the driver actually set */
    c->width = (int)f.fmt.pix.width;
    c->height = (int)f.fmt.pix.height;
    c->stride = f.fmt.pix.bytesperline ? (int)f.fmt.pix.bytesperline : c->width;
    return PTCAL_OK;
fail_errno : {
    int e = errno;
    v4l2_close(c->fd);
    c->fd = -1;
    return errno_status(e);
}
}

/* start: mmap buffers, queue them, stream */
static ptcal_status v_start(void *ctx, int *w, int *h)
{
    ptcal_v4l2 *c = ctx;
    if (c->fd < 0)
        return PTCAL_ERR_DEVICE;
    struct v4l2_requestbuffers rb;
    memset(&rb, 0, sizeof rb);
    rb.count = PTCAL_V4L2_BUFFERS;
    rb.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    rb.memory = V4L2_MEMORY_MMAP;
    if (xioctl(c->fd, VIDIOC_REQBUFS, &rb) != 0)
        goto fail_unmap;
    if (rb.count < 2 || rb.count > PTCAL_V4L2_BUFFERS)
        return PTCAL_ERR_DEVICE;
    c->nbuf = 0;
    for (unsigned i = 0; i < rb.count; i++) {
        struct v4l2_buffer b = mmap_buffer(i);
        if (xioctl(c->fd, VIDIOC_QUERYBUF, &b) != 0)
            goto fail_unmap;
        c->buf[i].length = b.length;
        c->buf[i].start = v4l2_mmap(NULL, b.length, PROT_READ | PROT_WRITE, MAP_SHARED, c->fd, b.m.offset);
        c->nbuf = (int)i + 1;
        if (c->buf[i].start == MAP_FAILED)
            goto fail_unmap;
        if (xioctl(c->fd, VIDIOC_QBUF, &b) != 0)
            goto fail_unmap;
    }
    enum v4l2_buf_type t = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (xioctl(c->fd, VIDIOC_STREAMON, &t) != 0)
        goto fail_unmap;
    c->held = -1;
    c->last_seq = -1;
    c->dropped = 0;
    *w = c->width;
    *h = c->height;
    return PTCAL_OK;
fail_unmap : {
    int e = errno;
    unmap_all(c);
    return errno_status(e);
}
}

/* Set a control after checking it exists and is active; remember the old
 * value for the restore.  Missing controls are skipped. */
static int set_ctrl(ptcal_v4l2 *c, unsigned id, int value)
{
    struct v4l2_queryctrl q;
    memset(&q, 0, sizeof q);
    q.id = id;
    if (xioctl(c->fd, VIDIOC_QUERYCTRL, &q) != 0 || (q.flags & (V4L2_CTRL_FLAG_DISABLED | V4L2_CTRL_FLAG_INACTIVE)))
        return PTCAL_OK;
    struct v4l2_control ctl = {id, 0};
    if (xioctl(c->fd, VIDIOC_G_CTRL, &ctl) != 0)
        return errno_status(errno);
    if (c->nsaved < PTCAL_V4L2_SAVED) {
        c->saved[c->nsaved].id = id;
        c->saved[c->nsaved].value = ctl.value;
        c->nsaved++;
    }
    ctl.value = value;
    if (xioctl(c->fd, VIDIOC_S_CTRL, &ctl) != 0)
        return errno_status(errno);
    /* read back */
    struct v4l2_control rb = {id, 0};
    if (xioctl(c->fd, VIDIOC_G_CTRL, &rb) != 0 || rb.value != value)
        return PTCAL_ERR_DEVICE;
    return PTCAL_OK;
}

static ptcal_status v_lock(void *ctx)
{
    ptcal_v4l2 *c = ctx;
    ptcal_status st = set_ctrl(c, V4L2_CID_EXPOSURE_AUTO, V4L2_EXPOSURE_MANUAL);
    if (st == PTCAL_OK)
        st = set_ctrl(c, V4L2_CID_EXPOSURE_AUTO_PRIORITY, 0);
    if (st == PTCAL_OK)
        st = set_ctrl(c, V4L2_CID_AUTOGAIN, 0);
    if (st == PTCAL_OK)
        st = set_ctrl(c, V4L2_CID_AUTO_WHITE_BALANCE, 0);
    return st;
}

/* After repeated EIO the driver has stopped: stream off, queue every
 * buffer again, stream on. */
static int restart(ptcal_v4l2 *c)
{
    enum v4l2_buf_type t = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    xioctl(c->fd, VIDIOC_STREAMOFF, &t); /* returns every buffer to the application */
    for (int i = 0; i < c->nbuf; i++) {
        struct v4l2_buffer b = mmap_buffer((unsigned)i);
        if (xioctl(c->fd, VIDIOC_QBUF, &b) != 0)
            return errno_status(errno);
    }
    c->held = -1;
    c->restarts++;
    return xioctl(c->fd, VIDIOC_STREAMON, &t) == 0 ? PTCAL_OK : errno_status(errno);
}

static ptcal_status v_grab(void *ctx, ptcal_image *frame, int timeout_ms)
{
    ptcal_v4l2 *c = ctx;
    if (c->fd < 0)
        return PTCAL_ERR_NO_DEVICE;
    if (c->held >= 0) {
        struct v4l2_buffer b = mmap_buffer((unsigned)c->held);
        if (xioctl(c->fd, VIDIOC_QBUF, &b) != 0)
            return errno_status(errno);
        c->held = -1;
    }
    int eio = 0, restarted = 0;
    for (;;) {
        struct pollfd p = {c->fd, POLLIN, 0};
        int r = poll(&p, 1, timeout_ms);
        if (r < 0 && errno == EINTR)
            continue;
        if (r < 0)
            return errno_status(errno);
        if (r == 0)
            return PTCAL_ERR_TIMEOUT;
        struct v4l2_buffer b = mmap_buffer(0);
        if (v4l2_ioctl(c->fd, VIDIOC_DQBUF, &b) != 0) {
            int e = errno;
            if (e == EAGAIN || e == EINTR)
                continue; /* no frame yet */
            if (e == EIO && ++eio < 3)
                continue; /* a transient driver error */
            if (e == EIO && !restarted) {
                /* the driver stopped: restart streaming once */
                ptcal_status st = restart(c);
                if (st != PTCAL_OK)
                    return st;
                restarted = 1;
                eio = 0;
                continue;
            }
            return errno_status(e);
        }
        if (b.index >= (unsigned)c->nbuf)
            return PTCAL_ERR_DEVICE;
        if (b.flags & V4L2_BUF_FLAG_ERROR) {
            /* a corrupted frame (delivered, not dropped): give it back and
             * wait for the next */
            c->last_seq = (long)b.sequence;
            if (xioctl(c->fd, VIDIOC_QBUF, &b) != 0)
                return errno_status(errno);
            c->flagged++;
            continue;
        }
        if (c->last_seq >= 0 && (long)b.sequence > c->last_seq + 1)
            c->dropped += (long)b.sequence - c->last_seq - 1;
        c->last_seq = (long)b.sequence;
        if (b.bytesused && b.bytesused < (unsigned)(c->stride * (c->height - 1) + c->width))
            return PTCAL_ERR_DEVICE;
        c->held = (int)b.index;
        frame->width = c->width;
        frame->height = c->height;
        frame->stride = c->stride;
        frame->data = (const unsigned char *)c->buf[b.index].start;
        return PTCAL_OK;
    }
}

static ptcal_status v_stop(void *ctx)
{
    ptcal_v4l2 *c = ctx;
    if (c->fd < 0)
        return PTCAL_OK;
    enum v4l2_buf_type t = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    xioctl(c->fd, VIDIOC_STREAMOFF, &t);
    /* restore the controls in reverse order */
    for (int i = c->nsaved - 1; i >= 0; i--) {
        struct v4l2_control ctl = {c->saved[i].id, c->saved[i].value};
        xioctl(c->fd, VIDIOC_S_CTRL, &ctl);
    }
    c->nsaved = 0;
    unmap_all(c);
    return PTCAL_OK;
}

ptcal_status ptcal_v4l2_close(ptcal_v4l2 *c)
{
    if (!c)
        return PTCAL_ERR_ARG;
    if (c->fd >= 0) {
        /* controls changed before streaming are restored here too */
        for (int i = c->nsaved - 1; i >= 0; i--) {
            struct v4l2_control ctl = {c->saved[i].id, c->saved[i].value};
            xioctl(c->fd, VIDIOC_S_CTRL, &ctl);
        }
        c->nsaved = 0;
        v4l2_close(c->fd);
        c->fd = -1;
    }
    return PTCAL_OK;
}

/* the format set at open: known before streaming */
static ptcal_status v_size(void *ctx, int *w, int *h)
{
    const ptcal_v4l2 *c = ctx;
    if (c->fd < 0 || c->width < 16 || c->height < 16)
        return PTCAL_ERR_DEVICE;
    *w = c->width;
    *h = c->height;
    return PTCAL_OK;
}

const ptcal_camera_ops ptcal_v4l2_camera_ops = {
    .lock_exposure = v_lock, .start = v_start, .grab = v_grab, .stop = v_stop, .size = v_size};
