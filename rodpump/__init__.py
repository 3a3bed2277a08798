"""rodpump: simulation and diagnosis of sucker-rod pumped wells.

The numerical core. Pure functions over numpy arrays, SI units inside; no I/O, no global state.
"""

__version__ = "0.1.0"
