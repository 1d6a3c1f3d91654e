"""Moving primitives between models and tasks: transfer, freezing, continual curricula (docs/DESIGN.md §3)."""
