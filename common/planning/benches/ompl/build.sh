#!/usr/bin/env bash
# Builds the OMPL anchor of `aura bench planners --ompl` into target/ompl/sst_anchor,
# installing OMPL 1.5.2 (Debian libompl-dev) and nlohmann-json if they are missing.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../../../.." && pwd)"
if ! [ -f /usr/include/ompl-1.5/ompl/control/planners/sst/SST.h ] || ! [ -f /usr/include/nlohmann/json.hpp ]; then
    apt-get install -y --no-install-recommends libompl-dev nlohmann-json3-dev g++
fi
mkdir -p "$root/target/ompl"
g++ -O2 -std=c++17 "$here/sst_anchor.cpp" -I/usr/include/ompl-1.5 -I/usr/include/eigen3 -lompl \
    -o "$root/target/ompl/sst_anchor"
echo "$root/target/ompl/sst_anchor"
