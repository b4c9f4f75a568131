# alper slurm: argument errors and job scripts without a cluster (slurm/errors),
# and the real thing on a private single-node Slurm started by
# scripts/slurm-local (slurm/cluster; skipped, exit 77, only where the
# daemons cannot start).
add_test(NAME slurm/errors
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/errors_test.sh $<TARGET_FILE:alper>
                 ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/test-data/tiny
                 ${CMAKE_BINARY_DIR}/test-data/slurm-errors)
set_tests_properties(slurm/errors PROPERTIES FIXTURES_REQUIRED tiny_dataset TIMEOUT 300)
add_test(NAME slurm/cluster
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cluster_test.sh $<TARGET_FILE:alper>
                 ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/test-data/tiny
                 ${CMAKE_BINARY_DIR}/test-data/slurm)
set_tests_properties(slurm/cluster PROPERTIES FIXTURES_REQUIRED tiny_dataset TIMEOUT 1200
                     SKIP_RETURN_CODE 77)
