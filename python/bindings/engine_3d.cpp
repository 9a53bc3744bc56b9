// The engine's entry points for 3D (engine.hpp).
#include "engine_impl.hpp"

SPHCORE_PYTHON_ENGINE_INSTANCES(3)
