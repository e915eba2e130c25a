file(GLOB ALGO_SOURCES CONFIGURE_DEPENDS
  ${CMAKE_CURRENT_SOURCE_DIR}/*.cc
  ${CMAKE_CURRENT_SOURCE_DIR}/effects/*.cc
  ${CMAKE_CURRENT_SOURCE_DIR}/recognition/*.cc)
add_library(circdiag_algo STATIC ${ALGO_SOURCES})
target_include_directories(circdiag_algo PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${OpenCV_INCLUDE_DIRS})
find_package(Threads REQUIRED)
find_package(ZLIB REQUIRED)  # the plots' PNG encoder (algo/png.cc)
target_link_libraries(circdiag_algo PUBLIC Eigen3::Eigen ${OpenCV_LIBS} Threads::Threads ZLIB::ZLIB)
set_target_properties(circdiag_algo PROPERTIES POSITION_INDEPENDENT_CODE ON)
# circdiag compensate re-reads the INI it writes with LinuxCNC's own parser
# (algo/compensation_ini_check.cc) when liblinuxcncini is installed.
find_library(LINUXCNCINI_LIBRARY linuxcncini)
find_path(LINUXCNCINI_INCLUDE_DIR inifile.hh PATHS /usr/include/linuxcnc NO_DEFAULT_PATH)
if(LINUXCNCINI_LIBRARY AND LINUXCNCINI_INCLUDE_DIR)
  set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/compensation_ini_check.cc PROPERTIES
    INCLUDE_DIRECTORIES ${LINUXCNCINI_INCLUDE_DIR} COMPILE_DEFINITIONS CIRCDIAG_HAVE_LINUXCNCINI=1)
  target_link_libraries(circdiag_algo PUBLIC ${LINUXCNCINI_LIBRARY})
else()
  message(STATUS "liblinuxcncini not found: compensate checks its INI with circdiag's own reader")
endif()
