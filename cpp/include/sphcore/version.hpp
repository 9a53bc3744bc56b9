// sphcore: the single source of the version number (read by CMake and by the Python build).
#pragma once

#define SPHCORE_VERSION_MAJOR 0
#define SPHCORE_VERSION_MINOR 1
#define SPHCORE_VERSION_PATCH 0
#define SPHCORE_VERSION "0.1.0"

namespace sphcore {
inline constexpr const char* version = SPHCORE_VERSION;
}  // namespace sphcore
