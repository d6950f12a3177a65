file(GLOB CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
geoalign_library(core
  SOURCES ${CORE_SOURCES}
  PUBLIC_LIBS Eigen3::Eigen nlohmann_json::nlohmann_json Threads::Threads)
