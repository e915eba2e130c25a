# The fleet history (issue 17, docs/fleet.md): label `fleet`.
find_package(SQLite3 REQUIRED)  # the tests count rows themselves
file(GLOB FLEET_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cc)
foreach(src ${FLEET_TESTS})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE circdiag_history circdiag_algo SQLite::SQLite3 Boost::unit_test_framework)
  target_compile_definitions(${name} PRIVATE BOOST_TEST_DYN_LINK CIRCDIAG_BINARY="$<TARGET_FILE:circdiag>")
  add_dependencies(${name} circdiag)
  add_test(NAME ${name} COMMAND ${name} --log_level=message)
  set_tests_properties(${name} PROPERTIES LABELS fleet)
endforeach()
