# The CLI only: one subcommand table (main_table.cc) and thin RunX functions
# that parse, validate, call a library and map errors to exit codes.
file(GLOB APP_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
list(REMOVE_ITEM APP_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/main.cc ${CMAKE_CURRENT_SOURCE_DIR}/launch.cc)
geoalign_library(app
  SOURCES ${APP_SOURCES}
  DEPS core reconstruct render register georef locate merge synth pipeline
  PUBLIC_LIBS CLI11::CLI11)
target_compile_definitions(geoalign_app PRIVATE GEOALIGN_VERSION="${PROJECT_VERSION}")

# Two executables (docs/architecture.md, "Two executables"): the whole program,
# libexec/geoalign/geoalign-full, and `geoalign`, which runs `render` itself
# (linking only what the renderer needs: --as-needed drops the rest) and hands
# every other subcommand to geoalign-full.
add_executable(geoalign-full main.cc)
target_link_libraries(geoalign-full PRIVATE geoalign_app)
target_compile_options(geoalign-full PRIVATE ${GEOALIGN_WARNINGS})
set_target_properties(geoalign-full PROPERTIES RUNTIME_OUTPUT_DIRECTORY
                                               ${PROJECT_BINARY_DIR}/libexec/geoalign)

add_executable(geoalign launch.cc)
target_link_libraries(geoalign PRIVATE geoalign_app)
target_link_options(geoalign PRIVATE -Wl,--as-needed)
target_compile_options(geoalign PRIVATE ${GEOALIGN_WARNINGS})
set_target_properties(geoalign PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
add_dependencies(geoalign geoalign-full)
