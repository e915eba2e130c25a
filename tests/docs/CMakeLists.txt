# docs_effects_table: the effect table and the effect-pin paragraph checked into docs/hal-reference.md are
# the one the built catalogue prints (scripts/effects-doc --check; fails
# when an effect file changed and `make docs-effects` was not run).
add_test(NAME docs_effects_table
  COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/scripts/effects-doc --circdiag $<TARGET_FILE:circdiag> --check)
set_tests_properties(docs_effects_table PROPERTIES TIMEOUT 60)
