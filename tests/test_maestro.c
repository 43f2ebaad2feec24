/* SPDX-License-Identifier: MIT */
/* The Maestro driver against the Maestro emulator on a real pty
 * (host/harness/maestro_emu.py), including its misbehaviours. */
#define _DEFAULT_SOURCE
#include <signal.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "testutil.h"
#include "maestro.h"

typedef struct emu {
    pid_t pid;
    int in; /* the emulator's stdin: it exits when this closes */
    char path[256];
    char log[64];
} emu;

static void emu_start(emu *e, const char *mode)
{
    int to[2], from[2];
    assert_int_equal(pipe(to), 0);
    assert_int_equal(pipe(from), 0);
    snprintf(e->log, sizeof e->log, "/tmp/ptcal_emu_%d.log", (int)getpid());
    e->pid = fork();
    assert_true(e->pid >= 0);
    if (e->pid == 0) {
        dup2(to[0], 0);
        dup2(from[1], 1);
        close(to[1]);
        close(from[0]);
        execl("/usr/bin/python3", "python3", "host/harness/maestro_emu.py", "--mode", mode, "--log", e->log,
              (char *)NULL);
        _exit(127);
    }
    close(to[0]);
    close(from[1]);
    e->in = to[1];
    FILE *f = fdopen(from[0], "r");
    assert_non_null(fgets(e->path, sizeof e->path, f));
    e->path[strcspn(e->path, "\n")] = 0;
    fclose(f);
}

static void emu_stop(emu *e)
{
    close(e->in);
    int st;
    waitpid(e->pid, &st, 0);
}

/* does the emulator's command log contain this hex command? */
static int logged(const emu *e, const char *hex)
{
    FILE *f = fopen(e->log, "r");
    if (!f)
        return 0;
    char line[64];
    int found = 0;
    while (fgets(line, sizeof line, f))
        if (!strncmp(line, hex, strlen(hex)))
            found = 1;
    fclose(f);
    return found;
}

static void test_protocol(void **state)
{
    (void)state;
    emu e;
    emu_start(&e, "normal");
    ptcal_maestro m;
    assert_int_equal(ptcal_maestro_open(&(ptcal_maestro_config){e.path, 500}, &m), PTCAL_OK);
    /* 1500 us on channel 0 is 84 00 70 2e */
    assert_int_equal(ptcal_maestro_set_target(&m, 0, 6000), PTCAL_OK);
    unsigned q = 0;
    assert_int_equal(ptcal_maestro_get_position(&m, 0, &q), PTCAL_OK);
    assert_int_equal(q, 6000);
    ptcal_maestro_axis ax;
    ptcal_maestro_axis_config ac;
    ac.dev = &m;
    ac.channel = 1;
    ptcal_servo_map_default(&ac.map);
    assert_int_equal(ptcal_maestro_axis_open(&ac, &ax), PTCAL_OK);
    const ptcal_axis_ops *ops = &ptcal_maestro_axis_ops;
    ac.channel = 24;
    assert_int_equal(ptcal_maestro_axis_open(&ac, &ax), PTCAL_ERR_ARG);
    ac.channel = 1;
    assert_int_equal(ptcal_maestro_axis_open(&ac, &ax), PTCAL_OK);
    assert_int_equal(ops->move(&ax, 10), PTCAL_OK); /* 1600 us = 6400 qus */
    assert_int_equal(ops->wait(&ax, 1000), PTCAL_OK);
    assert_int_equal(ptcal_maestro_get_position(&m, 1, &q), PTCAL_OK);
    assert_int_equal(q, 6400);
    ptcal_real deg;
    assert_int_equal(ops->position(&ax, &deg), PTCAL_OK);
    assert_true(fabs(deg - 10) < 1e-9);
    /* outside the limits: refused, never sent */
    assert_int_equal(ops->move(&ax, 60), PTCAL_ERR_ARG);
    /* with a speed limit the servo takes time, and wait follows it */
    assert_int_equal(ptcal_maestro_set_speed(&m, 1, 40), PTCAL_OK); /* 10 us per 10 ms */
    assert_int_equal(ops->move(&ax, -10), PTCAL_OK);                /* 200 us away: ~200 ms */
    int moving = 0;
    assert_int_equal(ptcal_maestro_get_moving(&m, &moving), PTCAL_OK);
    assert_int_equal(moving, 1);
    assert_int_equal(ops->wait(&ax, 3000), PTCAL_OK);
    assert_int_equal(ptcal_maestro_get_position(&m, 1, &q), PTCAL_OK);
    assert_int_equal(q, 5600);
    unsigned err = 1;
    assert_int_equal(ptcal_maestro_get_errors(&m, &err), PTCAL_OK);
    assert_int_equal(err, 0);
    assert_int_equal(ptcal_maestro_set_target(&m, 24, 6000), PTCAL_ERR_ARG);
    ptcal_maestro_close(&m);
    emu_stop(&e);
    assert_true(logged(&e, "8400702e"));
    assert_true(logged(&e, "8401"));
    assert_false(logged(&e, "84015041")); /* 60 deg = 2100 us = 8400 qus = 50 41: never sent */
    assert_true(logged(&e, "84010032"));  /* 10 deg = 1600 us = 6400 qus = 00 32: sent */
    unlink(e.log);
}

static void test_misbehaviour(void **state)
{
    (void)state;
    emu e;
    ptcal_maestro m;
    unsigned q;
    int moving;
    /* a controller that never answers */
    emu_start(&e, "silent");
    assert_int_equal(ptcal_maestro_open(&(ptcal_maestro_config){e.path, 150}, &m), PTCAL_OK);
    assert_int_equal(ptcal_maestro_get_position(&m, 0, &q), PTCAL_ERR_TIMEOUT);
    assert_int_equal(ptcal_maestro_get_moving(&m, &moving), PTCAL_ERR_TIMEOUT);
    ptcal_maestro_close(&m);
    emu_stop(&e);
    /* one that answers garbage */
    emu_start(&e, "garbage");
    assert_int_equal(ptcal_maestro_open(&(ptcal_maestro_config){e.path, 150}, &m), PTCAL_OK);
    assert_int_equal(ptcal_maestro_get_moving(&m, &moving), PTCAL_ERR_DEVICE);
    assert_int_equal(ptcal_maestro_get_position(&m, 0, &q), PTCAL_ERR_TIMEOUT); /* a short reply */
    ptcal_maestro_close(&m);
    emu_stop(&e);
    /* one whose servos crawl: wait times out */
    emu_start(&e, "slow");
    assert_int_equal(ptcal_maestro_open(&(ptcal_maestro_config){e.path, 300}, &m), PTCAL_OK);
    ptcal_maestro_axis ax;
    ptcal_maestro_axis_config ac;
    ac.dev = &m;
    ac.channel = 0;
    ptcal_servo_map_default(&ac.map);
    assert_int_equal(ptcal_maestro_axis_open(&ac, &ax), PTCAL_OK);
    const ptcal_axis_ops *ops = &ptcal_maestro_axis_ops;
    assert_int_equal(ptcal_maestro_set_speed(&m, 0, 20), PTCAL_OK);
    assert_int_equal(ops->move(&ax, 20), PTCAL_OK);
    assert_int_equal(ops->wait(&ax, 200), PTCAL_ERR_TIMEOUT);
    /* and unplugged: the emulator goes away */
    emu_stop(&e);
    assert_int_equal(ptcal_maestro_get_position(&m, 0, &q), PTCAL_ERR_NO_DEVICE);
    ptcal_maestro_close(&m);
    unlink(e.log);
}

static void test_open_errors(void **state)
{
    (void)state;
    ptcal_maestro m;
    assert_int_equal(ptcal_maestro_open(&(ptcal_maestro_config){"/dev/nonexistent-maestro", 100}, &m),
                     PTCAL_ERR_NO_DEVICE);
    assert_int_equal(ptcal_maestro_open(&(ptcal_maestro_config){"/dev/null", 100}, &m),
                     PTCAL_ERR_DEVICE); /* not a tty */
    assert_int_equal(ptcal_maestro_open(&(ptcal_maestro_config){NULL, 100}, &m), PTCAL_ERR_ARG);
    ptcal_servo_map sm;
    ptcal_servo_map_default(&sm);
    ptcal_real us;
    assert_int_equal(ptcal_servo_map_pulse(&sm, 12.5, &us), PTCAL_OK);
    assert_true(fabs(us - 1625) < 1e-9);
    assert_true(fabs(ptcal_servo_map_angle(&sm, us) - 12.5) < 1e-9);
    sm.direction = -1;
    assert_int_equal(ptcal_servo_map_pulse(&sm, 12.5, &us), PTCAL_OK);
    assert_true(fabs(us - 1375) < 1e-9);
    assert_int_equal(ptcal_servo_map_pulse(&sm, 46, &us), PTCAL_ERR_ARG);
    sm.us_per_deg = 30; /* 40 deg would need 2700 us: beyond the servo */
    assert_int_equal(ptcal_servo_map_pulse(&sm, -40, &us), PTCAL_ERR_ARG);
    assert_int_equal(ptcal_servo_map_pulse(&sm, NAN, &us), PTCAL_ERR_ARG);
}

int main(void)
{
    signal(SIGPIPE, SIG_IGN);
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_protocol),
        cmocka_unit_test(test_misbehaviour),
        cmocka_unit_test(test_open_errors),
    };
    return cmocka_run_group_tests_name("maestro driver", tests, NULL, NULL);
}
