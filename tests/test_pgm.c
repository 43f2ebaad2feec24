/* SPDX-License-Identifier: MIT */
/* PGM reader/writer: good files round-trip; truncated and malformed ones
 * are refused with a message and leave the image untouched. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <cmocka.h>

#include "pgm.h"

static int parse(const char *s, size_t len, pgm_image *img, char *err)
{
    return pgm_parse((const unsigned char *)s, len, img, err, 128);
}

static void test_good_8bit_with_comments(void **state)
{
    (void)state;
    const char f[] = "P5\n# a comment\n3 2 # trailing\n255\n\x01\x02\x03\xfd\xfe\xff";
    pgm_image img;
    char err[128];
    assert_int_equal(parse(f, sizeof f - 1, &img, err), 0);
    assert_int_equal(img.width, 3);
    assert_int_equal(img.height, 2);
    assert_int_equal(img.maxval, 255);
    assert_memory_equal(img.gray8, "\x01\x02\x03\xfd\xfe\xff", 6);
    pgm_free(&img);
}

static void test_good_16bit(void **state)
{
    (void)state;
    /* maxval 65535, big-endian: 0, 32768, 65535 -> 0, 128, 255 */
    const char f[] = "P5 3 1 65535\n\x00\x00\x80\x00\xff\xff";
    pgm_image img;
    char err[128];
    assert_int_equal(parse(f, sizeof f - 1, &img, err), 0);
    assert_int_equal(img.gray8[0], 0);
    assert_int_equal(img.gray8[1], 128);
    assert_int_equal(img.gray8[2], 255);
    pgm_free(&img);
    /* maxval 1023 scales to 8 bits */
    const char g[] = "P5 2 1 1023\n\x03\xff\x02\x00";
    assert_int_equal(parse(g, sizeof g - 1, &img, err), 0);
    assert_int_equal(img.gray8[0], 255);
    assert_int_equal(img.gray8[1], 128);
    pgm_free(&img);
}

static void refuse(const char *f, size_t len, const char *needle)
{
    pgm_image img = {7, 7, 7, (unsigned char *)0x1};
    char err[128] = "";
    assert_int_equal(parse(f, len, &img, err), -1);
    if (!strstr(err, needle))
        fail_msg("expected '%s' in '%s'", needle, err);
    assert_int_equal(img.width, 7);
    assert_ptr_equal(img.gray8, (unsigned char *)0x1);
}

static void test_malformed(void **state)
{
    (void)state;
    refuse("P2 3 1 255\n1 2 3", 17, "not a binary PGM");
    refuse("", 0, "not a binary PGM");
    refuse("P5 3", 4, "malformed");
    refuse("P5 x 1 255\n", 11, "malformed");
    refuse("P5 3 1 255", 10, "malformed"); /* no byte after maxval */
    refuse("P5 0 1 255\n", 11, "size out of range");
    refuse("P5 40000 1 255\n", 15, "size out of range");
    refuse("P5 3 1 0\n\x01\x02\x03", 12, "maxval");
    refuse("P5 3 1 70000\n\x01\x02\x03", 16, "maxval");
    refuse("P5 3 2 255\n\x01\x02\x03", 14, "truncated");
    refuse("P5 2 1 65535\n\x01\x02\x03", 16, "truncated");
}

static void test_file_round_trip(void **state)
{
    (void)state;
    char path[] = "/tmp/ptcal_pgm_XXXXXX";
    int fd = mkstemp(path);
    assert_true(fd >= 0);
    close(fd);
    unsigned char g[4 * 3];
    for (int i = 0; i < 12; i++)
        g[i] = (unsigned char)(i * 20);
    /* write from a strided buffer: 4 x 2 of the 4 x 3 */
    assert_int_equal(pgm_write(path, g, 3, 3, 4), 0);
    pgm_image img;
    char err[128];
    assert_int_equal(pgm_read(path, &img, err, sizeof err), 0);
    assert_int_equal(img.width, 3);
    assert_int_equal(img.height, 3);
    for (int y = 0; y < 3; y++)
        for (int x = 0; x < 3; x++)
            assert_int_equal(img.gray8[y * 3 + x], g[y * 4 + x]);
    pgm_free(&img);
    /* 16-bit: 0, 2048, 4095 of maxval 4095 read back as 0, 128, 255 */
    const unsigned short g16[3] = {0, 2048, 4095};
    assert_int_equal(pgm_write16(path, g16, 3, 1, 3, 4095), 0);
    assert_int_equal(pgm_read(path, &img, err, sizeof err), 0);
    assert_int_equal(img.maxval, 4095);
    assert_int_equal(img.gray8[0], 0);
    assert_int_equal(img.gray8[1], 128);
    assert_int_equal(img.gray8[2], 255);
    pgm_free(&img);
    assert_int_equal(pgm_write16(path, g16, 3, 1, 3, 0), -1);
    unlink(path);
    assert_int_equal(pgm_read("/nonexistent/x.pgm", &img, err, sizeof err), -1);
    assert_non_null(strstr(err, "cannot open"));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_good_8bit_with_comments),
        cmocka_unit_test(test_good_16bit),
        cmocka_unit_test(test_malformed),
        cmocka_unit_test(test_file_round_trip),
    };
    return cmocka_run_group_tests_name("pgm", tests, NULL, NULL);
}
