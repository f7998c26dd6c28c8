"""System identification from benign CAN logs (``simdat identify``, issue 15): vehicle
(gear ratios, tyre scale, converter/clutch slip states, signal dynamics) and network (per-id
period, send type, jitter, skew, DLC, counters, checksums), and the IDS profile and vehicle
preset they are written to."""
