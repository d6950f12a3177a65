# The application layer: the CLI (one subcommand table, thin RunX functions),
# the pipeline, batch, reports. It may use every library below it.
file(GLOB APP_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
list(REMOVE_ITEM APP_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/main.cc)
geoalign_library(app
  SOURCES ${APP_SOURCES}
  DEPS core reconstruct render register georef
  PUBLIC_LIBS CLI11::CLI11
  PRIVATE_LIBS ${PCL_LIBRARIES})
# PCL (kd-tree, ICP) for merge.cc only.
target_include_directories(geoalign_app SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_compile_definitions(geoalign_app PRIVATE ${PCL_DEFINITIONS})
target_compile_definitions(geoalign_app PRIVATE GEOALIGN_VERSION="${PROJECT_VERSION}")

add_executable(geoalign main.cc)
target_link_libraries(geoalign PRIVATE geoalign_app)
target_compile_options(geoalign PRIVATE ${GEOALIGN_WARNINGS})
set_target_properties(geoalign PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
