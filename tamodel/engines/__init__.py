"""Verification engines over the model network: Z3 BMC and induction."""
