// The engine's entry points for 1D (engine.hpp).
#include "engine_impl.hpp"

SPHCORE_PYTHON_ENGINE_INSTANCES(1)
