"""Evaluation: datasets, the runner (resume, concurrency, Ray), results, analysis and
tables. The episode metrics it reports are in `navprobe.metrics`, below the simulator
that also computes them."""
