/* SPDX-License-Identifier: MIT */
/* The PCA9685 driver against a register model of the chip. */
#include <string.h>

#include "testutil.h"
#include "pca9685.h"

static struct {
    unsigned char reg[256];
    int prescale_writes_awake; /* prescale written while not sleeping */
    int writes, fail;
} chip;

static ptcal_status m_read(void *ctx, unsigned r, unsigned char *v)
{
    (void)ctx;
    *v = chip.reg[r & 0xFF];
    return PTCAL_OK;
}

static ptcal_status m_write(void *ctx, unsigned r, unsigned char v)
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
    static const ptcal_regs_ops mops = {m_read, m_write};
    ptcal_regs regs = {&mops, NULL};
    ptcal_pca9685 p;
    assert_int_equal(ptcal_pca9685_open(&(ptcal_pca9685_config){regs, 50}, &p), PTCAL_OK);
    assert_int_equal(chip.reg[0xFE], 121); /* round(25e6 / (4096 * 50)) - 1 */
    assert_int_equal(chip.prescale_writes_awake, 0);
    assert_false(chip.reg[0] & 0x10); /* awake */
    assert_true(chip.reg[0] & 0x20);  /* auto-increment */
    ptcal_pca9685_axis ax;
    ptcal_pca9685_axis_config ac;
    ac.dev = &p;
    ac.channel = 16;
    ptcal_servo_map_default(&ac.map);
    assert_int_equal(ptcal_pca9685_axis_open(&ac, &ax), PTCAL_ERR_ARG);
    ac.channel = 3;
    assert_int_equal(ptcal_pca9685_axis_open(&ac, &ax), PTCAL_OK);
    const ptcal_axis_ops *ops = &ptcal_pca9685_axis_ops;
    assert_null(ops->position); /* no feedback */
    assert_int_equal(ops->home(&ax), PTCAL_OK);
    /* at prescale 121 the period is 122 * 4096 / 25 MHz = 19.988 ms:
     * 1500 us is 1500 / 19988.5 * 4096 = 307.4 -> 307 counts */
    assert_int_equal(off_count(3), 307);
    assert_true(chip.reg[0x06 + 12] == 0 && chip.reg[0x07 + 12] == 0);
    assert_int_equal(ops->move(&ax, 20), PTCAL_OK); /* 1700 us: 348.4 -> 348 */
    assert_int_equal(off_count(3), 348);
    int before = chip.writes;
    assert_int_equal(ops->move(&ax, 60), PTCAL_ERR_ARG); /* refused, not written */
    assert_int_equal(chip.writes, before);
    assert_int_equal(ptcal_pca9685_set_pulse(&p, 16, 1500), PTCAL_ERR_ARG);
    assert_int_equal(ptcal_pca9685_open(&(ptcal_pca9685_config){regs, 2000}, &p), PTCAL_ERR_ARG);
    chip.fail = 1;
    assert_int_equal(ops->move(&ax, 0), PTCAL_ERR_NO_DEVICE);
    ptcal_i2c bus;
    assert_int_equal(ptcal_i2c_open(&(ptcal_i2c_config){"/dev/i2c-none", 0x40}, &bus), PTCAL_ERR_NO_DEVICE);
    assert_int_equal(ptcal_i2c_open(&(ptcal_i2c_config){"/dev/i2c-none", 0x90}, &bus), PTCAL_ERR_ARG);
}

int main(void)
{
    const struct CMUnitTest tests[] = {cmocka_unit_test(test_pca9685)};
    return cmocka_run_group_tests_name("pca9685 driver", tests, NULL, NULL);
}
