# One frame the Live Mode bus node read back from the python-can bus (an outside sender's).
# NOT REPRODUCIBLE BY DESIGN: host_time_ns comes from the kernel (SocketCAN) or the host clock.

int64 host_time_ns          # python-can receive timestamp (kernel time for SocketCAN); -1 if none [ns]
int64 queued_time_ns        # simulated time it entered the graph (its CanFrame.queued_time_ns) [ns]
uint32 arbitration_id       # 11-bit or 29-bit identifier
bool is_extended_id         # true for a 29-bit identifier
