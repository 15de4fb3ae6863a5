"""Converters from source datasets (H&R HDF5 episodes, folder pairs) to h2r-bench splits."""
