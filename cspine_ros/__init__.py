"""cspine_ros: live head–neck crash-response estimate for ROS 2 Jazzy.

Layers (each imports only the ones above it, see the README's Layout section):
``cspine_ros.model`` (numerics) → ``cspine_ros.criteria`` (signal processing, injury criteria)
→ ``cspine_ros.estimator`` (no ROS) → ROS adapters (``node``, ``bagio``, ``cli``).
"""

__version__ = "0.1.0"

from cspine_ros import numba_cache as _numba_cache

# before any submodule defines a cached kernel: numba fixes each function's cache path at definition
_numba_cache.configure()
