# Fuzzing (docs/reliability.md). Each fuzz_<target>.cc defines the libFuzzer
# entry point LLVMFuzzerTestOneInput.
#  - Always: fuzz_replay_<target>, the entry point with a small main
#    (replay_main.cc) built by the normal compiler, and the CTest test
#    fuzz_regression_<target> feeding it every saved input of
#    corpus/<target>/ (seeds and the crashes the fuzzers found, fixed).
#  - With -DCIRCDIAG_FUZZ=ON (clang, see scripts/fuzz and `make fuzz`):
#    fuzz_<target>, the libFuzzer binary.
option(CIRCDIAG_FUZZ "Build the libFuzzer targets (needs clang)" OFF)
set(FUZZ_TARGETS trajectory effects models image compensate comp_result comp_ini comp_table cli_args)
# cli_args reaches the command line's argument parsing (cli/args.cc).
set(FUZZ_EXTRA_SOURCES_cli_args ${CMAKE_SOURCE_DIR}/cli/args.cc)
set(FUZZ_EXTRA_LIBS_cli_args CLI11::CLI11)
foreach(target ${FUZZ_TARGETS})
  set(src ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_${target}.cc)
  add_executable(fuzz_replay_${target} ${src} ${CMAKE_CURRENT_SOURCE_DIR}/replay_main.cc ${FUZZ_EXTRA_SOURCES_${target}})
  target_link_libraries(fuzz_replay_${target} PRIVATE circdiag_algo circdiag_image opencv_imgcodecs ${FUZZ_EXTRA_LIBS_${target}})
  target_include_directories(fuzz_replay_${target} PRIVATE ${CMAKE_SOURCE_DIR}/cli)
  target_compile_definitions(fuzz_replay_${target} PRIVATE CIRCDIAG_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  add_test(NAME fuzz_regression_${target}
    COMMAND fuzz_replay_${target} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${target})
  set_tests_properties(fuzz_regression_${target} PROPERTIES TIMEOUT 300 LABELS fuzz)
  if(CIRCDIAG_FUZZ)
    add_executable(fuzz_${target} ${src} ${FUZZ_EXTRA_SOURCES_${target}})
    target_link_libraries(fuzz_${target} PRIVATE circdiag_algo circdiag_image opencv_imgcodecs ${FUZZ_EXTRA_LIBS_${target}})
    target_include_directories(fuzz_${target} PRIVATE ${CMAKE_SOURCE_DIR}/cli)
    target_compile_definitions(fuzz_${target} PRIVATE CIRCDIAG_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
    target_compile_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
    target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
  endif()
endforeach()
