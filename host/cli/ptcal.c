/* SPDX-License-Identifier: MIT */
/*
 * ptcal - command-line front end of the ptcal core (host code): the
 * command table, the global help, and what every command shares (stderr
 * escaped, the exit status covering stdout).  The commands are in
 * *_cmd.c.  Any error: one line on standard error, nothing on standard
 * output, exit 1 (exit 2 for a usage error).
 */
#define _GNU_SOURCE /* fopencookie */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cmds.h"
#include "ptcal/ptcal.h"

/* The commands, each with its one-line description for ptcal --help. */
static const struct command {
    const char *name, *args, *what;
    int (*run)(int argc, char **argv);
} commands[] = {
    {"solve", "[options] [FILE]", "K from homographies (or point matches) of a camera rotating about its centre",
     cmd_solve},
    {"align", "[options] A B", "the homography between two frames, with its quality", cmd_align},
    {"frames", "[options] REF F1 ... | DIR", "K and the lens from frames of a rotating camera, end to end", cmd_frames},
    {"rig", "--camera S --pan S --tilt S --out CALIB.yaml", "the startup routine: move, capture, calibrate, gate",
     cmd_rig},
    {"record", "--camera S --pan S --tilt S --out DIR", "capture the routine's poses as a sequence for replay",
     cmd_record},
    {"point", "--calib CALIB.yaml [--to U,V] [--from P,T] [--absolute] X Y",
     "the pan and tilt that bring what a pixel shows to the centre (or --to)", cmd_point},
    {"fov", "--calib CALIB.yaml", "the field of view through the lens", cmd_fov},
};
#define NCOMMANDS (int)(sizeof commands / sizeof commands[0])

static void usage(FILE *f)
{
    fprintf(f, "usage: ptcal COMMAND [options]   (ptcal help COMMAND, or ptcal COMMAND --help: its options)\n\n");
    for (int i = 0; i < NCOMMANDS; i++)
        fprintf(f, "  %-7s %s\n          %s\n", commands[i].name, commands[i].what, commands[i].args);
    fprintf(f, "\n  ptcal --version   the build (version, real type, shape, capacities)\n"
               "  ptcal help [COMMAND]\n"
               "\noptions: --opt VALUE or --opt=VALUE, any unique prefix of a long name, -h for --help;\n"
               "-- ends the options.  Output: one JSON object on stdout; errors: one line on stderr.\n");
}

static FILE *real_stderr;

/* Every message goes to stderr through this filter: control bytes of
 * untrusted names (a file called ESC[2J...) are written as \xNN, so a
 * message can never drive the terminal.  Newlines and tabs pass. */
static ssize_t safe_write(void *cookie, const char *buf, size_t n)
{
    (void)cookie;
    char out[512];
    size_t k = 0;
    for (size_t i = 0; i < n; i++) {
        const unsigned char c = (unsigned char)buf[i];
        if (k + 4 > sizeof out) {
            if (fwrite(out, 1, k, real_stderr) != k)
                return -1;
            k = 0;
        }
        if ((c < 0x20 && c != '\n' && c != '\t') || c == 0x7f) {
            static const char hex[] = "0123456789abcdef";
            out[k++] = '\\';
            out[k++] = 'x';
            out[k++] = hex[c >> 4];
            out[k++] = hex[c & 15];
        } else {
            out[k++] = (char)c;
        }
    }
    if (k && fwrite(out, 1, k, real_stderr) != k)
        return -1;
    fflush(real_stderr);
    return (ssize_t)n;
}

static void install_safe_stderr(void)
{
    real_stderr = stderr;
    cookie_io_functions_t io = {NULL, safe_write, NULL, NULL};
    FILE *f = fopencookie(NULL, "w", io);
    if (f) {
        setvbuf(f, NULL, _IOLBF, 0);
        stderr = f;
    }
}

/* A command's exit status covers writing its stdout: a full disk or a
 * closed pipe is an error, not a success with half the JSON. */
static int finish(int rc)
{
    if (fflush(stdout) != 0 || ferror(stdout)) {
        fprintf(stderr, "ptcal: writing the output: %s\n", strerror(errno ? errno : EIO));
        return rc ? rc : 1;
    }
    return rc;
}

int main(int argc, char **argv)
{
    install_safe_stderr();
    if (argc < 2) {
        usage(stderr);
        return 2;
    }
    if (!strcmp(argv[1], "--version")) {
        const ptcal_build *b = ptcal_build_info();
        printf("ptcal %s (%s, %s shape; up to %d homographies, %d rig poses, %d pyramid levels)\n", b->version,
               b->real_type, b->shape, b->max_homographies, b->max_poses, b->align_max_levels);
        return finish(0);
    }
    if (!strcmp(argv[1], "-h") || !strcmp(argv[1], "--help")) {
        usage(stdout);
        return 0;
    }
    const int help = !strcmp(argv[1], "help");
    if (help && argc == 2) {
        usage(stdout);
        return 0;
    }
    const char *name = help ? argv[2] : argv[1];
    for (int i = 0; i < NCOMMANDS; i++)
        if (!strcmp(name, commands[i].name)) {
            if (help) {                                /* ptcal help CMD: what ptcal CMD --help prints */
                char *h[] = {argv[2], "--help", NULL}; /* argv[2] is the name */
                return commands[i].run(2, h);
            }
            /* argv[0] of the command is its name, as getopt expects */
            return finish(commands[i].run(argc - 1, argv + 1));
        }
    fprintf(stderr, "ptcal: unknown command '%s' (see ptcal --help)\n", name);
    return 2;
}
