"""The MAVLink values the FC's decisions are made of, without pymavlink (the commander and the
modes are pure): MAV_RESULT for every request, MAV_SEVERITY for what is said."""

# MAV_RESULT
ACCEPTED, TEMPORARILY_REJECTED, DENIED, UNSUPPORTED, FAILED = 0, 1, 2, 3, 4
# MAV_SEVERITY
CRITICAL, ERROR, WARNING, INFO = 2, 3, 4, 6
FORCE_DISARM = 21196                       # MAV_CMD_COMPONENT_ARM_DISARM param2: force
