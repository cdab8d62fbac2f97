"""The comparison report: :func:`~.run.run_compare` (reconstruct if needed, compare,
write everything), the renders and plots, and the HTML page (:mod:`.page`)."""
