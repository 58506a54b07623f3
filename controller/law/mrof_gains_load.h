/*
 * mrof_gains_load.h - loads and validates a gain table written by tools/beamgen (gains.json).
 *
 * Not real-time: it allocates (jansson, a temporary table) and reads files. Call it once before
 * the control loop, then hand the table to mrof_law_init.
 *
 * What is checked, in this order (the first problem found is reported):
 *   (a file) it is a regular file (or a symbolic link to one) of at most MROF_GAINS_MAX_BYTES:
 *   a FIFO, device, socket or directory is refused by kind without reading it (sb_file.h);
 *   JSON syntax (jansson; duplicate keys are refused, NaN / Infinity literals and numbers that
 *   overflow a double such as 1e999 are syntax errors), the top level is an object,
 *   "format" == MROF_GAINS_FORMAT, "version" == MROF_GAINS_VERSION, "model_sha256",
 *   "config_sha256" and "gains_sha256" are 64 hex digits, model_sha256 equals the expected hash when one is given,
 *   "structure" is "mimo" or "siso", "dims" {n, m, p, N, Np} are integers within the maxima of
 *   mrof_gains.h with Np == N*p and the top-level "N" equal to dims.N, "actuators" / "sensors"
 *   are arrays of m / p strings shorter than MROF_NAME_MAX, every matrix is a nested array of
 *   exactly the declared shape and every vector has m entries, every entry is a number (integer
 *   or real) and finite, the integers ("observability_index", "n_star") are JSON integers,
 *   "rearm" is a boolean, "voltage_limit_v" is a number or null (null = no limit, stored as
 *   INFINITY); then everything mrof_gains_check verifies (n_star >= 1, delta >= 0,
 *   P Gamma_tau PGamma_inv == I to MROF_PGAMMA_TOL, ...); last the optional "verification" object
 *   (into out->verification; absent: verification.present = false): "verified" a boolean and,
 *   when true, "passed" / "deployable" booleans, "max_radius" a finite number > 0,
 *   "worst_radius" a number >= 0 or null (stored as INFINITY), "worst_case" a string, "cases" an
 *   array of objects with a string "name" and a "radius"; passed or deployable with
 *   worst_radius > max_radius is refused as contradictory; last "gains_sha256" equals the
 *   table's own hash (mrof_gains_hash, kept in out->gains_sha256): a table edited after beamgen
 *   wrote it is refused even when every value passes the checks above. The loader does not decide whether a
 *   table that failed its verification (or has none) may run: that is the caller's policy
 *   (beamctl: refused unless --allow-unverified). Fields not listed in mrof_gains_t (units,
 *   poles, notes, the rest of "verification") are ignored.
 *
 * Messages are one line and start with the file (or buffer) name, then the field, then the
 * problem with expected vs got, e.g.
 *   "gains.json: F_y: expected 2x20 matrix, row 1 has 19 entries"
 *   "gains.json: version: expected 1, got 2"
 *   "gains.json: missing field \"S_u\""
 *   "gains.json: not a regular file (a FIFO): refusing to read it"
 */
#ifndef SMARTBEAM_MROF_GAINS_LOAD_H
#define SMARTBEAM_MROF_GAINS_LOAD_H

#include <stddef.h>

#include "mrof_gains.h"

#ifdef __cplusplus
extern "C" {
#endif

/*
 * Loads the gain table in the file at path.
 * path                   file to read (borrowed); also names the file in messages.
 * expected_model_sha256  hex digest the table's model_sha256 must equal (case-insensitive), or
 *                        NULL to accept any model.
 * out                    caller-owned destination; written only on success (on failure it is
 *                        left exactly as it was, so a running table is never half-replaced).
 * err, errlen            caller buffer for the message (may be NULL when errlen is 0); always
 *                        NUL-terminated when errlen > 0, truncated to fit.
 * Returns 0 on success, -1 on any problem (message in err). Allocates temporarily and frees
 * everything before returning. Thread-safe (no global state).
 */
int mrof_gains_load_file(const char *path, const char *expected_model_sha256, mrof_gains_t *out,
                         char *err, size_t errlen);

/*
 * gains_sha256 of a table (lower-case hex, 64 digits + NUL): the SHA-256 of the text
 *   "model_sha256:<the model hash in lower case>;structure:<mimo|siso>;dims:<n>,<m>,<p>,<N>;"
 *   "tau_s:<g>;delta_s:<g>;observability_index:<d>;n_star:<d>;rearm:<0|1>;voltage_limit_v:<g>;"
 * then each matrix as "NAME:<rows>x<cols>:" followed by "<g>," for every entry row by row and
 * ";", in the order Phi_tau Gamma_tau C0 D0 Ly Lu P PGamma_inv F_y F_u F_x S_y S_u, then the
 * vectors f0 f0_first zeta0 o0 delta_zeta delta_o as m x 1 matrices; <g> is printf's "%.17g"
 * (no voltage limit: "inf"), as beamgen prints it (tools/beamgen/output.cpp, gains_hash) and as
 * for model_sha256 (plant_model.h). It covers everything the law computes with and the model it
 * was made for; not config_sha256, the names, the verification verdict (beamctl's policy reads
 * that) or the informative members (poles, notes). Returns 0, or -1 if the digest could not be computed.
 */
int mrof_gains_hash(const mrof_gains_t *t, char hex[MROF_SHA256_HEX + 1]);

/*
 * As mrof_gains_load_file, from len bytes of JSON text in memory (need not be NUL-terminated).
 * name labels the text in messages (e.g. the file it came from); NULL gives "<buffer>".
 */
int mrof_gains_load_buffer(const char *text, size_t len, const char *name,
                           const char *expected_model_sha256, mrof_gains_t *out, char *err,
                           size_t errlen);

#ifdef __cplusplus
}
#endif

#endif /* SMARTBEAM_MROF_GAINS_LOAD_H */
