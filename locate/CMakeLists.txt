# One photo at a time against the satellite: stabilised nadir view, prior
# windows, registration through register/, the camera position (design.md).
file(GLOB LOCATE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
geoalign_library(locate
  SOURCES ${LOCATE_SOURCES}
  DEPS core reconstruct register georef
  PRIVATE_LIBS opencv_core opencv_imgproc opencv_imgcodecs opencv_calib3d PkgConfig::EXIV2
               Ceres::ceres)
