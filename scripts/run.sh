#!/usr/bin/env bash
# sphcore's main job on a fresh machine: set up, then print the kernel table.
set -euo pipefail
. "$(dirname "$0")/setup.sh"
sphcore kernels "$@"
