# One alert raised by the physics-aware IDS.

uint64 tick                 # tick in which the offending frame was delivered
int64 bus_time_ns           # bus time of the offending frame (simulated) [ns]
uint8 RULE_PERIODICITY=0
uint8 RULE_RANGE=1
uint8 RULE_BURST=2
uint8 RULE_KINEMATIC=3
uint8 RULE_SECOC=4
uint8 RULE_INTEGRITY=5      # checksum or alive-counter check (profile integrity:)
uint8 rule                  # RULE_* constant
uint32 arbitration_id       # CAN id of the offending frame
float64 residual            # measured value of the rule's test statistic [rule unit]
float64 threshold           # calibrated tolerance the residual exceeded [rule unit]
uint8 SEVERITY_LOW=0
uint8 SEVERITY_MEDIUM=1
uint8 SEVERITY_HIGH=2
uint8 severity              # SEVERITY_* constant
string detail               # short human-readable reason
