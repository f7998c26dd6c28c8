"""System identification from benign CAN logs (``simdat identify``): vehicle and network."""
