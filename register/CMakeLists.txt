file(GLOB REGISTER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
geoalign_library(register
  SOURCES ${REGISTER_SOURCES}
  DEPS core
  # OpenCV is private: register.h and the headers callers outside register/
  # include (options.h, satellite_index.h, query_image.h, overlay.h) hold no
  # OpenCV type; the other headers are internal (tests and benches link OpenCV
  # themselves).
  PRIVATE_LIBS opencv_core opencv_imgproc opencv_imgcodecs opencv_features2d opencv_calib3d
               Ceres::ceres PkgConfig::FFTW3F)
