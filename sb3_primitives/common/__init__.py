"""The method's core, shared by every algorithm: the ensemble, its policies and distributions, buffers, losses,
the on-policy loop, checks, files and the compatibility of old models (docs/DESIGN.md §3)."""
