"""The study's stages, in the order a run does them: train, fly, mask (S0-S4's
flights), select (the kept snapshots), optimum (B2), pilot (B3)."""
