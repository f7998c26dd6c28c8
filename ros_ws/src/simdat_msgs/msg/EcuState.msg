# State of an extra load ECU (client ecu_<x>) after one tick: what it queued for the bus.

std_msgs/Header header      # stamp = tick start time (simulated)
uint64 tick                 # tick index k
uint32 frames_queued        # frames queued in this tick [1]
uint64 frames_total         # frames queued since tick 0 [1]
