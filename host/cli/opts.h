/* SPDX-License-Identifier: MIT */
/*
 * The commands' option parsing, over getopt_long (host code): --opt value,
 * --opt=value, unique abbreviations, -h, and -- ending the options.  Each
 * command declares its options once, as a getopt_long table whose val is 0;
 * the same table names the keys of a --config file.
 *
 *   cli_opts it;
 *   cli_opts_init(&it, "align", argc, argv, align_options);
 *   const char *name, *value;
 *   while ((r = cli_opts_next(&it, &name, &value)) > 0)
 *       ... name is "--levels" (the full name, also when abbreviated or
 *       given as -h: "--help"), value its argument or NULL ...
 *   if (r < 0) return 2;          (the usage error is printed)
 *   positionals: it.pos[0 .. it.npos)
 *
 * argv[0] is the command's name (as getopt expects).  A usage error is one
 * line on stderr: "ptcal CMD: unknown option '--x' (see ptcal CMD --help)"
 * or "ptcal CMD: option '--x' needs a value" or "takes no value".
 */
#ifndef PTCAL_HOST_OPTS_H
#define PTCAL_HOST_OPTS_H

#include <getopt.h>

typedef struct cli_opts {
    const char *cmd;
    int argc;
    char **argv;
    const struct option *table;
    char name[64];
    char **pos; /* the positional arguments, after the last _next */
    int npos;
} cli_opts;

void cli_opts_init(cli_opts *it, const char *cmd, int argc, char **argv, const struct option *table);
/* 1 with the next option, 0 at the end (it.pos set), -1 after a usage error. */
int cli_opts_next(cli_opts *it, const char **name, const char **value);

/* The table's entry for a config key (the long name without dashes), or
 * NULL. */
const struct option *cli_opts_find(const struct option *table, const char *key);

#endif
