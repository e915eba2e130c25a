add_executable(circdiag_bench bench_analysis.cc)
target_link_libraries(circdiag_bench PRIVATE circdiag_algo circdiag_image)
# The whole `circdiag analyze` process is timed too (issue 14 §4).
target_compile_definitions(circdiag_bench PRIVATE CIRCDIAG_BINARY="$<TARGET_FILE:circdiag>")
add_dependencies(circdiag_bench circdiag)

# The fleet history at plant scale (scripts/bench starts a PostgreSQL for it).
add_executable(circdiag_bench_history bench_history.cc)
target_link_libraries(circdiag_bench_history PRIVATE circdiag_history)

# 200 x 500 results through a real mosquitto into PostgreSQL (scripts/bench starts both).
add_executable(circdiag_bench_broker bench_broker.cc)
target_link_libraries(circdiag_bench_broker PRIVATE circdiag_history)
target_compile_definitions(circdiag_bench_broker PRIVATE CIRCDIAG_BINARY="$<TARGET_FILE:circdiag>")
add_dependencies(circdiag_bench_broker circdiag)
