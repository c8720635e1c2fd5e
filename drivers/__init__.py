"""The CAN driver: ODrive axes over CAN Simple behind ``backend.RobotBackend``, kinematics, a fake ODrive node."""
