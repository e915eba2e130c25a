# The fleet history (docs/fleet.md): results in SQLite (default) or PostgreSQL.
find_package(SQLite3 REQUIRED)
find_package(OpenSSL REQUIRED COMPONENTS Crypto)  # SHA-256, the results' content hash
find_package(eclipse-paho-mqtt-c REQUIRED)         # MQTT (history/mqtt.cc), with TLS
file(GLOB HISTORY_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
list(REMOVE_ITEM HISTORY_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/pg_store.cc)
add_library(circdiag_history STATIC ${HISTORY_SOURCES})
target_include_directories(circdiag_history PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(circdiag_history PUBLIC circdiag_algo PRIVATE SQLite::SQLite3 OpenSSL::Crypto
                      eclipse-paho-mqtt-c::paho-mqtt3cs)
set_target_properties(circdiag_history PROPERTIES POSITION_INDEPENDENT_CODE ON)
find_package(PostgreSQL)
if(PostgreSQL_FOUND AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/pg_store.cc)
  target_sources(circdiag_history PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/pg_store.cc)
  target_compile_definitions(circdiag_history PRIVATE CIRCDIAG_HAVE_LIBPQ=1)
  target_link_libraries(circdiag_history PRIVATE PostgreSQL::PostgreSQL)
else()
  message(STATUS "libpq not found: the history has no PostgreSQL backend")
endif()
