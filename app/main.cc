#include "app/commands.h"

int main(int argc, char** argv) { return geoalign::GeoalignMain(argc, argv); }
