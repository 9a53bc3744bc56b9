#!/usr/bin/env bash
# sphcore's tests on a fresh machine: set up with the test extras, then run pytest.
set -euo pipefail
. "$(dirname "$0")/setup.sh" test
status=0
python -m pytest tests "$@" || status=$?
if [ "$status" -eq 5 ]; then
  echo "sphcore: pytest collected no tests; that is a failure here" >&2
  exit 1
fi
exit "$status"
