"""Camera backends behind the :class:`~exocal.camera.base.Camera` Protocol."""
