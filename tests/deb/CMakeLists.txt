# The Debian package: built (cpack -G DEB, what `make deb` runs), lintian,
# installed on this system with apt-get, circdiag analyze and the sim circle
# test from the installed files only, purged (tests/deb/test_deb.py). It
# installs the realtime modules into LinuxCNC's module folder and runs
# LinuxCNC: RESOURCE_LOCK hal. Needs root (skipped otherwise).
add_test(NAME deb_package
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_deb.py --build ${CMAKE_BINARY_DIR})
set_tests_properties(deb_package PROPERTIES TIMEOUT 900 RESOURCE_LOCK hal RUN_SERIAL TRUE LABELS "deb;linuxcnc" SKIP_RETURN_CODE 77)
