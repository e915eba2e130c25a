# The fleet history (issue 17, docs/fleet.md): label `fleet`.
find_package(SQLite3 REQUIRED)  # the tests count rows themselves
find_package(PostgreSQL)        # libpq: test_history_postgresql makes its databases
find_program(PG_INITDB initdb PATHS /usr/lib/postgresql/15/bin /usr/lib/postgresql/16/bin NO_DEFAULT_PATH)
find_program(MOSQUITTO mosquitto PATHS /usr/sbin)
set(PG_STATE ${CMAKE_CURRENT_BINARY_DIR}/postgresql.env)
set(MQTT_STATE ${CMAKE_CURRENT_BINARY_DIR}/mosquitto.env)
file(GLOB FLEET_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cc)
foreach(src ${FLEET_TESTS})
  get_filename_component(name ${src} NAME_WE)
  if(name MATCHES "postgresql" AND NOT (PostgreSQL_FOUND AND PG_INITDB))
    message(STATUS "PostgreSQL server or libpq not found: ${name} is not built")
    continue()
  endif()
  if(name MATCHES "mqtt" AND NOT (MOSQUITTO AND TARGET circle_diag))
    message(STATUS "mosquitto or circle_diag (LinuxCNC headers) not found: ${name} is not built")
    continue()
  endif()
  if(name MATCHES "tls" AND NOT MOSQUITTO)
    message(STATUS "mosquitto not found: ${name} is not built")
    continue()
  endif()
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE circdiag_history circdiag_algo SQLite::SQLite3 Boost::unit_test_framework)
  target_compile_definitions(${name} PRIVATE BOOST_TEST_DYN_LINK CIRCDIAG_BINARY="$<TARGET_FILE:circdiag>")
  add_dependencies(${name} circdiag)
  add_test(NAME ${name} COMMAND ${name} --log_level=message)
  set_tests_properties(${name} PROPERTIES LABELS fleet)
  # the trend's statistics over 100 seeds (about 15 s, 93 s under the sanitizers): label long, left
  # out of `make test-asan`; algo/trend's code runs there in the history tests' trend queries
  if(name STREQUAL "test_trend_truth")
    set_tests_properties(${name} PROPERTIES LABELS "fleet;long")
  endif()
  if(name STREQUAL "test_history_series")  # a version-2 database file made by the circdiag before series
    target_compile_definitions(${name} PRIVATE HISTORY_V2_SQL="${CMAKE_CURRENT_SOURCE_DIR}/data/history-v2.sql")
  endif()
  if(name MATCHES "tls")  # its own broker (TLS and a password required), no fixture
    target_compile_definitions(${name} PRIVATE MQTT_FIXTURE="${CMAKE_CURRENT_SOURCE_DIR}/mqtt_fixture.py")
  endif()
  if(name MATCHES "postgresql")
    # One server for both tests; the MQTT test stops and starts it.
    target_link_libraries(${name} PRIVATE PostgreSQL::PostgreSQL)
    set_tests_properties(${name} PROPERTIES FIXTURES_REQUIRED postgresql RESOURCE_LOCK fleet_postgresql
                         ENVIRONMENT "CIRCDIAG_PG_STATE=${PG_STATE}")
  endif()
  if(name MATCHES "mqtt")
    target_compile_definitions(${name} PRIVATE CIRCLE_DIAG_BINARY="$<TARGET_FILE:circle_diag>"
      MQTT_FIXTURE="${CMAKE_CURRENT_SOURCE_DIR}/mqtt_fixture.py" PG_FIXTURE="${CMAKE_CURRENT_SOURCE_DIR}/pg_fixture.py")
    add_dependencies(${name} circle_diag)
    set_tests_properties(${name} PROPERTIES FIXTURES_REQUIRED "postgresql;mosquitto"
                         ENVIRONMENT "CIRCDIAG_PG_STATE=${PG_STATE};CIRCDIAG_MQTT_STATE=${MQTT_STATE}")
  endif()
endforeach()

# A real PostgreSQL cluster (tests/fleet/pg_fixture.py): initdb and pg_ctl as
# an unprivileged user in a folder under /tmp, a free loopback port,
# password authentication; stopped and removed after the tests that need it.
if(PostgreSQL_FOUND AND PG_INITDB)
  add_test(NAME fleet_postgresql_start COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/pg_fixture.py start ${PG_STATE})
  add_test(NAME fleet_postgresql_stop COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/pg_fixture.py stop ${PG_STATE})
  set_tests_properties(fleet_postgresql_start PROPERTIES FIXTURES_SETUP postgresql LABELS fleet)
  set_tests_properties(fleet_postgresql_stop PROPERTIES FIXTURES_CLEANUP postgresql LABELS fleet)
endif()

# A real mosquitto broker (tests/fleet/mqtt_fixture.py): a free loopback
# port, username and password required, persistence in a folder under /tmp.
if(MOSQUITTO)
  add_test(NAME fleet_mosquitto_start COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/mqtt_fixture.py start ${MQTT_STATE})
  add_test(NAME fleet_mosquitto_stop COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/mqtt_fixture.py stop ${MQTT_STATE})
  set_tests_properties(fleet_mosquitto_start PROPERTIES FIXTURES_SETUP mosquitto LABELS fleet)
  set_tests_properties(fleet_mosquitto_stop PROPERTIES FIXTURES_CLEANUP mosquitto LABELS fleet)
endif()
