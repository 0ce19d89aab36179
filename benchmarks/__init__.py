"""Benchmarks of warpnet: a registry (registry.py), the cases (cases.py), baselines (baselines/) and one
runner (``python -m benchmarks``). Measured figures live in results/ and NOTES.md."""
