# Sourced by run.sh and test.sh: installs what sphcore needs and activates its Python environment.
# Eigen comes from Debian where apt is available (as root); otherwise the build falls back to the
# PyPI wheel cmeel-eigen. Python packages come from PyPI into the active virtual environment, or
# into ./.venv when none is active.
set -euo pipefail
repo_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo_root"

if [ ! -f /usr/include/eigen3/Eigen/Core ] && command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
  echo "sphcore: installing Eigen (libeigen3-dev) from Debian"
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libeigen3-dev >/dev/null
fi

if [ -z "${VIRTUAL_ENV:-}" ]; then
  if [ ! -x .venv/bin/python ]; then
    echo "sphcore: creating the virtual environment .venv"
    python3 -m venv .venv
  fi
  # shellcheck disable=SC1091
  . .venv/bin/activate
fi

echo "sphcore: building and installing sphcore${1:+ with [$1]} (pip install .)"
python -m pip install -q --upgrade pip
python -m pip install -q ".${1:+[$1]}"
