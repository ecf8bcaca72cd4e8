"""The full combinatorial study (B1, docs/study.md) end to end:

- train: the 91 cue sets' agents (spec.full_cue_sets, 819 at the full preset) in
  one compiled, sharded batch, each keeping its best validated snapshot (the
  paper study's train stage, study.train_stage);
- evaluate: every agent with its own cues from the evaluation starts;
- optimum: B2, the bound per evaluation start (for the fractions);
- figures and report (analysis.combinatorial, its figures and its report).

Stages are recorded in the manifest as in the paper's study, so a resumed run
redoes none and a killed one continues from its newest checkpoint.
"""

from __future__ import annotations

import jax

from sweeps.analysis import combinatorial_figures, combinatorial_report
from sweeps.recipe import flight_env, learner_config
from sweeps.spec import StudySpec
from sweeps.stages import select
from sweeps.stages.fly import fly, rows
from sweeps.stages.mask import own_cue_flights
from sweeps.storage.policies import load_policies, read_selection
from sweeps.storage.results import write_csv
from sweeps.storage.rundir import RunDir
from sweeps.storage.schema import RESULTS_CSV
from sweeps.study import AGENTS, run_stages, study_stages


def run_full(run: RunDir, spec: StudySpec, on_chunk=None) -> None:
    """Run (or continue) every stage of B1 in ``run``'s folder."""
    run_stages(run, study_stages(run, spec, on_chunk, evaluate_stage,
                                 combinatorial_figures.make_all,
                                 combinatorial_report.write_report))


def evaluate_stage(run: RunDir, spec: StudySpec) -> None:
    """Every kept agent with its own cues from the evaluation starts: results.csv
    (stage B1, one row per agent and start, with its kept chunk)."""
    policy, table, _ = load_policies(run.path / AGENTS, learner_config)
    chosen = read_selection(run.path / AGENTS)
    batch = own_cue_flights(table, range(len(table)), spec.group, spec.eval_starts)
    key = jax.random.fold_in(jax.random.PRNGKey(spec.seed), 10_000)
    flown = fly(policy, batch, key, env=flight_env(spec), label=spec.group)
    write_csv(run.path / RESULTS_CSV,
              select.with_selection(rows(batch, flown, table), chosen),
              overwrite=True)
