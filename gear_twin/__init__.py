"""gear_twin: a digital twin of a spur-gear pair that watches for nonlinear and chaotic motion."""

__version__ = '0.1.0'
