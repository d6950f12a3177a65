#!/usr/bin/env bash
# Installs the Debian 12 packages geoalign needs. Idempotent; fast (one
# dpkg-query) when everything is already there. Nothing from outside Debian.
set -euo pipefail

PACKAGES=(
  build-essential cmake ninja-build pkg-config   # toolchain
  libeigen3-dev                                  # core: linear algebra, Umeyama
  nlohmann-json3-dev                             # core: JSON files
  libcli11-dev                                   # app: command-line parsing
  libgtest-dev libgmock-dev                      # tests
  colmap                                         # reconstruct: SfM on the CPU (3.8, no CUDA)
  libpcl-dev                                     # reconstruct: RANSAC ground plane; merge: ICP
  libexiv2-dev libimage-exiftool-perl            # EXIF/XMP read+write; exiftool to cross-check
  libembree-dev libtbb-dev                       # render: ray casting
  libnanoflann-dev                               # render: kd-tree for point spacing
  libopencv-dev                                  # render/register: images, features, RANSAC
  libpng-dev libjpeg-dev libtiff-dev             # render: its image files (not OpenCV's codecs)
  libceres-dev                                   # register: robust refinement
  libfftw3-dev                                   # register: the dense search's FFTs (single precision)
  libgdal-dev gdal-bin                           # georef: rasters, CRS; gdalinfo for tests
  libgeographiclib-dev                           # georef: UTM, ENU, geodesy
  libtinygltf-dev                                # georef: the splats as glTF (KHR_gaussian_splatting)
  chromium                                       # tests: the HTML report in a real headless browser
  clang-format clang-tidy                        # scripts/lint.sh: the house style
  dpkg-dev file                                  # scripts/package.sh: dpkg-shlibdeps for the .deb's Depends
  ccache                                         # scripts/build.sh: compiler cache (used when present)
  munge slurm-wlm slurmctld slurmd slurm-client  # batch --engine slurm: scripts/slurm-local.sh, its tests
)

missing=()
while read -r pkg status; do
  [ "$status" = "installed" ] || missing+=("$pkg")
done < <(dpkg-query -W -f='${Package} ${db:Status-Status}\n' "${PACKAGES[@]}" 2>/dev/null || true)
# dpkg-query prints nothing for packages it has never heard of.
for pkg in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${db:Status-Status}' "$pkg" 2>/dev/null | grep -q '^installed$' ||
    { [[ " ${missing[*]} " == *" $pkg "* ]] || missing+=("$pkg"); }
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#PACKAGES[@]} packages present"
  exit 0
fi
echo "install-deps: installing ${missing[*]}"
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q
$SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
