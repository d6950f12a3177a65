# The CLI only: one subcommand table (main_table.cc) and thin RunX functions
# that parse, validate, call a library and map errors to exit codes.
file(GLOB APP_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
list(REMOVE_ITEM APP_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/main.cc)
geoalign_library(app
  SOURCES ${APP_SOURCES}
  DEPS core reconstruct render register georef locate merge synth pipeline
  PUBLIC_LIBS CLI11::CLI11)
target_compile_definitions(geoalign_app PRIVATE GEOALIGN_VERSION="${PROJECT_VERSION}")

add_executable(geoalign main.cc)
target_link_libraries(geoalign PRIVATE geoalign_app)
target_compile_options(geoalign PRIVATE ${GEOALIGN_WARNINGS})
set_target_properties(geoalign PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
