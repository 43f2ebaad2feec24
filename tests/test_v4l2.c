/* SPDX-License-Identifier: MIT */
/* The V4L2 camera driver against a simulated capture device: libv4l2 is
 * replaced with -Wl,--wrap (v4l2_open returns one end of a pipe, so the real
 * poll() and its timeouts run; each byte written to the pipe is a frame). */
#define _DEFAULT_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <linux/videodev2.h>
#include <stdarg.h>
#include <string.h>
#include <sys/mman.h>
#include <unistd.h>

#include "testutil.h"
#include "v4l2cam.h"

#define NB 4
static struct {
    int rfd, wfd;
    int has_grey, refuse_fmt, no_streaming;
    unsigned w, h;
    unsigned char mem[NB][320 * 240 * 3 / 2];
    int queued[NB];
    unsigned seq;
    int skip_seq;  /* next frame jumps the sequence by this */
    int eio;       /* DQBUF fails with EIO this many times */
    int enodev_at; /* DQBUF number that fails with ENODEV */
    int flag_next; /* next frame carries V4L2_BUF_FLAG_ERROR */
    int dq;
    int ctrl[4]; /* exposure auto, priority, autogain, awb */
    int streaming, closed, unmapped;
} dev;

static int ctrl_index(unsigned id)
{
    switch (id) {
    case V4L2_CID_EXPOSURE_AUTO: return 0;
    case V4L2_CID_EXPOSURE_AUTO_PRIORITY: return 1;
    case V4L2_CID_AUTOGAIN: return 2;
    case V4L2_CID_AUTO_WHITE_BALANCE: return 3;
    default: return -1;
    }
}

int __wrap_v4l2_open(const char *file, int oflag, ...)
{
    (void)oflag;
    if (strcmp(file, "/dev/video-sim"))
        return errno = ENOENT, -1;
    int p[2];
    if (pipe(p) != 0)
        return -1;
    fcntl(p[0], F_SETFL, O_NONBLOCK);
    dev.rfd = p[0];
    dev.wfd = p[1];
    return p[0];
}

int __wrap_v4l2_close(int fd)
{
    (void)fd;
    dev.closed++;
    close(dev.rfd);
    close(dev.wfd);
    return 0;
}

void *__wrap_v4l2_mmap(void *start, size_t length, int prot, int flags, int fd, int64_t offset)
{
    (void)start, (void)length, (void)prot, (void)flags, (void)fd;
    return offset >= 0 && offset < NB ? dev.mem[offset] : MAP_FAILED;
}

int __wrap_v4l2_munmap(void *start, size_t length)
{
    (void)start, (void)length;
    dev.unmapped++;
    return 0;
}

int __wrap_v4l2_ioctl(int fd, unsigned long req, ...)
{
    (void)fd;
    va_list ap;
    va_start(ap, req);
    void *arg = va_arg(ap, void *);
    va_end(ap);
    switch (req) {
    case VIDIOC_QUERYCAP: {
        struct v4l2_capability *c = arg;
        memset(c, 0, sizeof *c);
        c->capabilities = V4L2_CAP_VIDEO_CAPTURE | (dev.no_streaming ? 0 : V4L2_CAP_STREAMING);
        return 0;
    }
    case VIDIOC_ENUM_FMT: {
        struct v4l2_fmtdesc *d = arg;
        unsigned fmts[2] = {V4L2_PIX_FMT_YUYV, V4L2_PIX_FMT_GREY};
        if (d->index >= (dev.has_grey ? 2u : 1u))
            return errno = EINVAL, -1;
        d->pixelformat = fmts[d->index];
        return 0;
    }
    case VIDIOC_S_FMT: {
        struct v4l2_format *f = arg;
        if (dev.refuse_fmt)
            f->fmt.pix.pixelformat = V4L2_PIX_FMT_RGB24;
        dev.w = f->fmt.pix.width > 320 ? 320 : f->fmt.pix.width; /* the driver adjusts */
        dev.h = f->fmt.pix.height > 240 ? 240 : f->fmt.pix.height;
        f->fmt.pix.width = dev.w;
        f->fmt.pix.height = dev.h;
        f->fmt.pix.bytesperline = dev.w;
        return 0;
    }
    case VIDIOC_REQBUFS: ((struct v4l2_requestbuffers *)arg)->count = NB; return 0;
    case VIDIOC_QUERYBUF: {
        struct v4l2_buffer *b = arg;
        b->length = sizeof dev.mem[0];
        b->m.offset = b->index;
        return 0;
    }
    case VIDIOC_QBUF: dev.queued[((struct v4l2_buffer *)arg)->index] = 1; return 0;
    case VIDIOC_DQBUF: {
        struct v4l2_buffer *b = arg;
        dev.dq++;
        if (dev.enodev_at && dev.dq >= dev.enodev_at)
            return errno = ENODEV, -1;
        if (dev.eio > 0) {
            dev.eio--;
            return errno = EIO, -1;
        }
        unsigned char byte;
        if (read(dev.rfd, &byte, 1) != 1)
            return errno = EAGAIN, -1;
        for (unsigned i = 0; i < NB; i++)
            if (dev.queued[i]) {
                dev.queued[i] = 0;
                b->index = i;
                dev.seq += 1 + (unsigned)dev.skip_seq;
                dev.skip_seq = 0;
                b->sequence = dev.seq;
                b->bytesused = dev.w * dev.h;
                b->flags = dev.flag_next ? V4L2_BUF_FLAG_ERROR : 0;
                dev.flag_next = 0;
                memset(dev.mem[i], byte, dev.w * dev.h);
                return 0;
            }
        return errno = EIO, -1; /* no buffer queued: a driver bug */
    }
    case VIDIOC_STREAMON: dev.streaming = 1; return 0;
    case VIDIOC_STREAMOFF: dev.streaming = 0; return 0;
    case VIDIOC_QUERYCTRL: {
        struct v4l2_queryctrl *q = arg;
        return ctrl_index(q->id) < 0 ? (errno = EINVAL, -1) : 0;
    }
    case VIDIOC_G_CTRL: {
        struct v4l2_control *c = arg;
        int i = ctrl_index(c->id);
        if (i < 0)
            return errno = EINVAL, -1;
        c->value = dev.ctrl[i];
        return 0;
    }
    case VIDIOC_S_CTRL: {
        struct v4l2_control *c = arg;
        int i = ctrl_index(c->id);
        if (i < 0)
            return errno = EINVAL, -1;
        dev.ctrl[i] = c->value;
        return 0;
    }
    default: return errno = ENOTTY, -1;
    }
}

static void reset(void)
{
    memset(&dev, 0, sizeof dev);
    dev.has_grey = 1;
    dev.ctrl[0] = V4L2_EXPOSURE_APERTURE_PRIORITY; /* auto exposure on */
    dev.ctrl[1] = 1;
    dev.ctrl[2] = 1;
    dev.ctrl[3] = 1;
}

static void frame_ready(unsigned char value) { assert_int_equal(write(dev.wfd, &value, 1), 1); }

static void test_stream(void **state)
{
    (void)state;
    reset();
    ptcal_v4l2 c;
    const ptcal_camera_ops *ops = &ptcal_v4l2_camera_ops;
    int w, h;
    assert_int_equal(ptcal_v4l2_open(&(ptcal_v4l2_config){"/dev/video-sim", 640, 480}, &c), PTCAL_OK);
    assert_int_equal(ops->lock_exposure(&c), PTCAL_OK); /* before STREAMON */
    assert_false(dev.streaming);
    assert_int_equal(ops->start(&c, &w, &h), PTCAL_OK);
    assert_true(w == 320 && h == 240 && dev.streaming); /* the size the driver chose */
    assert_int_equal(dev.ctrl[0], V4L2_EXPOSURE_MANUAL);
    assert_true(dev.ctrl[1] == 0 && dev.ctrl[2] == 0 && dev.ctrl[3] == 0);
    ptcal_image f;
    frame_ready(7);
    assert_int_equal(ops->grab(&c, &f, 200), PTCAL_OK);
    assert_true(f.width == 320 && f.height == 240 && f.stride == 320 && f.data[0] == 7 && f.data[320 * 240 - 1] == 7);
    /* no frame: the real poll times out */
    assert_int_equal(ops->grab(&c, &f, 50), PTCAL_ERR_TIMEOUT);
    /* a flagged buffer is skipped, a sequence gap counted */
    dev.flag_next = 1;
    frame_ready(1);
    frame_ready(2);
    assert_int_equal(ops->grab(&c, &f, 200), PTCAL_OK);
    assert_int_equal(f.data[0], 2);
    assert_int_equal(c.flagged, 1);
    dev.skip_seq = 3;
    frame_ready(3);
    assert_int_equal(ops->grab(&c, &f, 200), PTCAL_OK);
    assert_int_equal(c.dropped, 3);
    /* one EIO is retried */
    dev.eio = 1;
    frame_ready(4);
    assert_int_equal(ops->grab(&c, &f, 200), PTCAL_OK);
    assert_int_equal(f.data[0], 4);
    /* stop restores the controls and releases everything */
    assert_int_equal(ops->stop(&c), PTCAL_OK);
    assert_int_equal(ptcal_v4l2_close(&c), PTCAL_OK);
    assert_int_equal(dev.ctrl[0], V4L2_EXPOSURE_APERTURE_PRIORITY);
    assert_true(dev.ctrl[1] == 1 && dev.ctrl[2] == 1 && dev.ctrl[3] == 1);
    assert_true(!dev.streaming && dev.closed == 1 && dev.unmapped == NB);
}

static void test_failures(void **state)
{
    (void)state;
    ptcal_v4l2 c;
    const ptcal_camera_ops *ops = &ptcal_v4l2_camera_ops;
    int w, h;
    ptcal_image f;
    /* no such device */
    reset();
    assert_int_equal(ptcal_v4l2_open(&(ptcal_v4l2_config){"/dev/video9", 320, 240}, &c), PTCAL_ERR_NO_DEVICE);
    /* not a streaming device; a format it will not give */
    reset();
    dev.no_streaming = 1;
    assert_int_equal(ptcal_v4l2_open(&(ptcal_v4l2_config){"/dev/video-sim", 320, 240}, &c), PTCAL_ERR_DEVICE);
    reset();
    dev.refuse_fmt = 1;
    assert_int_equal(ptcal_v4l2_open(&(ptcal_v4l2_config){"/dev/video-sim", 320, 240}, &c), PTCAL_ERR_DEVICE);
    /* unplugged mid-stream */
    reset();
    assert_int_equal(ptcal_v4l2_open(&(ptcal_v4l2_config){"/dev/video-sim", 320, 240}, &c), PTCAL_OK);
    assert_int_equal(ops->start(&c, &w, &h), PTCAL_OK);
    frame_ready(1);
    assert_int_equal(ops->grab(&c, &f, 200), PTCAL_OK);
    dev.enodev_at = dev.dq + 1;
    frame_ready(2);
    assert_int_equal(ops->grab(&c, &f, 200), PTCAL_ERR_NO_DEVICE);
    assert_int_equal(ops->stop(&c), PTCAL_OK);
    assert_int_equal(ptcal_v4l2_close(&c), PTCAL_OK);
    /* three EIO in a row: streaming is restarted and the frame arrives */
    reset();
    assert_int_equal(ptcal_v4l2_open(&(ptcal_v4l2_config){"/dev/video-sim", 320, 240}, &c), PTCAL_OK);
    assert_int_equal(ops->start(&c, &w, &h), PTCAL_OK);
    dev.eio = 3;
    frame_ready(5);
    assert_int_equal(ops->grab(&c, &f, 200), PTCAL_OK);
    assert_int_equal(f.data[0], 5);
    assert_int_equal(c.restarts, 1);
    assert_true(dev.streaming);
    assert_int_equal(ops->stop(&c), PTCAL_OK);
    assert_int_equal(ptcal_v4l2_close(&c), PTCAL_OK);
    /* EIO that persists through the restart */
    reset();
    assert_int_equal(ptcal_v4l2_open(&(ptcal_v4l2_config){"/dev/video-sim", 320, 240}, &c), PTCAL_OK);
    assert_int_equal(ops->start(&c, &w, &h), PTCAL_OK);
    dev.eio = 10;
    frame_ready(1);
    assert_int_equal(ops->grab(&c, &f, 200), PTCAL_ERR_DEVICE);
    assert_int_equal(ops->stop(&c), PTCAL_OK);
    assert_int_equal(ptcal_v4l2_close(&c), PTCAL_OK);
    /* without GREY the driver asks for YUV420 and uses the Y plane */
    reset();
    dev.has_grey = 0;
    assert_int_equal(ptcal_v4l2_open(&(ptcal_v4l2_config){"/dev/video-sim", 320, 240}, &c), PTCAL_OK);
    assert_int_equal(ops->start(&c, &w, &h), PTCAL_OK);
    frame_ready(9);
    assert_int_equal(ops->grab(&c, &f, 200), PTCAL_OK);
    assert_int_equal(f.data[0], 9);
    assert_int_equal(ops->stop(&c), PTCAL_OK);
    assert_int_equal(ptcal_v4l2_close(&c), PTCAL_OK);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_stream),
        cmocka_unit_test(test_failures),
    };
    return cmocka_run_group_tests_name("v4l2 driver", tests, NULL, NULL);
}
