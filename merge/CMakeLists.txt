# Several georeferenced workspaces in one frame: overlap residual, ICP (PCL).
file(GLOB MERGE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
geoalign_library(merge
  SOURCES ${MERGE_SOURCES}
  DEPS core reconstruct georef
  PRIVATE_LIBS ${PCL_LIBRARIES})
target_include_directories(geoalign_merge SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_compile_definitions(geoalign_merge PRIVATE ${PCL_DEFINITIONS})
