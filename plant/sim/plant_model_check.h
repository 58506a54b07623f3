/*
 * plant_model_check - the invariants a model.json must satisfy before beamsim integrates it (the
 * loader, plant_model.c, calls it once every array is read): A = [0 I; -W -Cd] and the matching
 * B, C, E; the reduced exact ZOH against the closed-form modal exponential; when the file carries
 * the full model, M and K symmetric positive definite, the mode shapes M-orthonormal with
 * T' K T = diag(w^2), the full ZOH and the full modes. Each to PLANT_MODEL_RTOL; a failure names
 * the field, the entry and the deviation in the context's message.
 */
#ifndef SMARTBEAM_PLANT_MODEL_CHECK_H
#define SMARTBEAM_PLANT_MODEL_CHECK_H

#include "plant_model.h"
#include "sb_json.h"

/* 0, or -1 with the message in c. D is the file's feedthrough (must be zero). */
int plant_model_check(const sb_json_ctx_t *c, plant_model_t *md, const double *D);

#endif
