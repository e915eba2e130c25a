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
