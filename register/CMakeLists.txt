file(GLOB REGISTER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
geoalign_library(register
  SOURCES ${REGISTER_SOURCES}
  DEPS core
  PUBLIC_LIBS opencv_core opencv_imgproc opencv_imgcodecs opencv_features2d opencv_calib3d
  PRIVATE_LIBS Ceres::ceres)
