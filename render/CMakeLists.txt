geoalign_library(render DEPS core)
