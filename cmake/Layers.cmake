# Layering of the geoalign libraries (design.md, "Architecture").
# Each layer lists the geoalign folders it may link to and include from.
set(GEOALIGN_LAYER_core "")
set(GEOALIGN_LAYER_reconstruct core)
set(GEOALIGN_LAYER_render core)
set(GEOALIGN_LAYER_register core)
set(GEOALIGN_LAYER_georef core)
set(GEOALIGN_LAYER_locate core reconstruct register georef)  # the folder comes with locate
set(GEOALIGN_LAYER_merge core reconstruct georef)
set(GEOALIGN_LAYER_synth core render reconstruct georef)
set(GEOALIGN_LAYER_pipeline core reconstruct render register georef locate merge)
set(GEOALIGN_LAYER_app core reconstruct render register georef locate merge synth pipeline)
set(GEOALIGN_ALL_LAYERS core reconstruct render register georef locate merge synth pipeline app)
# Third-party headers only one layer may include (regex on the include path):
# GDAL lives behind georef/ (design.md), Embree behind render/.
set(GEOALIGN_PRIVATE_HEADERS_georef "^(gdal|ogr|cpl_)")
set(GEOALIGN_PRIVATE_HEADERS_render "^(embree3/)")

# geoalign_library(NAME SOURCES ... [PUBLIC_LIBS ...] [PRIVATE_LIBS ...] [DEPS ...])
# Creates geoalign_NAME from the folder's sources. DEPS are geoalign layers.
function(geoalign_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;PUBLIC_LIBS;PRIVATE_LIBS" ${ARGN})
  foreach(dep IN LISTS ARG_DEPS)
    if(NOT dep IN_LIST GEOALIGN_LAYER_${name})
      message(FATAL_ERROR "layering: ${name}/ may not link ${dep}/ "
                          "(allowed: ${GEOALIGN_LAYER_${name}}); see design.md")
    endif()
  endforeach()
  if(ARG_SOURCES)
    add_library(geoalign_${name} STATIC ${ARG_SOURCES})
    target_include_directories(geoalign_${name} PUBLIC ${PROJECT_SOURCE_DIR})
    target_compile_options(geoalign_${name} PRIVATE ${GEOALIGN_WARNINGS})
    foreach(dep IN LISTS ARG_DEPS)
      target_link_libraries(geoalign_${name} PUBLIC geoalign_${dep})
    endforeach()
    target_link_libraries(geoalign_${name} PUBLIC ${ARG_PUBLIC_LIBS} PRIVATE ${ARG_PRIVATE_LIBS})
  else()  # a folder with headers only (or nothing yet)
    add_library(geoalign_${name} INTERFACE)
    target_include_directories(geoalign_${name} INTERFACE ${PROJECT_SOURCE_DIR})
    foreach(dep IN LISTS ARG_DEPS)
      target_link_libraries(geoalign_${name} INTERFACE geoalign_${dep})
    endforeach()
    target_link_libraries(geoalign_${name} INTERFACE ${ARG_PUBLIC_LIBS} ${ARG_PRIVATE_LIBS})
  endif()

  # Build-time include check: re-runs whenever a file of the folder changes.
  file(GLOB layer_files CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.h
       ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
  set(stamp ${CMAKE_CURRENT_BINARY_DIR}/layer_check_${name}.stamp)
  set(config ${CMAKE_CURRENT_BINARY_DIR}/layer_check_${name}.cmake)
  set(config_text "set(LAYER \"${name}\")\nset(ALLOWED \"${GEOALIGN_LAYER_${name}}\")\n")
  string(APPEND config_text "set(ALL_LAYERS \"${GEOALIGN_ALL_LAYERS}\")\nset(FILES \"${layer_files}\")\n")
  foreach(owner core georef reconstruct render register)
    string(APPEND config_text "set(PRIVATE_${owner} \"${GEOALIGN_PRIVATE_HEADERS_${owner}}\")\n")
  endforeach()
  string(APPEND config_text "set(STAMP \"${stamp}\")\n")
  file(GENERATE OUTPUT ${config} CONTENT "${config_text}")
  add_custom_command(
    OUTPUT ${stamp}
    COMMAND ${CMAKE_COMMAND} -DCONFIG=${config} -P ${PROJECT_SOURCE_DIR}/cmake/CheckLayerIncludes.cmake
    DEPENDS ${layer_files} ${config} ${PROJECT_SOURCE_DIR}/cmake/CheckLayerIncludes.cmake
    COMMENT "Checking the includes of ${name}/ against the layering"
    VERBATIM)
  add_custom_target(geoalign_${name}_layer_check DEPENDS ${stamp})
  add_dependencies(geoalign_${name} geoalign_${name}_layer_check)
endfunction()
