"""What a run keeps on disk: the run folder, results, policies, checkpoints,
progress, and the one atomic write they all go through."""
