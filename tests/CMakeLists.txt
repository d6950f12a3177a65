# One GoogleTest executable per library folder: tests/<folder>/*_test.cc -> test_<folder>.
find_package(GTest REQUIRED)
include(GoogleTest)

# Paths the tests may use. GEOALIGN_DATA_DIR (a cache path, set in the top
# CMakeLists.txt: -DGEOALIGN_DATA_DIR=/data/geoalign) holds the real test data
# (brighton_beach/images, ...); tests that need it skip with a message when it
# is absent (a user's fresh clone has none).
set(GEOALIGN_SHARED_DATA_DIR "${GEOALIGN_DATA_DIR}")
set(GEOALIGN_TEST_TMP_DIR "${PROJECT_BINARY_DIR}/test-tmp")

function(geoalign_test_suite folder)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${folder}/*.cc)
  if(NOT sources)
    return()
  endif()
  add_executable(test_${folder} ${sources})
  target_link_libraries(test_${folder} PRIVATE geoalign_${folder} ${GEOALIGN_TEST_EXTRA_${folder}}
                        GTest::gtest GTest::gtest_main GTest::gmock)
  target_compile_options(test_${folder} PRIVATE ${GEOALIGN_WARNINGS})
  target_include_directories(test_${folder} PRIVATE ${PROJECT_SOURCE_DIR})
  target_compile_definitions(test_${folder} PRIVATE
    GEOALIGN_SHARED_DATA_DIR="${GEOALIGN_SHARED_DATA_DIR}"
    GEOALIGN_TEST_TMP_DIR="${GEOALIGN_TEST_TMP_DIR}/${folder}"
    GEOALIGN_BINARY="$<TARGET_FILE:geoalign>"
    GEOALIGN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_dependencies(test_${folder} geoalign)
  # A suite whose test cases share one expensive fixture (SetUpTestSuite)
  # runs as one ctest test, so that parallel ctest processes neither redo
  # nor clobber it: SERIAL_SUITES lists them per folder.
  set(serial_filter "")
  foreach(suite IN LISTS GEOALIGN_SERIAL_SUITES_${folder})
    add_test(NAME ${suite}.all COMMAND test_${folder} --gtest_filter=${suite}.*)
    set_tests_properties(${suite}.all PROPERTIES LABELS ${folder})
    list(APPEND serial_filter "${suite}.*")
  endforeach()
  if(serial_filter)
    list(JOIN serial_filter ":" joined)
    gtest_discover_tests(test_${folder} DISCOVERY_TIMEOUT 60 TEST_FILTER "-${joined}"
                         PROPERTIES LABELS ${folder})
  else()
    gtest_discover_tests(test_${folder} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS ${folder})
  endif()
endfunction()

set(GEOALIGN_SERIAL_SUITES_pipeline Pipeline BatchSlurm)
set(GEOALIGN_SERIAL_SUITES_locate Locate)
# Libraries a folder's tests use beyond their own (to make data with known truth).
set(GEOALIGN_TEST_EXTRA_render geoalign_synth opencv_core opencv_imgproc opencv_imgcodecs)  # image_io against OpenCV's codecs
set(GEOALIGN_TEST_EXTRA_register opencv_core opencv_imgproc opencv_imgcodecs opencv_features2d
    opencv_calib3d)
# The cameras' spread against a generated survey's truth (synth/model_truth).
set(GEOALIGN_TEST_EXTRA_reconstruct geoalign_synth)
set(GEOALIGN_TEST_EXTRA_pipeline opencv_core opencv_imgcodecs geoalign_synth)
set(GEOALIGN_TEST_EXTRA_locate opencv_core opencv_imgcodecs)
set(GEOALIGN_TEST_EXTRA_app opencv_core opencv_imgproc opencv_imgcodecs)
set(GEOALIGN_TEST_EXTRA_georef TinyGLTF::TinyGLTF)  # the glTF read back by tinygltf

foreach(folder core reconstruct render register georef locate merge synth pipeline app)
  geoalign_test_suite(${folder})
endforeach()

# The reconstruct tests cache their COLMAP runs under test-tmp/ (test_support.h):
# the cache key hashes the code that made the result, i.e. these archives (and
# GEOALIGN_BINARY for the synthetic survey).
if(TARGET test_reconstruct)
  target_compile_definitions(test_reconstruct PRIVATE
    GEOALIGN_CORE_LIBRARY="$<TARGET_FILE:geoalign_core>"
    GEOALIGN_RECONSTRUCT_LIBRARY="$<TARGET_FILE:geoalign_reconstruct>")
endif()
