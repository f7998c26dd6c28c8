# One classic CAN 2.0 frame as it crossed the bus (or as an ECU queued it, bus_time_ns < 0).
# Committed frames come from the forensic bus arbitration; times are simulated nanoseconds.

uint64 tick                 # tick in which the sending ECU queued the frame [1]
int64 queued_time_ns        # simulated time the frame was released to the controller [ns]
int64 bus_time_ns           # simulated time of the end of frame on the bus; -1 if not yet sent [ns]
uint32 arbitration_id       # 11-bit or 29-bit identifier
bool is_extended_id         # true for a 29-bit identifier
uint8 dlc                   # data length code [byte]
uint8[<=8] data             # payload
string sender               # name of the sending ECU (graph client name, or the attacker's)
