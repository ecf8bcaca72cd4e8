"""The full combinatorial study (B1, docs/study.md) end to end:

- train: the 91 cue sets' agents (spec.full_cue_sets, 819 at the full preset) in
  one compiled, sharded batch, each keeping its best validated snapshot (the
  paper study's train stage, study.train_stage);
- evaluate: every agent with its own cues from the evaluation starts;
- optimum: B2, the bound per evaluation start (for the fractions);
- figures; trained in real air, s5: every agent in S5's conditions (robust/);
- the report (analysis.combinatorial, its figures and its report).

Stages are recorded in the manifest as in the paper's study, so a resumed run
redoes none and a killed one continues from its newest checkpoint.
"""

from __future__ import annotations

from pathlib import Path

import jax

from sweeps.analysis import combinatorial_figures, combinatorial_report
from sweeps.recipe import flight_env, learner_config
from sweeps.robust_study import STAGE as ROBUST
from sweeps.robust_study import reference_spec, run_robust
from sweeps.spec import StudySpec
from sweeps.stages import select
from sweeps.stages.fly import fly, rows
from sweeps.stages.mask import own_cue_flights
from sweeps.storage.policies import load_policies, read_selection
from sweeps.storage.results import write_csv
from sweeps.storage.rundir import RunDir, portable
from sweeps.storage.schema import RESULTS_CSV, S5_FOLDER, robust_built_on
from sweeps.study import AGENTS, record_devices, run_stages, study_stages

#: S5's reference for agents trained in real air: the fair reference of the
#: real-air preset's S5 (searched, warm-started and refined), taken whole.
REAL_AIR_REFERENCE = Path(__file__).resolve().parents[1] / "docs/real-air-run/robust"


def run_full(run: RunDir, spec: StudySpec, on_chunk=None) -> None:
    """Run (or continue) every stage of B1 in ``run``'s folder; trained in real
    air, S5 of its agents too (s5_stage)."""
    extra = (("s5", lambda: s5_stage(run, spec)),) if spec.air == "real" else ()
    run_stages(run, study_stages(run, spec, on_chunk, evaluate_stage,
                                 combinatorial_figures.make_all,
                                 combinatorial_report.write_report, extra))


def s5_spec(run: RunDir) -> dict:
    """The spec of ``run``'s S5 folder (S5_FOLDER): its agents in every
    condition against REAL_AIR_REFERENCE's reference."""
    return reference_spec(portable(run.path), portable(REAL_AIR_REFERENCE))


def s5_stage(run: RunDir, spec: StudySpec) -> None:
    """S5 of the kept agents in every condition, in S5_FOLDER (a robust folder of
    its own, resumed where it stopped): REAL_AIR_REFERENCE's reference raised to
    these flights, so no B2 is searched (sweeps.robust_study)."""
    path, s5 = run.path / S5_FOLDER, s5_spec(run)
    dirty = run.manifest.allow_dirty
    nested = (RunDir.open(path, ROBUST, s5, allow_dirty=dirty) if path.exists()
              else RunDir.create(path, ROBUST, s5, allow_dirty=dirty))
    nested.manifest.built_on = robust_built_on(s5)
    record_devices(nested)
    run_robust(nested, s5)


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
