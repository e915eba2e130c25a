file(GLOB CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
add_executable(circdiag ${CLI_SOURCES})
target_link_libraries(circdiag PRIVATE circdiag_algo)
install(TARGETS circdiag RUNTIME DESTINATION bin)
