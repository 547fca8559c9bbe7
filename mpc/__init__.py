"""Onboard nonlinear MPC of VSCMG slews (docs/mpc.md)."""
