# Boost.Test unit tests: one executable per tests/unit/*.cc, run by CTest.
file(GLOB UNIT_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/unit/*.cc)
# Built with AddressSanitizer (make test-asan), test_no_alloc cannot run: it
# replaces malloc with glibc's own, and ASan's free() then meets blocks its
# malloc did not hand out. It runs in the normal build; here it is reported
# as skipped with the reason.
if(CMAKE_CXX_FLAGS MATCHES "-fsanitize=[^ ]*address")
  set(CIRCDIAG_ASAN ON)
endif()
foreach(src ${UNIT_TESTS})
  get_filename_component(name ${src} NAME_WE)
  if(CIRCDIAG_ASAN AND name STREQUAL "test_no_alloc")
    add_test(NAME ${name} COMMAND sh -c
      "echo 'test_no_alloc skipped: its malloc counter replaces the allocator AddressSanitizer needs; it runs in the normal build (make test)'; exit 77")
    set_tests_properties(${name} PROPERTIES SKIP_RETURN_CODE 77)
    continue()
  endif()
  # The collector's tests link circle_diag's parts (component/), built with LinuxCNC.
  if(name STREQUAL "test_collector" AND NOT TARGET circle_diag_core)
    continue()
  endif()
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE circdiag_algo circdiag_image opencv_imgcodecs Boost::unit_test_framework)
  if(name STREQUAL "test_collector")
    target_link_libraries(${name} PRIVATE circle_diag_core)
  endif()
  if(name STREQUAL "test_cli_args")  # compiles cli/args.cc
    target_link_libraries(${name} PRIVATE CLI11::CLI11)
  endif()
  target_compile_definitions(${name} PRIVATE BOOST_TEST_DYN_LINK
    CIRCDIAG_BINARY="$<TARGET_FILE:circdiag>" CIRCDIAG_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  add_dependencies(${name} circdiag)
  add_test(NAME ${name} COMMAND ${name} --log_level=message)
  # 200 simulated machines' series (docs/series.md, "Calibration"): label long, left out of
  # `make test-asan`; the series' code runs there in test_series
  if(name STREQUAL "test_series_calibration")
    set_tests_properties(${name} PROPERTIES LABELS long)
  endif()
endforeach()

# Tests of other parts (LinuxCNC end to end, panels) add themselves here.
file(GLOB TEST_SUBDIRS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*/CMakeLists.txt)
foreach(f ${TEST_SUBDIRS})
  get_filename_component(d ${f} DIRECTORY)
  add_subdirectory(${d})
endforeach()
