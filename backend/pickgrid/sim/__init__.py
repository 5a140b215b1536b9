"""Simulated scenes with known ground truth: tray scans, in-hand scans and the robot cell.

Used by tests, benchmarks and the demo. Imports nothing from api, store or worker.
"""
