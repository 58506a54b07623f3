# Plant tests. Models are made by beamgen at test time (fixture plant_model), so the tests always
# see what the current generator writes:
#   model           the shipped configuration (latch_periods 1: each command latched a period
#                   after the boundary that follows its data)
#   model_latch0    the same latched at the boundary that follows its data (latch_periods 0): the
#                   protocol the bus tests were written for, kept beside the default one
#   model_undamped  Rayleigh alpha = beta = 0 (energy conservation)
#   model_nofull    full matrices not written (only the reduced model is available)
#   model_sparse    sparse eigensolver: full matrices but no full.zoh
#   model_siso      SISO structure (m = p = 1), from the paper's configuration
# model_undamped, model_siso and paper/ are written with --allow-unverified: they test the
# simulator and the loader, not a deployment (no design keeps the undamped full-order beam's loop below the radius limit, and
# one sensor does not observe the shipped beam's 6 modes: tools/config/beam-paper.toml, as in
# tests/controller).
set(PLANT_MODELS ${CMAKE_CURRENT_BINARY_DIR})
add_test(NAME plant.model COMMAND $<TARGET_FILE:beamgen> --out ${PLANT_MODELS}/model -q)
add_test(NAME plant.model_latch0 COMMAND $<TARGET_FILE:beamgen> --out ${PLANT_MODELS}/model_latch0 -q
         --set control.latch_periods=0)
add_test(NAME plant.model_undamped COMMAND $<TARGET_FILE:beamgen> --out ${PLANT_MODELS}/model_undamped -q
         --set damping.rayleigh_alpha=0 --set damping.rayleigh_beta=0 --allow-unverified)
add_test(NAME plant.model_nofull COMMAND $<TARGET_FILE:beamgen> --out ${PLANT_MODELS}/model_nofull -q
         --set model.full_matrices_max_dof=10)
add_test(NAME plant.model_sparse COMMAND $<TARGET_FILE:beamgen> --out ${PLANT_MODELS}/model_sparse -q
         --set model.eigensolver=sparse)
add_test(NAME plant.model_siso COMMAND $<TARGET_FILE:beamgen> --out ${PLANT_MODELS}/model_siso -q
         --config ${PROJECT_SOURCE_DIR}/tools/config/beam-paper.toml --set control.structure=siso --allow-unverified)
# the loader's refusals are written against the paper's model (3 modes, tau 1 ms, N 10), with and
# without full matrices, in paper/
add_test(NAME plant.model_paper COMMAND $<TARGET_FILE:beamgen> --out ${PLANT_MODELS}/paper/model -q
         --config ${PROJECT_SOURCE_DIR}/tools/config/beam-paper.toml --allow-unverified)
add_test(NAME plant.model_paper_nofull COMMAND $<TARGET_FILE:beamgen> --out ${PLANT_MODELS}/paper/model_nofull -q
         --config ${PROJECT_SOURCE_DIR}/tools/config/beam-paper.toml --allow-unverified
         --set model.full_matrices_max_dof=10)
set_tests_properties(plant.model plant.model_latch0 plant.model_undamped plant.model_nofull plant.model_sparse plant.model_siso
                     plant.model_paper plant.model_paper_nofull PROPERTIES FIXTURES_SETUP plant_model)

add_subdirectory(sim)
add_subdirectory(beamsim)
