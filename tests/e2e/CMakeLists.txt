# End-to-end tests on the real LinuxCNC: one HAL at a time (RESOURCE_LOCK hal;
# hal/sim/run-circle-test also holds /tmp/circdiag-hal.lock). Each starts the
# simulated machine, so they need LinuxCNC installed and run as root or as a
# user who can write /usr/lib/linuxcnc/modules (or with the modules
# installed). About 25-40 s each.
if(NOT TARGET circle_diag)
  return()
endif()
find_program(LINUXCNC_BIN linuxcnc)
if(NOT LINUXCNC_BIN)
  message(WARNING "linuxcnc not found: the end-to-end tests are not added")
  return()
endif()
set(E2E ${CMAKE_CURRENT_SOURCE_DIR}/e2e.py)
set(E2E_CASES
  bad_input replay good_machine backlash_squareness servo_scale_backlash_y spike_cyclic spike_backlash
  motor_feedback bad_machine_gate fault_interrupted fault_overrun fault_killed
  comp_backlash_x comp_backlash_partial comp_backlash_y comp_scale comp_cyclic comp_servo)
# reliability (docs/reliability.md)
list(APPEND E2E_CASES kill_loop bad_config fault_hung bad_config_hal)
# safe motion of nc/circle_test.ngc (docs/linuxcnc.md)
list(APPEND E2E_CASES motion_refused motion_safe_path gcode_interp)
foreach(case ${E2E_CASES})
  add_test(NAME e2e_${case} COMMAND /usr/bin/python3 ${E2E} ${case} --build ${CMAKE_BINARY_DIR})
  set_tests_properties(e2e_${case} PROPERTIES RESOURCE_LOCK hal RUN_SERIAL TRUE TIMEOUT 600
    LABELS "e2e;linuxcnc")
endforeach()
# machine kinds (issue 21): inch, TWOPASS, stepper, a joint with BACKLASH, the
# gate's lifetime; the planes (issue 15: ZX arc on the mill and the lathe); a series (issue 16); label "machines" so they can be left out of a pass
foreach(case machine_inch machine_twopass machine_stepper machine_gantry joint_backlash_ini gate_lifetime stream_wait
             machine_planes machine_series)
  add_test(NAME e2e_${case} COMMAND /usr/bin/python3 ${E2E} ${case} --build ${CMAKE_BINARY_DIR})
  set_tests_properties(e2e_${case} PROPERTIES RESOURCE_LOCK hal RUN_SERIAL TRUE TIMEOUT 600
    LABELS "e2e;linuxcnc;machines")
endforeach()
# Long repeats of a path another case covers (label "long", left out of the
# sanitizer pass; `make test` runs them): the compensation cases beside
# comp_backlash_x (the same analyse-then-compensate path; compensate itself is
# unit-tested under the sanitizers), and the five LinuxCNC starts of
# bad_config_hal (each fault of diag_config is reached without HAL by
# test_collector).
set(E2E_LONG comp_backlash_partial comp_backlash_y comp_scale comp_cyclic comp_servo bad_config_hal)
foreach(case ${E2E_LONG})
  set_tests_properties(e2e_${case} PROPERTIES LABELS "e2e;linuxcnc;long")
endforeach()
# bad_input, replay, kill_loop and bad_config start no HAL
set_tests_properties(e2e_bad_input e2e_replay e2e_kill_loop e2e_bad_config PROPERTIES RESOURCE_LOCK "" RUN_SERIAL FALSE TIMEOUT 120)
# gcode_interp runs nc/circle_test.ngc through LinuxCNC's rs274 interpreter only (no HAL)
set_tests_properties(e2e_gcode_interp PROPERTIES RESOURCE_LOCK "" RUN_SERIAL FALSE TIMEOUT 120)
# run-circle-test --machine-ini takes every joint's BACKLASH/COMP_FILE (Z's too): the runner's own logic, no HAL (< 1 s)
add_test(NAME e2e_runner_machine_ini COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/runner_machine_ini.py
  --build ${CMAKE_BINARY_DIR})
set_tests_properties(e2e_runner_machine_ini PROPERTIES TIMEOUT 60 LABELS "e2e")
# the soak: 50 short circle tests in one LinuxCNC session (a few minutes)
add_test(NAME e2e_soak COMMAND /usr/bin/python3 ${E2E} soak --build ${CMAKE_BINARY_DIR})
set_tests_properties(e2e_soak PROPERTIES RESOURCE_LOCK hal RUN_SERIAL TRUE TIMEOUT 900 LABELS "e2e;linuxcnc;soak")
