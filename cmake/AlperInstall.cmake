# The installable package: `cmake --install build --prefix P` puts the
# libraries, their headers (include/alper/<module>/), the alper program and
# the Python it runs (share/alper/) under P; a consumer finds them with
# find_package(alper) and links alper::core, alper::stereo, alper::cm,
# alper::dicor, alper::tpt, alper::localizers (the registry), alper::campaign.
include(CMakePackageConfigHelpers)

set(ALPER_LIBRARIES alper_core alper_stereo alper_localizers_common alper_cm alper_dicor alper_tpt
                    alper_localizers alper_campaign)
foreach(target ${ALPER_LIBRARIES})
  string(REPLACE "alper_" "" name ${target})
  set_target_properties(${target} PROPERTIES EXPORT_NAME ${name})
endforeach()
install(TARGETS ${ALPER_LIBRARIES} EXPORT alperTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
foreach(module core stereo localizers campaign)
  install(DIRECTORY ${module}/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/alper/${module}
          FILES_MATCHING PATTERN "*.h")
endforeach()
install(TARGETS alper RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# The generator, the plot scripts and the scene sets, found by the installed
# program beside itself (apps/util.cpp, SourceDir).
install(DIRECTORY generator scripts scenes DESTINATION ${CMAKE_INSTALL_DATADIR}/alper
        USE_SOURCE_PERMISSIONS PATTERN __pycache__ EXCLUDE)
install(EXPORT alperTargets NAMESPACE alper:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/alper)
configure_package_config_file(cmake/alperConfig.cmake.in ${CMAKE_BINARY_DIR}/alperConfig.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/alper)
write_basic_package_version_file(${CMAKE_BINARY_DIR}/alperConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_BINARY_DIR}/alperConfig.cmake ${CMAKE_BINARY_DIR}/alperConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/alper)
