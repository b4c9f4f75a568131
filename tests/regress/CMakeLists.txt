# The small closed-loop regression: generate, localise in short
# campaigns, compare with tests/baselines/small.json. Runs in CI.
add_test(NAME regress/small
         COMMAND alper regress --level small --work ${CMAKE_BINARY_DIR}/regress-small)
set_tests_properties(regress/small PROPERTIES TIMEOUT 1200 RUN_SERIAL TRUE)
