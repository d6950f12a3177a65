# The synthetic-data generator: worlds, flights, photos with EXIF, satellite
# images and DEMs with known truth (library code with seeds).
file(GLOB SYNTH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
geoalign_library(synth
  SOURCES ${SYNTH_SOURCES}
  DEPS core render reconstruct georef
  PRIVATE_LIBS opencv_core opencv_imgproc opencv_imgcodecs)
# Presets (samples/NAME.json) of a build tree: the source tree's samples/
# (synth/survey.cc; an installed tree has them under share/geoalign/presets).
target_compile_definitions(geoalign_synth PRIVATE GEOALIGN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
