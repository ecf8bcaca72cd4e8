"""What a run keeps on disk: the run folder, results, policies, checkpoints,
progress, and the one atomic write they all go through.

Over several processes (sweeps.distributed) only process 0 writes: the writers
here return at once on the others (checkpoints and saved policies are written by
all together), and a caller that reads back what process 0 wrote first waits at a
sweeps.distributed.sync barrier."""
