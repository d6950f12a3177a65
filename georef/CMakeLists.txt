geoalign_library(georef DEPS core)
