"""exocal: fiducial (ArUco) camera-to-robot calibration.

Map (lowest layer first; each imports only those below it, see docs/architecture.md):
``geometry`` -> ``schema`` -> ``estimation`` -> ``boards`` -> ``vision`` | ``motion`` ->
``handeye`` (hand-eye solve) | ``baseboard`` (pooled base-board PnP) -> ``files`` | ``report``
-> adapters ``sim`` -> ``camera`` | ``robot`` -> ``capture`` -> ``cli``.
The core never imports the adapters, typer, rich, roslibpy or mujoco (import-linter in ``make check``).
"""

__version__ = "0.1.0"
