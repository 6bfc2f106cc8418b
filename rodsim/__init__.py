"""rodsim: elastic helical filaments propelling micro-swimmers.

A discrete elastic rod with resistive-force-theory drag, clamped to a head and
driven by a torque, stepped from the rigid helix to its steady state by
SUNDIALS IDA, and compared with the stiff-filament asymptotics of Katsamba &
Lauga (``rodsim.theory``).
"""

from .params import ConfigError, Numerics, Swimmer, preset, PRESETS

__version__ = "0.1.0"

__all__ = ["ConfigError", "Numerics", "Swimmer", "preset", "PRESETS", "__version__"]
