"""Design tools: PSO gain tuning and the L1-norm condition of the L1 adaptive controller."""
