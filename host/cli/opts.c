/* SPDX-License-Identifier: MIT */
/* Option parsing over getopt_long: see opts.h. */
#define _GNU_SOURCE /* getopt_long's argument permutation is GNU's */
#include "opts.h"

#include <stdio.h>
#include <string.h>

void cli_opts_init(cli_opts *it, const char *cmd, int argc, char **argv, const struct option *table)
{
    it->cmd = cmd;
    it->argc = argc;
    it->argv = argv;
    it->table = table;
    it->name[0] = 0;
    it->pos = NULL;
    it->npos = 0;
    optind = 0; /* glibc: 0 re-initialises the whole scan, for every command */
    opterr = 0; /* our messages, with the command's name */
}

/* The option word as the user wrote it, without "=value". */
static void offender(const cli_opts *it, char *out, size_t cap)
{
    const int k = optind - 1;
    const char *w = k >= 1 && k < it->argc ? it->argv[k] : "?";
    snprintf(out, cap, "%.*s", (int)strcspn(w, "="), w);
}

int cli_opts_next(cli_opts *it, const char **name, const char **value)
{
    int index = -1;
    /* ':' first: a missing argument is ':' rather than '?' */
    const int c = getopt_long(it->argc, it->argv, ":h", it->table, &index);
    if (c == -1) {
        it->pos = it->argv + optind;
        it->npos = it->argc - optind;
        return 0;
    }
    char word[80];
    if (c == 'h') {
        snprintf(it->name, sizeof it->name, "--help");
        *name = it->name;
        *value = NULL;
        return 1;
    }
    if (c == 0 && index >= 0) {
        snprintf(it->name, sizeof it->name, "--%s", it->table[index].name);
        *name = it->name;
        *value = optarg;
        return 1;
    }
    offender(it, word, sizeof word);
    if (c == ':') {
        fprintf(stderr, "ptcal: %s: option '%s' needs a value\n", it->cmd, word);
    } else if (strncmp(word, "--", 2) != 0) {
        fprintf(stderr, "ptcal: %s: unknown option '-%c' (see ptcal %s --help)\n", it->cmd, optopt ? optopt : '?',
                it->cmd);
    } else {
        const struct option *hit = NULL;
        int n = 0;
        for (const struct option *o = it->table; o->name; o++)
            if (!strncmp(o->name, word + 2, strlen(word + 2))) {
                n++;
                hit = o;
                if (!strcmp(o->name, word + 2)) { /* an exact name is never ambiguous */
                    n = 1;
                    break;
                }
            }
        if (n == 1 && hit->has_arg == no_argument)
            fprintf(stderr, "ptcal: %s: option '--%s' takes no value\n", it->cmd, hit->name);
        else if (n > 1)
            fprintf(stderr, "ptcal: %s: option '%s' is ambiguous (see ptcal %s --help)\n", it->cmd, word, it->cmd);
        else
            fprintf(stderr, "ptcal: %s: unknown option '%s' (see ptcal %s --help)\n", it->cmd, word, it->cmd);
    }
    return -1;
}

const struct option *cli_opts_find(const struct option *table, const char *key)
{
    for (const struct option *o = table; o->name; o++)
        if (!strcmp(o->name, key))
            return o;
    return NULL;
}
