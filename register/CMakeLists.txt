geoalign_library(register DEPS core)
