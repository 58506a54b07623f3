/*
 * fuzz_common.h - what every harness of tests/fuzz shares.
 *
 * Each harness defines LLVMFuzzerTestOneInput. Built with -DSMARTBEAM_FUZZ=ON (clang), libFuzzer
 * drives it; otherwise replay_main.c runs it on every file of its seed corpus
 * (tests/fuzz/corpus/<harness>/) and checks the harness's verdict against the file name:
 * "ok-*" inputs must be accepted, "bad-*" inputs rejected, any other (found by the fuzzer) only
 * must not crash.
 */
#ifndef SMARTBEAM_FUZZ_COMMON_H
#define SMARTBEAM_FUZZ_COMMON_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

/* Verdict on the last input, set by the harness: 1 accepted, 0 rejected, -1 not decided. */
extern int fuzz_verdict;

/* Stops the run (a crash for libFuzzer) when an invariant of the code under test does not hold. */
#define FUZZ_CHECK(cond)                                                                   \
  do {                                                                                     \
    if (!(cond)) fuzz_fail(__FILE__, __LINE__, #cond);                                     \
  } while (0)
void fuzz_fail(const char *file, int line, const char *what) __attribute__((noreturn));

#ifdef __cplusplus
}
#endif

#endif /* SMARTBEAM_FUZZ_COMMON_H */
