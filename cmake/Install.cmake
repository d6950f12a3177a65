# Install rules and the CPack DEB package of geoalign (scripts/package.sh).
#   bin/geoalign                      (runs `render`; hands the rest to:)
#   libexec/geoalign/geoalign-full    the whole program
#   share/geoalign/presets/*.json   from samples/ (geoalign synth --preset NAME)
#   share/doc/geoalign/             README.md and docs/*.md
include(GNUInstallDirs)

install(TARGETS geoalign RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(TARGETS geoalign-full RUNTIME DESTINATION ${CMAKE_INSTALL_LIBEXECDIR}/geoalign)
file(GLOB GEOALIGN_PRESET_FILES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/samples/*.json)
install(FILES ${GEOALIGN_PRESET_FILES} DESTINATION ${CMAKE_INSTALL_DATADIR}/geoalign/presets)
file(GLOB GEOALIGN_DOC_FILES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/docs/*.md)
install(FILES ${PROJECT_SOURCE_DIR}/README.md ${GEOALIGN_DOC_FILES}
        DESTINATION ${CMAKE_INSTALL_DOCDIR})

# cpack -G DEB: geoalign_<version>_<arch>.deb. The shared-library dependencies
# (OpenCV, Ceres, GDAL, PCL, Embree, ...) come from dpkg-shlibdeps (dpkg-dev);
# colmap is a program that `run` and `reconstruct` call, so it is named here.
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME geoalign)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_VENDOR "geoalign")
set(CPACK_PACKAGE_CONTACT "geoalign maintainers <geoalign@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY
    "Georeferences drone reconstructions by registering nadir renders to satellite imagery")
set(CPACK_PACKAGE_DESCRIPTION
    "geoalign reconstructs a drone survey with COLMAP, renders nadir views of it and registers them to a satellite image to georeference the model.")
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_STRIP_FILES ON)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)  # <name>_<version>_<arch>.deb
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_DEPENDS "colmap")
include(CPack)
