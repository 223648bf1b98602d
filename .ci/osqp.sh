#!/usr/bin/env bash
# The OSQP feature build: `osqp` 0.6.3 compiles the OSQP C library with CMake.
# When no cmake is on PATH, one is installed with pip into a throwaway folder
# (nothing system-wide). Then the whole workspace is tested with the feature.
#
# Use: `source .ci/osqp.sh && osqp_ci` (from .ci/run), or run this file.
# Environment: OSQP_CMAKE_DIR (default: a fresh mktemp folder) for the pip
# install; CARGO_TARGET_DIR is honoured as usual.

osqp_ensure_cmake() {
  if command -v cmake >/dev/null 2>&1; then
    echo "== cmake: $(command -v cmake) ($(cmake --version | head -n 1))"
    return 0
  fi
  local dir="${OSQP_CMAKE_DIR:-$(mktemp -d "${TMPDIR:-/tmp}/cmake-venv.XXXXXX")}"
  echo "== no cmake on PATH: installing one into $dir"
  python3 -m pip install --quiet --target "$dir" "cmake<4" || return 1
  # The pip package's bin/cmake is a Python entry point that needs the package
  # on PYTHONPATH; the real binary is under cmake/data/bin.
  local bin
  for bin in "$dir/cmake/data/bin" "$dir/bin"; do
    if [ -x "$bin/cmake" ] && PATH="$bin:$PATH" PYTHONPATH="$dir" cmake --version >/dev/null 2>&1; then
      export PATH="$bin:$PATH"
      export PYTHONPATH="$dir${PYTHONPATH:+:$PYTHONPATH}"
      echo "== cmake: $bin/cmake ($(cmake --version | head -n 1))"
      return 0
    fi
  done
  echo "error: installed cmake into $dir but found no working cmake binary" >&2
  return 1
}

osqp_ci() {
  osqp_ensure_cmake || return 1
  echo "== cargo test --workspace --features osqp"
  cargo test --workspace --features osqp
}

# Run directly (not sourced): from the repository root, fail on any error.
if [ "${BASH_SOURCE[0]}" = "$0" ]; then
  set -euo pipefail
  cd "$(dirname "$0")/.."
  osqp_ci
fi
