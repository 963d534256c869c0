"""Robot links (rosbridge) behind the :class:`~exocal.robot.base.RobotLink` Protocol."""
