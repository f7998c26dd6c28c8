"""SimDAT-AV virtual vehicle: scenario backend, powertrain, brake and sensor ECUs."""
