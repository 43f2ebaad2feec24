/* The PCA9685 driver against a register model of the chip. */
#include <string.h>

#include "testutil.h"
#include "pca9685.h"

static struct {
    unsigned char reg[256];
    int prescale_writes_awake; /* prescale written while not sleeping */
    int writes, fail;
} chip;

static int m_read(void *ctx, unsigned r, unsigned char *v)
{
    (void)ctx;
    *v = chip.reg[r & 0xFF];
    return PTCAL_OK;
}

static int m_write(void *ctx, unsigned r, unsigned char v)
{
    (void)ctx;
    if (chip.fail)
        return PTCAL_ERR_NO_DEVICE;
    chip.writes++;
    if (r == 0xFE && !(chip.reg[0] & 0x10))
        chip.prescale_writes_awake++;
    chip.reg[r & 0xFF] = v;
    return PTCAL_OK;
}

static unsigned off_count(int ch) { return chip.reg[0x08 + 4 * ch] | (unsigned)chip.reg[0x09 + 4 * ch] << 8; }

static void test_pca9685(void **state)
{
    (void)state;
    memset(&chip, 0, sizeof chip);
    chip.reg[0] = 0x11; /* power-on MODE1: SLEEP | ALLCALL */
    chip.reg[0xFE] = 0x1E;
    ptcal_regs regs = {NULL, m_read, m_write};
    ptcal_pca9685 p;
    assert_int_equal(ptcal_pca9685_init(&p, &regs, 50), PTCAL_OK);
    assert_int_equal(chip.reg[0xFE], 121); /* round(25e6 / (4096 * 50)) - 1 */
    assert_int_equal(chip.prescale_writes_awake, 0);
    assert_false(chip.reg[0] & 0x10); /* awake */
    assert_true(chip.reg[0] & 0x20);  /* auto-increment */
    ptcal_pca9685_axis ax;
    memset(&ax, 0, sizeof ax);
    ax.dev = &p;
    ax.channel = 3;
    ptcal_servo_map_default(&ax.map);
    ptcal_axis_ops ops;
    ptcal_pca9685_axis_ops(&ax, &ops);
    assert_int_equal(ops.home(ops.ctx), PTCAL_OK);
    /* at prescale 121 the period is 122 * 4096 / 25 MHz = 19.988 ms:
     * 1500 us is 1500 / 19988.5 * 4096 = 307.4 -> 307 counts */
    assert_int_equal(off_count(3), 307);
    assert_true(chip.reg[0x06 + 12] == 0 && chip.reg[0x07 + 12] == 0);
    assert_int_equal(ops.move(ops.ctx, 20), PTCAL_OK); /* 1700 us: 348.4 -> 348 */
    assert_int_equal(off_count(3), 348);
    int before = chip.writes;
    assert_int_equal(ops.move(ops.ctx, 60), PTCAL_ERR_ARG); /* refused, not written */
    assert_int_equal(chip.writes, before);
    assert_int_equal(ptcal_pca9685_set_pulse(&p, 16, 1500), PTCAL_ERR_ARG);
    assert_int_equal(ptcal_pca9685_init(&p, &regs, 2000), PTCAL_ERR_ARG);
    chip.fail = 1;
    assert_int_equal(ops.move(ops.ctx, 0), PTCAL_ERR_NO_DEVICE);
    int fd;
    assert_int_equal(ptcal_i2c_open("/dev/i2c-none", 0x40, &fd, &regs), PTCAL_ERR_NO_DEVICE);
}

int main(void)
{
    const struct CMUnitTest tests[] = {cmocka_unit_test(test_pca9685)};
    return cmocka_run_group_tests_name("pca9685 driver", tests, NULL, NULL);
}
