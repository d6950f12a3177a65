file(GLOB RECONSTRUCT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
geoalign_library(reconstruct
  SOURCES ${RECONSTRUCT_SOURCES}
  DEPS core
  PRIVATE_LIBS ${PCL_LIBRARIES} PkgConfig::EXIV2)
if(TARGET geoalign_reconstruct AND RECONSTRUCT_SOURCES)
  target_include_directories(geoalign_reconstruct SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
  target_compile_definitions(geoalign_reconstruct PRIVATE ${PCL_DEFINITIONS})
endif()
