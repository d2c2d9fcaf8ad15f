#!/usr/bin/env bash
# Build and time Pinocchio's C++ library beside edan-model on this machine, in one run, and
# print the BENCHMARKS.md table. Not part of CI: the C++ compile takes minutes and ~2 GB.
#   scripts/bench_pinocchio.sh            # writes the table to stdout
#   scripts/bench_pinocchio.sh --write    # also rewrites the table in BENCHMARKS.md
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${VENV:-.venv}
[ -x "$VENV/bin/python" ] || python3 -m venv "$VENV"
"$VENV/bin/pip" install -q pin cmeel-eigen cmeel-urdfdom-headers
PREFIX=$("$VENV/bin/python" -c "import cmeel, pathlib; print(pathlib.Path(cmeel.__file__).parent.parent / 'cmeel.prefix')")
mkdir -p target/pinbench
# The compile definitions Pinocchio's CMake config exports (lib/cmake/pinocchio): its
# algorithms then come from the explicit instantiations in libpinocchio_default.so, as
# users of the wheel get them.
DEFS="-DBOOST_MPL_LIMIT_LIST_SIZE=30 -DBOOST_MPL_LIMIT_VECTOR_SIZE=30 -DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS -DBOOST_FUSION_INVOKE_MAX_ARITY=12 -DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION -DPINOCCHIO_WITH_URDFDOM -DPINOCCHIO_URDFDOM_HEADERS_MAJOR_VERSION=3 -DPINOCCHIO_URDFDOM_HEADERS_MINOR_VERSION=0 -DPINOCCHIO_URDFDOM_HEADERS_PATCH_VERSION=0"
if [ ! -x target/pinbench/bench ] || [ scripts/bench_pinocchio.cpp -nt target/pinbench/bench ]; then
  echo "compiling the Pinocchio benchmark (a few minutes)..." >&2
  g++ -std=c++17 -O3 -DNDEBUG $DEFS \
    -I"$PREFIX/include" -I"$PREFIX/include/eigen3" -I"$PREFIX/include/urdfdom_headers" -I"$PREFIX/include/urdfdom" scripts/bench_pinocchio.cpp -o target/pinbench/bench \
    -L"$PREFIX/lib" -Wl,-rpath,"$PREFIX/lib" -lpinocchio_default -lpinocchio_parsers -lurdfdom_model -lboost_filesystem -lboost_serialization
fi
target/pinbench/bench assets/edan.urdf > target/pinbench/pinocchio.txt
cargo bench -q -p edan-model --bench model -- --noplot > target/pinbench/criterion.txt 2>&1
"$VENV/bin/python" scripts/bench_table.py target/pinbench/pinocchio.txt "${1:-}"
