"""The shared map: the ancestry tree, the one grid keyed by node, the kernels that score and
write through it, the naive reference, the prior and occupancy."""
