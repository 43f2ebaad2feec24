/* Subcommands of the ptcal CLI. */
#ifndef PTCAL_HOST_CMDS_H
#define PTCAL_HOST_CMDS_H

int cmd_align(int argc, char **argv);
int cmd_frames(int argc, char **argv);
int cmd_rig(int argc, char **argv);
int cmd_record(int argc, char **argv);

#endif
