file(GLOB ALGO_SOURCES CONFIGURE_DEPENDS
  ${CMAKE_CURRENT_SOURCE_DIR}/*.cc
  ${CMAKE_CURRENT_SOURCE_DIR}/effects/*.cc)
add_library(circdiag_algo STATIC ${ALGO_SOURCES})
target_include_directories(circdiag_algo PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${OpenCV_INCLUDE_DIRS})
find_package(Threads REQUIRED)
find_package(ZLIB REQUIRED)  # the plots' PNG encoder (algo/png.cc)
# Only the OpenCV modules each part uses (issue 14 §4): the core (cv::Mat in
# png.h, the effects' DFT) and imgproc for the plots' drawing. imgcodecs and
# ximgproc pull in ~125 more shared libraries (GDAL, DICOM, codecs) that
# every process would load at start: only circdiag_image links them.
# nlohmann-json reads JSON (algo/json_read.cc: result files for compensate
# and the fleet history); header-only, so PRIVATE.
find_package(nlohmann_json 3.2 REQUIRED)
target_link_libraries(circdiag_algo PUBLIC Eigen3::Eigen opencv_core Threads::Threads
                      PRIVATE opencv_imgproc ZLIB::ZLIB nlohmann_json::nlohmann_json)
set_target_properties(circdiag_algo PROPERTIES POSITION_INDEPENDENT_CODE ON)
# circdiag compensate re-reads the INI it writes with LinuxCNC's own parser
# (algo/compensation_ini_check.cc), and circle_diag and `analyze --ini` read
# [CIRCDIAG] with it (algo/linuxcnc_ini.cc), when liblinuxcncini is installed.
find_library(LINUXCNCINI_LIBRARY linuxcncini)
find_path(LINUXCNCINI_INCLUDE_DIR inifile.hh PATHS /usr/include/linuxcnc NO_DEFAULT_PATH)
if(LINUXCNCINI_LIBRARY AND LINUXCNCINI_INCLUDE_DIR)
  set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/compensation_ini_check.cc
    ${CMAKE_CURRENT_SOURCE_DIR}/linuxcnc_ini.cc PROPERTIES
    COMPILE_OPTIONS "-isystem${LINUXCNCINI_INCLUDE_DIR}" COMPILE_DEFINITIONS CIRCDIAG_HAVE_LINUXCNCINI=1)
  target_link_libraries(circdiag_algo PUBLIC ${LINUXCNCINI_LIBRARY})
else()
  message(STATUS "liblinuxcncini not found: compensate checks its INI with circdiag's own reader")
endif()

# The paper's graphic recognition from the samples (features, SVM, RBF
# network, training): core and ml. analyze() calls recognize(), so the two
# static libraries name each other; whoever links one links both.
file(GLOB RECOGNITION_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/recognition/*.cc)
list(REMOVE_ITEM RECOGNITION_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/recognition/image.cc)
add_library(circdiag_recognition STATIC ${RECOGNITION_SOURCES})
target_link_libraries(circdiag_recognition PUBLIC circdiag_algo opencv_core opencv_ml)
set_target_properties(circdiag_recognition PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_link_libraries(circdiag_algo PRIVATE circdiag_recognition)

# Pictures (recognition/image.cc: render, decode, skeletonise): the only
# user of imgcodecs and ximgproc. Linked by `circdiag image`'s plug-in
# (cli/), the image tests, the fuzzers and the bench, never by the analyser.
add_library(circdiag_image STATIC ${CMAKE_CURRENT_SOURCE_DIR}/recognition/image.cc)
target_link_libraries(circdiag_image PUBLIC circdiag_recognition opencv_core
                      PRIVATE opencv_imgproc opencv_imgcodecs opencv_ximgproc)
set_target_properties(circdiag_image PROPERTIES POSITION_INDEPENDENT_CODE ON)
# The build tree's models/ as an absolute path (recognize.cc's __FILE__
# fallback is relative under ccache's base_dir, and then not found).
target_compile_definitions(circdiag_recognition PRIVATE CIRCDIAG_SOURCE_MODELS="${PROJECT_SOURCE_DIR}/models")
