/*
 * replay_main.c - runs a libFuzzer harness without libFuzzer: LLVMFuzzerTestOneInput on every
 * file given, or on every file of every directory given (sorted, hidden files skipped), each
 * read into a buffer of exactly its size. A file named "ok-*" must be accepted by the harness
 * (fuzz_verdict 1), "bad-*" rejected (0); others only must not crash.
 * Exit status: 0 all as expected, 1 an expectation failed or nothing to run, 2 unreadable input.
 */
#define _GNU_SOURCE
#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "fuzz_common.h"

static int runs, must_accept, must_reject, failures;

static int run_file(const char *path) {
  FILE *f = fopen(path, "rb");
  if (!f) {
    perror(path);
    return -1;
  }
  struct stat st;
  if (fstat(fileno(f), &st) != 0) {
    perror(path);
    fclose(f);
    return -1;
  }
  const size_t size = (size_t)st.st_size;
  uint8_t *buf = malloc(size ? size : 1);
  if (!buf || fread(buf, 1, size, f) != size) {
    fprintf(stderr, "%s: read failed\n", path);
    free(buf);
    fclose(f);
    return -1;
  }
  fclose(f);
  fuzz_verdict = -1;
  (void)LLVMFuzzerTestOneInput(buf, size);
  free(buf);
  runs++;
  const char *base = strrchr(path, '/');
  base = base ? base + 1 : path;
  if (!strncmp(base, "ok-", 3)) {
    must_accept++;
    if (fuzz_verdict != 1) {
      fprintf(stderr, "FAIL %s: must be accepted, verdict %d\n", path, fuzz_verdict);
      failures++;
    }
  } else if (!strncmp(base, "bad-", 4)) {
    must_reject++;
    if (fuzz_verdict != 0) {
      fprintf(stderr, "FAIL %s: must be rejected, verdict %d\n", path, fuzz_verdict);
      failures++;
    }
  }
  return 0;
}

static int skip_hidden(const struct dirent *e) { return e->d_name[0] != '.'; }

int main(int argc, char **argv) {
  if (argc < 2) {
    fprintf(stderr, "usage: %s CORPUS_DIR_OR_FILE...\n", argv[0]);
    return 2;
  }
  for (int i = 1; i < argc; ++i) {
    struct stat st;
    if (stat(argv[i], &st) != 0) {
      perror(argv[i]);
      return 2;
    }
    if (!S_ISDIR(st.st_mode)) {
      if (run_file(argv[i]) != 0) return 2;
      continue;
    }
    struct dirent **list;
    const int n = scandir(argv[i], &list, skip_hidden, alphasort);
    if (n < 0) {
      perror(argv[i]);
      return 2;
    }
    for (int k = 0; k < n; ++k) {
      char path[4096];
      snprintf(path, sizeof path, "%s/%s", argv[i], list[k]->d_name);
      struct stat fs;
      if (stat(path, &fs) == 0 && S_ISREG(fs.st_mode) && run_file(path) != 0) return 2;
      free(list[k]);
    }
    free(list);
  }
  printf("replay: %d inputs, %d must be accepted, %d must be rejected: %d failure(s)\n", runs, must_accept,
         must_reject, failures);
  if (runs == 0) fprintf(stderr, "replay: no input\n");
  return failures || runs == 0 ? 1 : 0;
}
