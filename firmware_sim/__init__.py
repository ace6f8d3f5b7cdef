"""The simulated arm that stands in for the hardware: rigid-body plant and, later, its drives."""
