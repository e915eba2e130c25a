cmake_minimum_required(VERSION 3.16)
project(circdiag VERSION 0.1 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()
set(CMAKE_CXX_FLAGS_RELWITHDEBINFO "-O2 -g -DNDEBUG")
add_compile_options(-Wall -Wextra)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs ml ximgproc)
find_package(Boost REQUIRED COMPONENTS unit_test_framework)
find_package(CLI11 CONFIG REQUIRED)  # the verbs' arguments (cli/args.cc)

enable_testing()
add_subdirectory(algo)
add_subdirectory(history)
add_subdirectory(cli)

find_path(HAL_INCLUDE_DIR hal.h PATHS /usr/include/linuxcnc)
find_library(HAL_LIBRARY linuxcnchal)
if(HAL_INCLUDE_DIR AND HAL_LIBRARY AND EXISTS ${CMAKE_SOURCE_DIR}/component/CMakeLists.txt)
  add_subdirectory(component)
else()
  message(WARNING "LinuxCNC HAL headers or component/ not found: the HAL components are not built")
endif()

add_subdirectory(tests)
if(EXISTS ${CMAKE_SOURCE_DIR}/bench/CMakeLists.txt)
  add_subdirectory(bench)
endif()

# The trained recognition models (circdiag train --out models).
install(DIRECTORY ${CMAKE_SOURCE_DIR}/models/ DESTINATION share/circdiag/models
        FILES_MATCHING PATTERN "recognition-*.yml")

# HAL files, the circle-test G-code and the panels (see docs/linuxcnc.md, docs/panel.md).
install(DIRECTORY ${CMAKE_SOURCE_DIR}/hal/ DESTINATION share/circdiag/hal USE_SOURCE_PERMISSIONS
        PATTERN "*.ini-snippet" EXCLUDE)
install(DIRECTORY ${CMAKE_SOURCE_DIR}/nc/ DESTINATION share/circdiag/nc)
install(DIRECTORY ${CMAKE_SOURCE_DIR}/ui-panel/ DESTINATION share/circdiag/ui-panel USE_SOURCE_PERMISSIONS
        PATTERN "__pycache__" EXCLUDE PATTERN "INTEGRATION-NOTES.md" EXCLUDE PATTERN "*.ini-snippet" EXCLUDE)
# The INI snippets name the folders the install really uses: written at
# install time, so `cmake --install --prefix P` (make install PREFIX=P) gets P.
set(CIRCDIAG_SNIPPETS hal/circdiag.ini-snippet ui-panel/axis/axis.ini-snippet ui-panel/qtdragon/qtdragon.ini-snippet
    ui-panel/gmoccapy/gmoccapy.ini-snippet ui-panel/probe_basic/probe_basic.ini-snippet)
foreach(snippet ${CIRCDIAG_SNIPPETS})
  get_filename_component(snippet_dir ${snippet} DIRECTORY)
  install(CODE "
    set(CIRCDIAG_SHARE \"\${CMAKE_INSTALL_PREFIX}/share/circdiag\")
    set(CIRCDIAG_BIN \"\${CMAKE_INSTALL_PREFIX}/bin\")
    set(dest \"\$ENV{DESTDIR}\${CMAKE_INSTALL_PREFIX}/share/circdiag/${snippet}\")
    message(STATUS \"Installing: \${dest}\")
    configure_file(\"${CMAKE_SOURCE_DIR}/${snippet}\" \"\${dest}\" @ONLY)")
endforeach()
install(FILES ${CMAKE_SOURCE_DIR}/README.md DESTINATION share/doc/circdiag)
# manual pages, copyright, changelog; the Debian package (make deb)
if(EXISTS ${CMAKE_SOURCE_DIR}/packaging/CMakeLists.txt)  # (not in the effect drill's scratch tree)
  add_subdirectory(packaging)
endif()
install(DIRECTORY ${CMAKE_SOURCE_DIR}/docs/ DESTINATION share/doc/circdiag)
