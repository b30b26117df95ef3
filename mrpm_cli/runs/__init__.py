"""Run folders: resolved config, command line, HDF5 metrics, checkpoints."""
