#!/usr/bin/env bash
# ctest case install_package: installs the build into a scratch prefix, builds examples/ against
# the installed CMake package and again with pkg-config's flags alone, and runs both. Oracle: the
# example drives the dozer from code (Simulation::setInput); examples/drive.keys is the same drive
# as a replay file, so the installed program and `soilbox run --replay examples/drive.keys` must
# reach the same state hash, and the two builds of the example must agree bit for bit.
#   install_package.sh SOURCE_DIR BUILD_DIR SOILBOX_BINARY
set -euo pipefail
src=$1 build=$2 soilbox=$3
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
prefix=$scratch/prefix
duration=2.5

cmake --install "$build" --prefix "$prefix" >/dev/null
for f in include/soilbox/src/Soilbox.h include/soilbox/soil/SoilWorld.h include/soilbox/vehicle/Dozer.h \
  lib/libsoilbox.a lib/libsoilbox_vehicle.a lib/libsoilbox_soil.a lib/cmake/Soilbox/SoilboxConfig.cmake \
  lib/pkgconfig/soilbox.pc bin/soilbox; do
  [ -f "$prefix/$f" ] || { echo "install_package: $f was not installed" >&2; exit 1; }
done

cmake -S "$src/examples" -B "$scratch/examples" -DCMAKE_PREFIX_PATH="$prefix" >/dev/null
cmake --build "$scratch/examples" >/dev/null
"$scratch/examples/drive" - "$duration" >"$scratch/cmake.out"
cat "$scratch/cmake.out"
grep -q "blade force" "$scratch/cmake.out"
hash_cmake=$(sed -n 's/^state_hash //p' "$scratch/cmake.out")

# pkg-config's flags, and nothing else, build and link the same program.
export PKG_CONFIG_PATH=$prefix/lib/pkgconfig
[ "$(pkg-config --modversion soilbox)" = "$("$soilbox" --version | grep -o '[0-9][0-9.]*' | head -n1)" ]
# shellcheck disable=SC2046  # the flags are words
# -O0: the quickest compile; the library's code is the installed, optimised one either way.
c++ -std=c++17 -O0 -o "$scratch/drive-pc" "$src/examples/drive.cpp" $(pkg-config --cflags --libs soilbox)
hash_pc=$("$scratch/drive-pc" - "$duration" | sed -n 's/^state_hash //p')

"$soilbox" run --replay "$src/examples/drive.keys" --duration "$duration" --summary "$scratch/s.json" --quiet
hash_cli=$(grep -o '"state_hash": *"[0-9a-f]*"' "$scratch/s.json" | grep -o '[0-9a-f]\{16\}')
echo "state hash: installed example $hash_cmake, pkg-config build $hash_pc, soilbox run --replay $hash_cli"
[ -n "$hash_cmake" ] && [ "$hash_cmake" = "$hash_pc" ] && [ "$hash_cmake" = "$hash_cli" ]
