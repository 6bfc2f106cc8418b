"""Past the loss of stability: the time-dependent swimmer followed to its attractor (issue 21).

One module per concept:

* :mod:`.mode` - the unstable eigenpair of a steady state and the perturbed start;
* :mod:`.stepper` - IDA on the same DAE, sampled uniformly, with a Newton that follows rotating edges;
* :mod:`.section` - the Poincare section, its crossings, and what each cycle measures;
* :mod:`.extrapolation` - growth jumps and reduced-rank extrapolation of the return map;
* :mod:`.trajectory` - one resolution: integrate, cross, accelerate, classify;
* :mod:`.transfer` - a state carried to another resolution in the frames of its own shape;
* :mod:`.contact` - self-contact and contact with the head (the model has none);
* :mod:`.attractor` - every resolution, the tolerance check, the values and their error estimates.

The method and the measurements behind it: ``docs/attractor.md``.
"""

from __future__ import annotations

from .attractor import ATTRACTOR_RTOL, QUANTITIES, Attractor, budgeted, find_attractor

__all__ = ["Attractor", "find_attractor", "budgeted", "ATTRACTOR_RTOL", "QUANTITIES"]
