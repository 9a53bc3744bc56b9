# Sourced by run.sh and test.sh: installs what sphcore needs and activates its Python environment.
# Eigen comes from Debian where apt is available (as root); otherwise the build falls back to the
# PyPI wheel cmeel-eigen. Python packages come from PyPI into the active virtual environment, or
# into ./.venv when none is active.
#
# The wheel is rebuilt only when its sources changed: a hash of the C++ headers, the bindings,
# the Python package, the CMake files and pyproject.toml (and of CMAKE_ARGS) is kept in the
# environment beside the wheel built from them, with the extras installed since. An unchanged
# tree reuses that wheel; a new extra only installs its packages.
#
# A rebuild is incremental: the build requirements of pyproject.toml are installed into the
# environment and the wheel is built without pip's build isolation, in a CMake build folder kept in
# the environment. (Build isolation puts pybind11 and CMake in a new temporary folder for every
# build, which changes CMake's cache and recompiles everything.) After a change to the Python
# package alone nothing is compiled; after a C++ change only what depends on it. A new CMAKE_ARGS,
# Python or list of build requirements starts the build folder afresh, as SPHCORE_REBUILD=1 does.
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
    .venv/bin/python -m pip install -q --upgrade pip
  fi
  # shellcheck disable=SC1091
  . .venv/bin/activate
fi

sphcore_extra="${1:-}"
sphcore_state="$VIRTUAL_ENV/.sphcore-build"   # the built wheel and the stamp describing it
sphcore_cmake_dir="$sphcore_state/cmake"       # CMake's build folder, kept between builds
sphcore_hash="$(python - <<'EOF'
import hashlib, os, sys
digest = hashlib.sha256()
roots = ["CMakeLists.txt", "pyproject.toml", "cmake", "cpp/include", "python"]
for root in roots:
    paths = [root] if os.path.isfile(root) else sorted(
        os.path.join(folder, name)
        for folder, subfolders, names in os.walk(root)
        if "__pycache__" not in folder
        for name in names
        if not name.endswith(".pyc")
    )
    for path in sorted(paths):
        digest.update(path.encode() + b"\0")
        with open(path, "rb") as source:
            digest.update(hashlib.sha256(source.read()).digest())
digest.update(("CMAKE_ARGS=" + os.environ.get("CMAKE_ARGS", "")).encode())
digest.update(sys.version.encode())
print(digest.hexdigest())
EOF
)"

# The stamp is one line: the source hash, then the extras installed from that build.
sphcore_built_hash=""
sphcore_built_extras=""
if [ -f "$sphcore_state/stamp" ]; then
  read -r sphcore_built_hash sphcore_built_extras <"$sphcore_state/stamp" || true
fi
sphcore_wheel="$(ls "$sphcore_state"/sphcore-*.whl 2>/dev/null | head -n 1 || true)"

if [ "${SPHCORE_REBUILD:-0}" = 0 ] && [ "$sphcore_built_hash" = "$sphcore_hash" ] && [ -n "$sphcore_wheel" ] \
  && python -c "import sphcore._core" 2>/dev/null; then
  if [ -z "$sphcore_extra" ] || [[ " $sphcore_built_extras " == *" $sphcore_extra "* ]]; then
    echo "sphcore: up to date, no rebuild (sources unchanged since the last build; SPHCORE_REBUILD=1 forces one)"
  else
    echo "sphcore: sources unchanged, no rebuild; installing the packages of [$sphcore_extra]"
    python -m pip install -q "$sphcore_wheel[$sphcore_extra]"
    echo "$sphcore_hash $sphcore_built_extras $sphcore_extra" >"$sphcore_state/stamp"
  fi
else
  # What the build folder was configured with; when it changes, the folder starts afresh (a cached
  # CMake option stays set after it is dropped from CMAKE_ARGS).
  sphcore_build_key="$(python - <<'EOF'
import os, sys
try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11: the TOML reader pip carries
    from pip._vendor import tomli as tomllib
with open("pyproject.toml", "rb") as project:
    requires = tomllib.load(project)["build-system"]["requires"]
print(" ".join(requires), "|", os.environ.get("CMAKE_ARGS", ""), "|", sys.version.replace("\n", " "))
EOF
)"
  sphcore_built_key="$(cat "$sphcore_state/build-key" 2>/dev/null || true)"
  if [ "${SPHCORE_REBUILD:-0}" != 0 ] || [ "$sphcore_built_key" != "$sphcore_build_key" ]; then
    rm -rf "$sphcore_state"
  fi
  rm -f "$sphcore_state"/sphcore-*.whl "$sphcore_state/stamp"
  mkdir -p "$sphcore_state"
  if [ "$sphcore_built_key" != "$sphcore_build_key" ] || ! python -c "import scikit_build_core, pybind11" 2>/dev/null; then
    echo "sphcore: installing the build requirements into the environment (scikit-build-core, pybind11, ...)"
    python - <<'EOF' >"$sphcore_state/build-requirements.txt"
try:
    import tomllib
except ModuleNotFoundError:
    from pip._vendor import tomli as tomllib
with open("pyproject.toml", "rb") as project:
    print("\n".join(tomllib.load(project)["build-system"]["requires"]))
EOF
    python -m pip install -q -r "$sphcore_state/build-requirements.txt"
    # CMake and Ninja from PyPI where the machine has none recent enough, as build isolation adds.
    python -c "from scikit_build_core.build import get_requires_for_build_wheel as requires
print('\n'.join(requires()))" >"$sphcore_state/build-tools.txt"
    if [ -s "$sphcore_state/build-tools.txt" ]; then
      python -m pip install -q -r "$sphcore_state/build-tools.txt"
    fi
  fi
  echo "$sphcore_build_key" >"$sphcore_state/build-key"
  if [ -f "$sphcore_cmake_dir/CMakeCache.txt" ]; then
    echo "sphcore: rebuilding the extension from the last build (only what changed compiles)"
  else
    echo "sphcore: building the extension (C++17, optimised; five to ten minutes on two cores)"
  fi
  sphcore_log="$sphcore_state/build.log"
  sphcore_start=$SECONDS
  # A line every 30 s through the long compile steps; it stops with this shell if interrupted.
  (
    while sleep 30 </dev/null >/dev/null 2>&1 && kill -0 $$ 2>/dev/null; do
      echo "      ... still building ($((SECONDS - sphcore_start)) s)"
    done
  ) &
  sphcore_ticker=$!
  # pip -v passes on CMake's and Ninja's output; keep its progress lines and CMake's findings.
  python -m pip wheel -v --no-deps --no-build-isolation --config-settings=build-dir="$sphcore_cmake_dir" \
    -w "$sphcore_state" . 2>&1 | tee "$sphcore_log" \
    | grep --line-buffered -E '^\s*(\[[0-9]+/[0-9]+\]|ninja: no work to do|-- (Found|Eigen|Build files|sphcore)|\*\*\* )' \
    | sed -u 's/^/  /' || true
  kill "$sphcore_ticker" 2>/dev/null || true
  wait "$sphcore_ticker" 2>/dev/null || true
  sphcore_wheel="$(ls "$sphcore_state"/sphcore-*.whl 2>/dev/null | head -n 1 || true)"
  if [ -z "$sphcore_wheel" ]; then
    echo "sphcore: the build failed; the last lines of its log ($sphcore_log):" >&2
    tail -n 40 "$sphcore_log" >&2
    echo "sphcore: SPHCORE_REBUILD=1 starts again from an empty build folder" >&2
    return 1 2>/dev/null || exit 1
  fi
  if grep -q -E '^\s*\[[0-9]+/[0-9]+\] Building' "$sphcore_log"; then
    echo "sphcore: built $(basename "$sphcore_wheel") in $((SECONDS - sphcore_start)) s"
  else
    echo "sphcore: built $(basename "$sphcore_wheel") in $((SECONDS - sphcore_start)) s (no C++ compiled)"
  fi
  echo "sphcore: installing sphcore${sphcore_extra:+ with [$sphcore_extra]}"
  python -m pip install -q --force-reinstall --no-deps "$sphcore_wheel"
  python -m pip install -q "$sphcore_wheel${sphcore_extra:+[$sphcore_extra]}"
  echo "$sphcore_hash $sphcore_extra" >"$sphcore_state/stamp"
fi
