"""What a trained model does: evaluation, primitive usage, logs, plots, videos, callbacks (docs/DESIGN.md §3)."""
