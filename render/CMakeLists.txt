file(GLOB RENDER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
geoalign_library(render
  SOURCES ${RENDER_SOURCES}
  DEPS core
  PRIVATE_LIBS embree opencv_core opencv_imgproc PNG::PNG JPEG::JPEG TIFF::TIFF nanoflann::nanoflann)
