"""Robot links (rosbridge) behind the :class:`~exocal.robot.base.RobotLink` Protocol.

``base`` (Protocol, JointState, FakeRobotLink), ``config`` (topics, joint names, message
mapping), ``rosbridge`` (roslibpy client), ``sim_bridge`` (loopback rosbridge server for the
simulated robot, whose joints are ``sim_follower``), ``driver`` (safe pose driver),
``capture_session`` / ``capture_run`` (writing capture folders). roslibpy is imported only inside ``rosbridge``.
"""
