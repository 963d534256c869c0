"""exocal: fiducial (ArUco) camera-to-robot calibration."""

__version__ = "0.1.0"
