geoalign_library(reconstruct DEPS core)
