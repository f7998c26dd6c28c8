# Output of the IDS node for one tick.

std_msgs/Header header      # stamp = tick start time (simulated)
uint64 tick                 # tick index k (frames committed at k - 1 were checked)
uint32 frames_checked       # frames inspected in this tick [1]
IdsAlert[] alerts           # alerts raised in this tick, in frame order
