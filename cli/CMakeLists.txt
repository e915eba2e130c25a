file(GLOB CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
list(REMOVE_ITEM CLI_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/image_cli.cc)  # the image plug-in, below
# The verbs' arguments are read by CLI11 (libcli11-dev, header-only; cli/args.cc).
add_executable(circdiag ${CLI_SOURCES})
target_link_libraries(circdiag PRIVATE circdiag_algo circdiag_recognition circdiag_history CLI11::CLI11 ${CMAKE_DL_LIBS})
install(TARGETS circdiag RUNTIME DESTINATION bin)

# `circdiag image` (cli/image_plugin.h): the only part of the command line
# that links imgcodecs and ximgproc, opened by cmd_image() when that verb runs.
add_library(circdiag_image_verb MODULE image_cli.cc args.cc)
target_link_libraries(circdiag_image_verb PRIVATE circdiag_image circdiag_recognition circdiag_algo
                      opencv_imgcodecs opencv_imgproc CLI11::CLI11)
set_target_properties(circdiag_image_verb PROPERTIES PREFIX "lib" LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}
                      CXX_VISIBILITY_PRESET hidden)
target_link_options(circdiag_image_verb PRIVATE -Wl,--exclude-libs,ALL)
add_dependencies(circdiag circdiag_image_verb)
install(TARGETS circdiag_image_verb LIBRARY DESTINATION lib/circdiag)

# `make docs-effects`: the effect table of docs/hal-reference.md from the
# catalogue (`circdiag effects --markdown`); the test docs_effects_table
# (tests/docs/) fails when the checked-in table is stale.
add_custom_target(docs-effects
  COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/scripts/effects-doc --circdiag $<TARGET_FILE:circdiag>
  DEPENDS circdiag COMMENT "docs/hal-reference.md: the effect table from circdiag effects --markdown")
