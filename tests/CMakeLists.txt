# Boost.Test unit tests: one executable per tests/unit/*.cc, run by CTest.
file(GLOB UNIT_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/unit/*.cc)
foreach(src ${UNIT_TESTS})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE circdiag_algo Boost::unit_test_framework)
  target_compile_definitions(${name} PRIVATE BOOST_TEST_DYN_LINK
    CIRCDIAG_BINARY="$<TARGET_FILE:circdiag>" CIRCDIAG_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  add_dependencies(${name} circdiag)
  add_test(NAME ${name} COMMAND ${name} --log_level=message)
endforeach()

# Tests of other parts (LinuxCNC end to end, panels) add themselves here.
file(GLOB TEST_SUBDIRS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*/CMakeLists.txt)
foreach(f ${TEST_SUBDIRS})
  get_filename_component(d ${f} DIRECTORY)
  add_subdirectory(${d})
endforeach()
