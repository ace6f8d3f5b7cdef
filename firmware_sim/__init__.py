"""The simulated arm that stands in for the hardware: rigid-body plant, CiA 402 drives, bus."""
