# The installed package, used by a project outside the tree.
add_test(NAME package/consumer
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/consumer_test.sh ${CMAKE_BINARY_DIR} ${CMAKE_SOURCE_DIR}
                 ${CMAKE_BINARY_DIR}/test-data/package)
set_tests_properties(package/consumer PROPERTIES TIMEOUT 600)
