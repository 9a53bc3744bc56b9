#!/usr/bin/env bash
# sphcore's main job on a fresh machine: set up, then run the study of the paper's claims and
# write report/report.html, report/report.md and report/results.json (report-quick/ with --quick).
# Arguments go to `sphcore report` (e.g. --quick, --dims 1,2, --kernels m4,lorentzian, --out DIR,
# --no-progress).
set -euo pipefail
. "$(dirname "$0")/setup.sh" report
sphcore report "$@"
