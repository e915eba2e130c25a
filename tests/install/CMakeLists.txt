# The install as a controller gets it: `cmake --install` into a DESTDIR, then
# the installed INI snippets read with LinuxCNC's own INI parser.
add_test(NAME install_snippets
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_install.py
          --build ${CMAKE_BINARY_DIR} --source ${CMAKE_SOURCE_DIR})
set_tests_properties(install_snippets PROPERTIES TIMEOUT 300 LABELS install)
