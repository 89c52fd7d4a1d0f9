"""rattle: driveline torsional vibration and gear rattle, from YAML to HDF5.

The top-level import is light: numba, h5py and pint load only when a model is run.
"""
__version__ = "0.1.0"
