"""The paper's study end to end (docs/study.md), one stage after another:

- train: S0's and S4's agents in one batch (stages.train), each keeping its best
  validated snapshot (stages.select);
- evaluate: S0 and S4 with their own cues, then S1-S3 with cues held on every
  S0 seed (stages.mask, flown by stages.fly), and B3, the classical pilot
  (stages.pilot);
- optimum: B2, the bound per evaluation start (stages.optimum);
- figures, the all-cue agent's flight animation (not for the tiny preset) and the
  report (analysis).

Each stage is recorded in the manifest when finished, so a resumed run redoes none.
Over several processes (sweeps.distributed) every process runs every stage that
computes, process 0 alone writes the files and draws the figures and the report,
and all meet at a barrier after each stage.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import jax
import numpy as np

from sweeps.analysis import aggregate, figures, report
from sweeps.distributed import is_main, is_multiprocess, sync
from sweeps.recipe import flight_env, learner_config
from sweeps.spec import EVAL_STARTS, StudySpec
from sweeps.stages import select
from sweeps.stages.fly import fly, merge, rows, trajectories
from sweeps.stages.mask import candidate_table, masking_flights, own_flights
from sweeps.stages.optimum import run_optimum
from sweeps.stages.pilot import pilot_flights
from sweeps.stages.train import BatchTrainer, train_all
from sweeps.storage.optimum_reuse import copy_optimum, optimum_source
from sweeps.storage.policies import load_policies, read_selection, save_policies
from sweeps.storage.results import write_csv, write_json
from sweeps.storage.rundir import RunDir, portable
from sweeps.storage.schema import (
    AGENT_TABLE,
    AGENTS,
    OPTIMUM,
    OPTIMUM_CSV,
    REPORT_STAGE,
    RESULTS_CSV,
    RESULTS_JSON,
    TRAJECTORIES,
    Flights,
    Results,
    Trajectories,
)

#: The all-cue agent's flights from these evaluation starts, animated in figures/.
ANIMATION = "flight_all_cue_agent.gif"
ANIMATION_STARTS = (0, 4)
ANIMATION_STRIDE = 2  # every 2nd 1 s step: about 50 frames, a few hundred KB


def record_devices(run: RunDir) -> None:
    """The devices (and processes) the run computes on, in its manifest."""
    run.manifest.devices = [str(d) for d in jax.devices()]
    if is_multiprocess():
        run.manifest.processes = jax.process_count()
    run.save()


Stage = tuple[str, Callable[[], object]]


def study_stages(run: RunDir, spec: StudySpec, on_chunk, evaluate, draw,
                 write_report, extra: tuple[Stage, ...] = ()) -> list[Stage]:
    """A study's stages in order: train, ``evaluate(run, spec)``, B2, the
    figures (``draw(path)``), ``extra``, the report (``write_report(path)``);
    drawing and writing on process 0."""
    return [("train", lambda: train_stage(run, spec, on_chunk)),
            ("evaluate", lambda: evaluate(run, spec)),
            ("optimum", lambda: optimum_stage(run, spec)),
            ("figures", lambda: is_main() and draw(Path(run.path))),
            *extra,
            (REPORT_STAGE, lambda: is_main() and write_report(Path(run.path)))]


def run_stages(run: RunDir, stages: list[Stage]) -> None:
    """Record the devices, then do every stage the manifest has not done."""
    record_devices(run)
    for name, do in stages:
        run_stage(run, name, do)


def run_paper(run: RunDir, spec: StudySpec,
              on_chunk: Callable[[int], None] | None = None) -> None:
    """Run (or continue) every stage of the study in ``run``'s folder."""
    # Tens of seconds of drawing: not in the quick tests; one process flies it, so
    # not in a multi-process run (its flights would need every process).
    animate = spec.preset != "tiny" and not is_multiprocess()
    extra = (("animation", lambda: _animation(run, spec)),) if animate else ()
    run_stages(run, study_stages(run, spec, on_chunk, _evaluate, figures.make_all,
                                 report.write_report, extra))


def run_train(run: RunDir, spec: StudySpec,
              on_chunk: Callable[[int], None] | None = None) -> dict:
    """Train (or continue) the agents of ``spec`` only (glider-sweep train);
    returns their selection (kept_chunk, validation_R per agent)."""
    record_devices(run)
    run_stage(run, "train", lambda: train_stage(run, spec, on_chunk))
    return read_selection(run.path / AGENTS)


def run_stage(run: RunDir, name: str, do: Callable[[], object]) -> None:
    """Do a stage unless the manifest has it done; record it and its seconds."""
    if run.done(name):
        return
    run.lap()
    do()
    run.finish(name, run.lap())  # since the last chunk, where it timed chunks
    sync(f"stage {name}")  # its files are written before any process reads them


def train_stage(run: RunDir, spec: StudySpec, on_chunk) -> None:
    """S0 + S4: train, snapshot after every chunk, save the kept policies."""
    trainer = BatchTrainer(spec)
    validator = select.Validator(spec, trainer.table)
    validated = select.snapshot_chunks(trainer.n_chunks, spec.snapshot)

    def snapshot(k: int, state) -> None:
        if k in validated:
            select.save_snapshot(run.path, k, state, validator)

    def chunk_saved(k: int) -> None:
        run.add_chunk_time("train")
        if on_chunk is not None:
            on_chunk(k)

    state, first = train_all(trainer, run.path, on_chunk=chunk_saved,
                             snapshot=snapshot)
    if not (run.path / AGENTS / AGENT_TABLE).is_file():
        kept, chunk, val_r = select.kept_policies(run.path, trainer.n_chunks, state,
                                                  spec.snapshot)
        save_policies(run.path / AGENTS, kept, spec, trainer.table, trainer.config,
                      selection={"kept_chunk": chunk.tolist(),
                                 "validation_R": val_r.tolist()})
    if first is not None:
        run.add_time("train_first_chunk_incl_compile", first)


def _evaluate(run: RunDir, spec: StudySpec) -> None:
    """S0-S4 and B3 from the evaluation starts: results.csv/.json, trajectories."""
    policy, table, _ = load_policies(run.path / AGENTS, learner_config)
    chosen = read_selection(run.path / AGENTS)
    key = jax.random.fold_in(jax.random.PRNGKey(spec.seed), 10_000)
    starts = spec.eval_starts
    own = own_flights(table, starts)  # S0, S4
    env = flight_env(spec)
    flown_own = fly(policy, own, key, env=env, label="S0+S4")
    own_rows = select.with_selection(rows(own, flown_own, table), chosen)
    best = aggregate.best_s0_agent(own_rows)
    # S1-S3 on every S0 seed, each holding cues at values from its own flights;
    # the figures show the kept seed, the report the spread over all.
    masked, seeds_candidates = [], {}
    for agent in sorted({r["agent"] for r in own_rows if r["stage"] == "S0"}):
        own_reference = trajectories(flown_own, _picks(own_rows, "S0", agent))
        seeds_candidates[agent] = candidate_table(own_reference, starts)
        masked.append(masking_flights(agent, seeds_candidates[agent], starts))
        if agent == best:
            reference = own_reference
    candidates = seeds_candidates[best]
    masked = merge(*masked)
    flown_masked = fly(policy, masked, jax.random.fold_in(key, 1), env=env,
                       label="S1-S3")
    pilot_rows, pilot = pilot_flights(starts, jax.random.fold_in(key, 2))  # B3
    all_rows = (own_rows
                + select.with_selection(rows(masked, flown_masked, table), chosen)
                + pilot_rows)
    write_csv(run.path / RESULTS_CSV, all_rows, overwrite=True)
    s4 = _picks(own_rows, "S4")
    Trajectories(
        reference=Flights.of(reference), reference_start=np.asarray(starts),
        s4=Flights.of(trajectories(flown_own, s4)),
        s4_agent=np.array([r["agent"] for r in own_rows if r["stage"] == "S4"]),
        b3=pilot, b3_start=np.asarray(starts), candidates=candidates,
        candidates_agent=np.array(list(seeds_candidates)),
        candidates_by_agent=np.stack(list(seeds_candidates.values())),
    ).save(run.path / TRAJECTORIES)
    results = Results(all_rows, best, aggregate.summaries(all_rows))
    write_json(run.path / RESULTS_JSON, results.to_json_obj())


def _picks(own_rows: list[dict], stage: str, agent: int | None = None) -> np.ndarray:
    """Which of the own-cue flights are of ``stage`` (and of ``agent``)."""
    return np.array([r["stage"] == stage and agent in (None, r["agent"])
                     for r in own_rows])


def optimum_stage(run: RunDir, spec: StudySpec) -> None:
    """B2: the reachable bound from each evaluation start (run/optimum/)."""
    folder = run.path / OPTIMUM
    if (folder / OPTIMUM_CSV).is_file():  # written by an attempt killed after it
        return
    starts = [EVAL_STARTS[s] for s in spec.eval_starts]
    source = optimum_source(spec, starts, [str(d) for d in jax.devices()])
    if source is not None and source.resolve() != run.path.resolve():
        if is_main():  # the same bits as computing it (sweeps.storage.optimum_reuse)
            copy_optimum(source, folder)
        run.manifest.built_on[OPTIMUM] = portable(source)
        run.save()
        sync(f"optimum: taken from {source}")
        return
    run_optimum(folder, restarts=spec.optimum_restarts,
                iterations=spec.optimum_iterations,
                fine_iterations=spec.optimum_fine_iterations, key_seed=spec.seed,
                starts=starts)


def _animation(run: RunDir, spec: StudySpec) -> None:
    """figures/flight_all_cue_agent.gif: S0's kept agent from two evaluation
    starts in 3-D (analysis.animation, as glider-sweep animate draws it)."""
    from sweeps.analysis import animation

    out = run.path / figures.FIGURES / ANIMATION
    if out.is_file():  # written by an attempt killed after it
        return
    policy, table, _ = load_policies(run.path / AGENTS, learner_config)
    best = Results.read(run.path).best_s0_agent
    starts = [s for s in ANIMATION_STARTS if s in spec.eval_starts]
    key = jax.random.fold_in(jax.random.PRNGKey(spec.seed), 20_000)
    flights, updraft = animation.fly_agent(policy, table, best, starts, key,
                                           env=flight_env(spec))
    animation.render(flights, updraft, out, f"The all-cue agent (S0, agent {best}) "
                     "in the paper's updraft", stride=ANIMATION_STRIDE, dpi=80)
