# Panel tests (issue 5): Debian's Python with PyQt5 and numpy, offscreen Qt.
#  - panel_results_reader: the results-folder reader on broken folders (no Qt).
#  - panel_history_trend: the History tab's database trend (values, line, limit, crossing) without a GUI loop.
#  - panel_planes_series_view: a ZX arc and a series in the panel, offscreen.
#  - panel_run_logic: the Run test checks and the rs274 path preview without GUI or LinuxCNC.
#  - panel_probe_basic_loader: the Probe Basic tab's failure paths, offscreen.
#  - panel_probe_basic_tab: the real Probe Basic with the tab (test_gui_tab.py, below).
#    Screenshots go to tests/panel/artifacts/ in the build folder.
#  - panel_axis_tab: the real AXIS with the tab under Xvfb on the simulated machine
#    (only when hal/sim/run-circle-test and the HAL components are there; RESOURCE_LOCK hal).
set(PANEL_PYTHON /usr/bin/python3)
set(PANEL_ARTIFACTS ${CMAKE_CURRENT_BINARY_DIR}/artifacts)
if(TARGET circle_diag)
  set(PANEL_CIRCLE_DIAG --circle-diag $<TARGET_FILE:circle_diag>)
else()
  set(PANEL_CIRCLE_DIAG)
endif()

add_test(NAME panel_results_reader
  COMMAND ${PANEL_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_results_reader.py --circdiag $<TARGET_FILE:circdiag>)
set_tests_properties(panel_results_reader PROPERTIES TIMEOUT 60)

# The History tab's trend from the history database: real circdiag, offscreen Qt, no GUI loop.
add_test(NAME panel_history_trend
  COMMAND ${PANEL_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_history_trend.py --circdiag $<TARGET_FILE:circdiag>)
set_tests_properties(panel_history_trend PROPERTIES TIMEOUT 60 ENVIRONMENT "QT_QPA_PLATFORM=offscreen")

# a ZX arc and a 3-plane series in the panel, offscreen (no HAL): check boxes per plane from the
# catalogue, the arc drawn as an arc (pixels), the series view's joint values and inconsistencies
add_test(NAME panel_planes_series_view
  COMMAND ${PANEL_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_planes_series_view.py --circdiag $<TARGET_FILE:circdiag>)
set_tests_properties(panel_planes_series_view PROPERTIES TIMEOUT 60 ENVIRONMENT "QT_QPA_PLATFORM=offscreen")

add_test(NAME panel_run_logic
  COMMAND ${PANEL_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_run_logic.py)
set_tests_properties(panel_run_logic PROPERTIES TIMEOUT 60)

# the Probe Basic tab's failure paths (a copied tab without its package, an exception in UserTab()),
# offscreen; the tab itself is tested in the real Probe Basic below (panel_probe_basic_tab)
add_test(NAME panel_probe_basic_loader
  COMMAND ${PANEL_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_probe_basic_loader.py)
set_tests_properties(panel_probe_basic_loader PROPERTIES TIMEOUT 60)

if(TARGET circle_diag AND EXISTS ${CMAKE_SOURCE_DIR}/hal/sim/run-circle-test
   AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/test_axis_tab.py)
  add_test(NAME panel_axis_tab
    COMMAND ${PANEL_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_axis_tab.py --build ${CMAKE_BINARY_DIR}
            --artifacts ${PANEL_ARTIFACTS})
    # budget: HAL lock wait <= 200 s, LinuxCNC run <= 240 s, clean-up; the run itself is about a minute
  set_tests_properties(panel_axis_tab PROPERTIES TIMEOUT 600 RESOURCE_LOCK hal RUN_SERIAL TRUE LABELS "gui;linuxcnc")
endif()

# The real QtDragon and gmoccapy (LinuxCNC 2.9) with the tab, under Xvfb, on the
# simulated machine (hal/sim/gui_harness.py; about 30 s each once the HAL lock is taken).
if(TARGET circle_diag AND EXISTS ${CMAKE_SOURCE_DIR}/hal/sim/run-circle-test)
  # probe_basic: the real Probe Basic 0.6.8 from the vendored source (hal/sim/probe_basic_tree.py);
  # skipped (77) where that source is not on the machine
  foreach(gui qtdragon gmoccapy probe_basic)
    if(EXISTS ${CMAKE_SOURCE_DIR}/ui-panel/${gui}/${gui}.ini-snippet)
      add_test(NAME panel_${gui}_tab
        COMMAND ${PANEL_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_gui_tab.py ${gui} --build ${CMAKE_BINARY_DIR}
                --artifacts ${PANEL_ARTIFACTS})
      set_tests_properties(panel_${gui}_tab PROPERTIES TIMEOUT 600 RESOURCE_LOCK hal RUN_SERIAL TRUE LABELS "gui;linuxcnc"
                           SKIP_RETURN_CODE 77)
    endif()
  endforeach()
endif()
