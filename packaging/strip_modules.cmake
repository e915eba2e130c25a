# CPack pre-build script (CPACK_PRE_BUILD_SCRIPTS): strip the realtime
# modules that halcompile built (installed with install(FILES), which
# CPACK_STRIP_FILES leaves alone), as Debian policy wants for a package.
file(GLOB_RECURSE modules "${CPACK_TEMPORARY_INSTALL_DIRECTORY}/*/lib/linuxcnc/modules/*.so")
foreach(m ${modules})
  execute_process(COMMAND strip --strip-unneeded --remove-section=.comment --remove-section=.note "${m}"
                  RESULT_VARIABLE rc)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "strip ${m} failed")
  endif()
endforeach()
