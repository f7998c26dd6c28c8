"""SimDAT-AV supervisor: clock authority, lockstep barrier, forensic CAN bus, recorder, CLI."""
