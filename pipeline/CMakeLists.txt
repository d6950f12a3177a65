# The stages of `run` (one file per stage), the workspace manifest and resume,
# batch, reports.
file(GLOB PIPELINE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
geoalign_library(pipeline
  SOURCES ${PIPELINE_SOURCES}
  DEPS core reconstruct render register georef locate
  PRIVATE_LIBS opencv_core opencv_imgproc opencv_imgcodecs)
