/* SPDX-License-Identifier: MIT */
/* The CLI's JSON writer (host/cli/json.c): the exact text for a known
 * document, escaping of every byte class, non-finite numbers as null, and
 * every output valid under the independent validator in json_check.h. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "json.h"
#include "json_check.h"

typedef struct {
    char *buf;
    size_t len;
    FILE *f;
    json_out j;
} sink;

static void sink_open(sink *s)
{
    s->buf = NULL;
    s->len = 0;
    s->f = open_memstream(&s->buf, &s->len);
    assert_non_null(s->f);
    json_begin(&s->j, s->f);
}

static const char *sink_text(sink *s)
{
    assert_int_equal(fflush(s->f), 0);
    return s->buf;
}

static void sink_close(sink *s)
{
    fclose(s->f);
    free(s->buf);
}

static void test_known_document(void **state)
{
    (void)state;
    sink s;
    sink_open(&s);
    json_object(&s.j, NULL);
    json_int(&s.j, "n", -3);
    json_num(&s.j, "x", 0.5);
    json_bool(&s.j, "ok", 1);
    json_null(&s.j, "none");
    const double v[3] = {1, 2.25, -0.0};
    json_nums(&s.j, "v", v, 3, 6);
    json_array(&s.j, "list");
    json_object_inline(&s.j, NULL);
    json_str(&s.j, "a", "b");
    json_array_inline(&s.j, "e");
    json_end(&s.j);
    json_end(&s.j);
    json_end(&s.j);
    json_object(&s.j, "empty");
    json_end(&s.j);
    json_end(&s.j);
    assert_string_equal(sink_text(&s), "{\n"
                                       "  \"n\": -3,\n"
                                       "  \"x\": 0.5,\n"
                                       "  \"ok\": true,\n"
                                       "  \"none\": null,\n"
                                       "  \"v\": [1, 2.25, 0],\n"
                                       "  \"list\": [\n"
                                       "    {\"a\": \"b\", \"e\": []}\n"
                                       "  ],\n"
                                       "  \"empty\": {}\n"
                                       "}\n");
    assert_true(json_check(s.buf, s.len));
    sink_close(&s);
}

static void test_non_finite_is_null(void **state)
{
    (void)state;
    sink s;
    sink_open(&s);
    const double v[4] = {NAN, INFINITY, -INFINITY, 1e300 * 1e300};
    json_nums(&s.j, NULL, v, 4, 10);
    assert_string_equal(sink_text(&s), "[null, null, null, null]\n");
    sink_close(&s);
}

static void test_string_escapes(void **state)
{
    (void)state;
    sink s;
    sink_open(&s);
    json_str(&s.j, NULL,
             "q\"b\\n\nt\tc\x01\x1f\x7f"
             "\xc3\xa9"
             "\xe2\x82\xac"
             "\xf0\x9f\x98\x80");
    assert_string_equal(sink_text(&s),
                        "\"q\\\"b\\\\n\\nt\\tc\\u0001\\u001f\\u007f\xc3\xa9\xe2\x82\xac\xf0\x9f\x98\x80\"");
    assert_true(json_check(s.buf, s.len));
    sink_close(&s);
}

/* Bytes that are not UTF-8 (a file name may hold any): one U+FFFD each,
 * and the rest of the string intact. */
static void test_invalid_utf8_replaced(void **state)
{
    (void)state;
    static const char *const bad[] = {
        "\x80",             /* stray continuation */
        "\xc0\xaf",         /* overlong '/' */
        "\xe0\x80\xaf",     /* overlong */
        "\xed\xa0\x80",     /* surrogate */
        "\xf4\x90\x80\x80", /* above U+10FFFF */
        "\xe2\x82",         /* truncated */
        "\xff",
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        char in[32];
        snprintf(in, sizeof in, "a%sz", bad[i]);
        sink s;
        sink_open(&s);
        json_str(&s.j, NULL, in);
        const char *t = sink_text(&s);
        assert_true(json_check(s.buf, s.len));
        assert_true(strncmp(t, "\"a\\ufffd", 8) == 0);
        assert_true(t[strlen(t) - 2] == 'z');
        assert_null(strpbrk(t, "\x80\x81\xa0\xaf\xc0\xe0\xed\xf4\xff\xe2\x82\x90"));
        sink_close(&s);
    }
}

/* Every single byte and every pair of bytes as a key and a value: always
 * valid JSON. */
static void test_every_byte_pair_valid(void **state)
{
    (void)state;
    for (int a = 1; a < 256; a++)
        for (int b = 0; b < 256; b += 1) {
            char in[3] = {(char)a, (char)b, 0};
            sink s;
            sink_open(&s);
            json_object_inline(&s.j, NULL);
            json_str(&s.j, in, in);
            json_end(&s.j);
            sink_text(&s);
            if (!json_check(s.buf, s.len))
                fail_msg("bytes %02x %02x: %s", a, b, s.buf);
            sink_close(&s);
        }
}

/* Deeper than the writer's limit: the too-deep subtree is left out, also
 * a member array written by json_nums, and the document stays valid. */
static void test_depth_limit_stays_balanced(void **state)
{
    (void)state;
    sink s;
    sink_open(&s);
    for (int d = 0; d < JSON_MAX_DEPTH + 4; d++)
        json_array_inline(&s.j, NULL);
    json_int(&s.j, NULL, 1);
    for (int d = 0; d < JSON_MAX_DEPTH + 4; d++)
        json_end(&s.j);
    sink_text(&s);
    assert_true(json_check(s.buf, s.len));
    sink_close(&s);
    sink_open(&s);
    for (int d = 0; d < JSON_MAX_DEPTH - 1; d++)
        json_object(&s.j, d ? "o" : NULL);
    const double v[3] = {1, 2, 3};
    json_nums(&s.j, "v", v, 3, 6); /* one level too deep */
    json_int(&s.j, "after", 1);
    for (int d = 0; d < JSON_MAX_DEPTH - 1; d++)
        json_end(&s.j);
    sink_text(&s);
    assert_true(json_check(s.buf, s.len));
    assert_null(strstr(s.buf, "\"v\""));
    assert_non_null(strstr(s.buf, "\"after\": 1"));
    sink_close(&s);
}

/* The validator itself refuses what it must (so that the checks above can
 * fail). */
static void test_validator_refuses(void **state)
{
    (void)state;
    static const char *const bad[] = {"",         "{",     "[1,]",       "{\"a\" 1}", "nan",
                                      "inf",      "01",    "1.",         "\"\x01\"",  "\"\\x\"",
                                      "\"\xc3\"", "[1] x", "{\"a\":1,}", "-",         "\"\\u12\""};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++)
        if (json_check(bad[i], strlen(bad[i])))
            fail_msg("validator accepted '%s'", bad[i]);
    static const char good[] = "{\"a\": [1, -2.5e-3, true, null, \"\\u00e9\"]}";
    assert_true(json_check(good, sizeof good - 1));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_known_document),        cmocka_unit_test(test_non_finite_is_null),
        cmocka_unit_test(test_string_escapes),        cmocka_unit_test(test_invalid_utf8_replaced),
        cmocka_unit_test(test_every_byte_pair_valid), cmocka_unit_test(test_depth_limit_stays_balanced),
        cmocka_unit_test(test_validator_refuses),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
