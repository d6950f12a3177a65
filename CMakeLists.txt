cmake_minimum_required(VERSION 3.22)
project(geoalign VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(GEOALIGN_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(GEOALIGN_BUILD_TESTS "Build the test suite" ON)
option(GEOALIGN_BUILD_BENCH "Build the benchmarks in bench/" ON)
# The real data of the tests and benchmarks (brighton_beach/images, ...): CI
# checks out ../shared beside the clone; elsewhere pass -DGEOALIGN_DATA_DIR=DIR.
# Tests that need it skip with a message when the folder is absent.
set(GEOALIGN_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data" CACHE PATH
    "Folder of the real test and benchmark data (default: ../shared/data beside the source)")
option(GEOALIGN_WERROR "Treat compiler warnings as errors (CI builds: scripts/build.sh --werror, or CI=true)" OFF)

# The warnings of every geoalign target (libraries, app, tests, benches).
set(GEOALIGN_WARNINGS -Wall -Wextra -Wpedantic)
if(GEOALIGN_WERROR)
  # GCC 12 warns inside Eigen's SSE code (core/umeyama.cc, merge/merge.cc):
  # false positives of -Warray-bounds/-Wstringop-overread, kept as warnings.
  list(APPEND GEOALIGN_WARNINGS -Werror -Wno-error=array-bounds -Wno-error=stringop-overread)
endif()
if(GEOALIGN_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
  # Code may skip what cannot run under ASan (a test measuring memory with RLIMIT_AS).
  add_compile_definitions(GEOALIGN_SANITIZE=1)
  if(GEOALIGN_WERROR AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    # GCC 12's -fsanitize=address makes -Wmaybe-uninitialized fire inside
    # libstdc++'s <regex> (std::function in _State, reconstruct/colmap_driver.cc):
    # false positives of the instrumentation, kept as warnings in this build only.
    list(APPEND GEOALIGN_WARNINGS -Wno-error=maybe-uninitialized)
  endif()
endif()

# Third-party dependencies, all from Debian 12 (scripts/install-deps.sh).
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Threads REQUIRED)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs features2d calib3d video)
find_package(Ceres 2 REQUIRED)
find_package(embree 3 REQUIRED)
find_package(GDAL 3 REQUIRED)
# render: its images' codecs (not OpenCV's imgcodecs, which loads ~140 libraries)
find_package(PNG REQUIRED)
find_package(JPEG REQUIRED)
find_package(TIFF 4.5 REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(GEOGRAPHICLIB REQUIRED IMPORTED_TARGET geographiclib)
pkg_check_modules(EXIV2 REQUIRED IMPORTED_TARGET exiv2)
pkg_check_modules(FFTW3F REQUIRED IMPORTED_TARGET fftw3f)  # register: the dense search's FFTs
find_package(nanoflann REQUIRED)
find_package(TinyGLTF REQUIRED)  # georef: the splats as glTF (Debian ships it as a shared library)
set(PCL_FIND_QUIETLY ON)
find_package(PCL 1.10 REQUIRED COMPONENTS common sample_consensus kdtree search registration)

# The one-way link graph of design.md: geoalign_library() refuses a dependency
# on a folder that is not below it, and a build-time check refuses an #include
# of a folder (or of GDAL/COLMAP headers) that the layer may not see.
include(cmake/Layers.cmake)

add_subdirectory(core)
add_subdirectory(reconstruct)
add_subdirectory(render)
add_subdirectory(register)
add_subdirectory(georef)
add_subdirectory(locate)
add_subdirectory(merge)
add_subdirectory(synth)
add_subdirectory(pipeline)
add_subdirectory(app)

if(GEOALIGN_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(GEOALIGN_BUILD_BENCH)
  add_subdirectory(bench)
endif()

# cmake --install / the Debian package (scripts/package.sh): the program, the
# synth presets (`synth --preset NAME` reads <prefix>/share/geoalign/presets/NAME.json,
# prefix being the parent of the program's folder) and the user's documentation.
include(cmake/Install.cmake)
