# One step of the simulator's lockstep: how many sensor messages it published at the step.
#
# The simulator publishes it after the sensor messages of the step (pitch, moving mass,
# ballast, depth; not position fixes). An observer in lockstep publishes its one estimate
# of the step once it has fused that many sensor messages stamped header.stamp, whatever
# the order in which the messages of the different topics arrive.

# header.stamp: the step's simulated time; header.frame_id: empty.
std_msgs/Header header

# Sensor messages published stamped header.stamp [count].
uint32 measurements
