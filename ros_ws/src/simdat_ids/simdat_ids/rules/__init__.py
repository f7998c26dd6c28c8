"""The four rule sets of the paper (IV-C): periodicity, range, burst, kinematic consistency."""
