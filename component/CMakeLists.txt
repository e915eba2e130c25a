# circdiag HAL components.
#  - circle_diag: the userspace analyser (C++17, links circdiag_algo and
#    liblinuxcnchal; only hal_adapter.cc includes hal.h).
#  - circle_capture, axis_error_sim: realtime modules (.comp, C) built by
#    `halcompile --compile` into this build folder (target circdiag_rt).
#    `make install` copies them into LinuxCNC's module folder
#    (CIRCDIAG_RTLIB_DIR, default /usr/lib/linuxcnc/modules, DESTDIR honoured);
#    `cmake --build build --target install-rt` does only that (as root).

# circle_diag in parts: configure (diag_config), the collector's state
# machine (collector), the per-test pipeline (test_pipeline) and the results
# store (results_store) are a library without HAL, which the unit tests
# (tests/unit/test_collector.cc) link; circle_diag.cc adds the publisher and
# hal_adapter.cc, the only file that includes hal.h. The INI is read with
# LinuxCNC's own IniFile (algo/linuxcnc_ini.h, liblinuxcncini).
find_package(Threads REQUIRED)
add_library(circle_diag_core STATIC diag_config.cc collector.cc test_pipeline.cc results_store.cc)
target_include_directories(circle_diag_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(circle_diag_core PUBLIC circdiag_algo circdiag_recognition circdiag_history Threads::Threads)

add_executable(circle_diag circle_diag.cc hal_adapter.cc)
target_include_directories(circle_diag PRIVATE ${HAL_INCLUDE_DIR})
target_compile_definitions(circle_diag PRIVATE ULAPI)
target_link_libraries(circle_diag PRIVATE circle_diag_core ${HAL_LIBRARY})
install(TARGETS circle_diag RUNTIME DESTINATION bin)

set(CIRCDIAG_RTLIB_DIR /usr/lib/linuxcnc/modules CACHE PATH "LinuxCNC realtime module folder")
find_program(HALCOMPILE halcompile)
if(HALCOMPILE)
  set(RT_MODULES)
  file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/rt)
  foreach(comp circle_capture axis_error_sim)
    set(src ${CMAKE_CURRENT_SOURCE_DIR}/${comp}.comp)
    set(out ${CMAKE_CURRENT_BINARY_DIR}/rt/${comp}.so)
    add_custom_command(OUTPUT ${out}
      COMMAND sh -c "${HALCOMPILE} --compile ${src} > ${comp}.log 2>&1 || { cat ${comp}.log; exit 1; }"
      WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/rt
      DEPENDS ${src}
      COMMENT "halcompile ${comp}.comp"
      VERBATIM)
    list(APPEND RT_MODULES ${out})
  endforeach()
  add_custom_target(circdiag_rt ALL DEPENDS ${RT_MODULES})
  install(FILES ${RT_MODULES} DESTINATION ${CIRCDIAG_RTLIB_DIR})
  add_custom_target(install-rt
    COMMAND ${CMAKE_COMMAND} -E copy ${RT_MODULES} ${CIRCDIAG_RTLIB_DIR}/
    DEPENDS circdiag_rt
    COMMENT "copying the realtime modules into ${CIRCDIAG_RTLIB_DIR}")
else()
  message(WARNING "halcompile not found: the realtime modules are not built")
endif()
