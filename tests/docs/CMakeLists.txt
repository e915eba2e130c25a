# docs_effects_table: the effect table and the effect-pin paragraph checked into docs/hal-reference.md are
# the one the built catalogue prints (scripts/effects-doc --check; fails
# when an effect file changed and `make docs-effects` was not run).
add_test(NAME docs_effects_table
  COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/scripts/effects-doc --circdiag $<TARGET_FILE:circdiag> --check)
set_tests_properties(docs_effects_table PROPERTIES TIMEOUT 60)
# hal_lathe_file: the shipped hal/circdiag_lathe.hal is circdiag.hal without Y, with circdiag_z.hal's Z and
# G7's net (scripts/lathe-hal --check; fails when circdiag.hal changed and `make lathe-hal` was not run).
add_test(NAME hal_lathe_file COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/scripts/lathe-hal --check)
set_tests_properties(hal_lathe_file PROPERTIES TIMEOUT 30)
