"""From a finished run's results to the paper's summaries, figures and report."""
