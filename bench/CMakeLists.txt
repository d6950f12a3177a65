# Benchmarks print figures; they are not tests. bench/<name>_bench.cc -> bench_<name>.
# Their data is GEOALIGN_DATA_DIR (a cache path of the top CMakeLists.txt).
file(GLOB BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cc)
foreach(src IN LISTS BENCH_SOURCES)
  get_filename_component(stem ${src} NAME_WE)
  string(REGEX REPLACE "_bench$" "" name ${stem})
  add_executable(bench_${name} ${src})
  # OpenCV for the register benches' synthetic queries (register/ links it privately).
  target_link_libraries(bench_${name} PRIVATE geoalign_app opencv_core opencv_imgproc opencv_imgcodecs
                        opencv_features2d opencv_calib3d)
  target_compile_options(bench_${name} PRIVATE ${GEOALIGN_WARNINGS})
  target_compile_definitions(bench_${name} PRIVATE
    GEOALIGN_SHARED_DATA_DIR="${GEOALIGN_DATA_DIR}"  # the top CMakeLists.txt
    GEOALIGN_BINARY="$<TARGET_FILE:geoalign>")
endforeach()
