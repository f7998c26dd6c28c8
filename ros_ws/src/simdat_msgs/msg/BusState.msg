# Per-tick statistics of the CAN interconnect as seen by the bus node.

std_msgs/Header header      # stamp = tick start time (simulated)
uint64 tick                 # tick index k (statistics of the frames committed at k - 1)
uint8 INTERCONNECT_FORENSIC=0
uint8 INTERCONNECT_LIVE=1
uint8 interconnect          # INTERCONNECT_* constant
uint32 frames               # frames on the bus [1]
uint64 bits                 # bits on the bus incl. stuff bits and interframe space [bit]
float64 load                # bus load: busy time / tick period [0..1]
uint32 frames_sent          # Live Mode: frames written to the python-can bus this tick [1]
uint32 frames_received      # Live Mode: outside frames read back this tick (no echoes) [1]
LiveRxFrame[] live_rx       # Live Mode: those frames with their host timestamps, in arrival order
