"""SimDAT-AV attack injection, physics-aware IDS node and offline evaluation."""
