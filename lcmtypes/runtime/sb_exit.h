/*
 * sb_exit.h - the exit statuses every program of the project returns (beamgen, beamctl, beamsim,
 * beamlog, beamrec, beambridge): one meaning per number, so that a script or a service manager can
 * tell a refusal from a crash whichever program it ran. A stop by signal n exits 128 + n.
 */
#ifndef SMARTBEAM_SB_EXIT_H
#define SMARTBEAM_SB_EXIT_H

enum sb_exit {
  SB_EXIT_OK = 0,      /* done: the run finished, or a clean stop (SIGTERM, --duration) */
  SB_EXIT_REFUSED = 1, /* refused to start, or refused its input: a bad file, table or value (named) */
  SB_EXIT_USAGE = 2,   /* a malformed command line */
  SB_EXIT_RUNTIME = 3  /* failed while running: the bus, a thread, the disk, a lost segment (named) */
};

#endif /* SMARTBEAM_SB_EXIT_H */
