# The drill of issue 14 (test_effect_drill.py): a new effect as one file plus
# one line in all_effects.def, in a scratch copy of the source tree built in
# the build folder (ccache: registry.cc and the new file compile), appears in
# circdiag effects/fit, the JSON, the panel, and the sim runner refuses it
# by name; then circle_diag's HAL pin for it (plain halrun, a few seconds).
set(DRILL_WORK ${CMAKE_CURRENT_BINARY_DIR}/work)
add_test(NAME catalogue_drill
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_effect_drill.py --source ${CMAKE_SOURCE_DIR}
          --work ${DRILL_WORK} build)
set_tests_properties(catalogue_drill PROPERTIES TIMEOUT 900 FIXTURES_SETUP drill_tree LABELS drill)
if(TARGET circle_diag)
  add_test(NAME catalogue_drill_hal
    COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_effect_drill.py --source ${CMAKE_SOURCE_DIR}
            --work ${DRILL_WORK} hal)
  set_tests_properties(catalogue_drill_hal PROPERTIES TIMEOUT 300 FIXTURES_REQUIRED drill_tree
                       RESOURCE_LOCK hal RUN_SERIAL TRUE LABELS "linuxcnc;drill")
endif()
