"""Calibration tasks, test tasks, and the calibration dataset exchange format."""
