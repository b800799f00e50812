"""Tests of stage 2: robot models and symbolic kinematics."""
