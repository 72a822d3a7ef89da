"""One experiment run: demonstrations -> LeRobot dataset on disk -> learn -> roll out -> results + plots.

:func:`run_experiment` is what ``experiments/run.py`` calls inside every Hydra job (single run or one
job of a multirun). A run is one (method, seed) over the configured conditions, the same for every
method family (:class:`~lfd_torch.eval.method.Method`):

1. per-job process settings: torch threads, seeds of ``random`` / numpy / torch (also inside reused
   joblib workers);
2. resume: a ``results.json`` that is complete for the same config hash ends the job at once;
   evaluation episodes already logged in ``episodes.partial.jsonl`` by an interrupted run are not
   rolled out again (the learning stage runs again: the LfD policies refit, deterministically; a
   method that trains resumes from its own checkpoints and returns its training records);
3. ``cfg.dataset.n_demos`` demonstrations from the scripted teacher
   (:func:`lfd_torch.sim.record_demonstrations`, seeds ``seed * seed_stride + i``), written as a
   LeRobot v3.0 dataset to ``<run dir>/dataset`` and read back (the method only sees the read-back
   set); ``dataset.source=none``: no demonstrations;
4. the method (:func:`build_method`); the env is built from its
   :meth:`~lfd_torch.eval.method.Method.env_requirements` (:func:`make_env`);
5. ``method.learn(env_factory, demos, budget, callbacks)``: LfD policies fit; methods that interact
   return their training records (``stage="train"``), each also logged as it comes;
6. every condition's episodes (:mod:`lfd_torch.eval.conditions`) through
   :func:`~lfd_torch.eval.rollout.run_episode` with a tqdm bar;
7. ``results.json`` (:mod:`lfd_torch.eval.results`: training records first, in order, then the
   evaluation episodes), plots (trajectories and Gaussians for plan-making methods, the learning curve
   when there are training records), and the run's table printed.
"""

from __future__ import annotations

import datetime as _dt
import json
import logging
import random
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from tqdm.auto import tqdm

from lfd_torch.data import DemonstrationSet
from lfd_torch.eval.compare import summarize, to_markdown
from lfd_torch.eval.conditions import make_episode_specs
from lfd_torch.eval.config import validate_config
from lfd_torch.eval.method import Budget, EnvRequirements, Method, RunContext
from lfd_torch.eval.results import EpisodeRecord, PartialEpisodes, RunResults, config_hash, provenance
from lfd_torch.eval.rollout import EpisodeTrace, run_episode

__all__ = ["run_experiment", "build_method", "setup_job", "load_demonstrations", "make_env"]

log = logging.getLogger(__name__)


def setup_job(seed: int, torch_threads: int, deterministic: bool = False) -> None:
    """Seed ``random``, numpy and torch and set torch's threads (call at the start of every job)."""
    torch.set_num_threads(int(torch_threads))
    random.seed(seed)
    np.random.seed(seed % (2**32))
    torch.manual_seed(seed)
    if deterministic:
        torch.use_deterministic_algorithms(True)


def build_method(method: DictConfig | dict) -> Method:
    """``make_policy(name, **params)``, or ``target(**params)`` when ``method.target`` is set.

    :raises TypeError: the result is not a :class:`~lfd_torch.eval.method.Method`.
    """
    m = OmegaConf.to_container(method, resolve=True) if isinstance(method, DictConfig) else dict(method)
    params = dict(m.get("params") or {})
    target = m.get("target")
    if target:
        from hydra.utils import get_object

        obj = get_object(str(target).replace(":", "."))
        policy = obj(**params)
    else:
        from lfd_torch import policies

        make_policy = getattr(policies, "make_policy", None)
        if make_policy is None:
            raise RuntimeError("lfd_torch.policies.make_policy is not available in this installation")
        policy = make_policy(m["name"], **params)
    if not isinstance(policy, Method):
        raise TypeError(f"{type(policy).__name__} is not a lfd_torch.eval.method.Method")
    return policy


def successful_demonstrations(demos: DemonstrationSet) -> DemonstrationSet:
    """The demonstrations not marked failed (``success is not False``), in order: what a run fits with
    ``dataset.require_success`` (the default); ``demos`` itself when none is marked failed."""
    ok = [d for d in demos if d.success is not False]
    if len(ok) == len(demos):
        return demos
    return DemonstrationSet(ok, fps=demos.fps, robot_type=demos.robot_type)


def load_demonstrations(
    cfg: DictConfig, run_dir: Path
) -> tuple[DemonstrationSet | None, dict[str, Any], dict[str, float]]:
    """Record (or reuse) the demonstration set, write it as a LeRobot dataset and read it back
    (``dataset.source=none``: no demonstrations, ``(None, {"source": "none"}, {})``)."""
    timing: dict[str, float] = {}
    ds_cfg = cfg.dataset
    if ds_cfg.source == "none":
        return None, {"source": "none"}, timing
    if ds_cfg.source == "lerobot":
        if not ds_cfg.path:
            raise ValueError("dataset.source=lerobot needs dataset.path")
        t0 = time.perf_counter()
        demos = DemonstrationSet.from_lerobot(ds_cfg.path)
        timing["lerobot_io_s"] = time.perf_counter() - t0
        root = Path(ds_cfg.path)
    elif ds_cfg.source == "demonstrator":
        root = run_dir / "dataset"
        stamp_path = run_dir / "dataset.json"
        stamp = json.dumps(
            {
                "dataset": OmegaConf.to_container(ds_cfg, resolve=True),
                "task": cfg.env.task,
                "task_kwargs": OmegaConf.to_container(cfg.env.task_kwargs, resolve=True),
                "seed": int(cfg.seed),
            },
            sort_keys=True,
        )
        demos = None
        if (
            cfg.runtime.resume
            and (root / "meta" / "info.json").exists()
            and stamp_path.exists()
            and stamp_path.read_text() == stamp
        ):
            try:  # an interrupted run's dataset (written atomically, same settings) is reused
                t0 = time.perf_counter()
                demos = DemonstrationSet.from_lerobot(root)
                timing["lerobot_io_s"] = time.perf_counter() - t0
            except Exception:  # noqa: BLE001 - anything unreadable is recorded again
                demos = None
        teacher_path = run_dir / "dataset.teacher.json"
        teacher: dict[str, Any] = {}
        if demos is not None and teacher_path.exists():
            teacher = json.loads(teacher_path.read_text())
        if demos is None:
            from lfd_torch.sim import record_demonstrations

            t0 = time.perf_counter()
            recorded = record_demonstrations(
                cfg.env.task,
                int(ds_cfg.n_demos),
                seed=int(cfg.seed) * int(ds_cfg.seed_stride),
                fps=float(ds_cfg.fps),
                progress=bool(cfg.eval.progress),
                env_kwargs={"randomize_goal": bool(ds_cfg.randomize_goal)},
                hold_after_success=bool(ds_cfg.hold_after_success),
                task_kwargs=dict(cfg.env.task_kwargs),
                report=teacher,
            )
            timing["record_s"] = time.perf_counter() - t0
            teacher_path.write_text(json.dumps(teacher))
            t0 = time.perf_counter()
            recorded.to_lerobot(root, repo_id=ds_cfg.repo_id, overwrite=True)
            demos = DemonstrationSet.from_lerobot(root)
            timing["lerobot_io_s"] = time.perf_counter() - t0
            stamp_path.write_text(stamp)
    else:
        raise ValueError(f"dataset.source must be 'demonstrator', 'lerobot' or 'none', got {ds_cfg.source!r}")
    n_all = len(demos)
    n_ok = len(successful_demonstrations(demos))
    if ds_cfg.require_success:
        demos = successful_demonstrations(demos)
    info = {"path": str(root), "n_demos": n_all, "n_successful": n_ok, "n_used": len(demos)}
    if ds_cfg.source == "demonstrator" and teacher:
        # the teacher's clearances per demonstration and the discarded candidates (PCB task v1)
        info["teacher"] = teacher
    return demos, info, timing


def make_env(cfg: DictConfig, requirements: EnvRequirements | None = None) -> Any:
    """The rollout env (unwrapped): the task's Gymnasium id with the config's options, fixed goal,
    and the action / observation mode a method declares (:class:`~lfd_torch.eval.method.EnvRequirements`;
    None: the task's defaults).

    :raises ValueError: the requirements contradict ``env.task_kwargs``.
    """
    import gymnasium as gym

    import lfd_torch.sim  # noqa: F401 - registers the ids

    e = cfg.env
    kwargs: dict[str, Any] = dict(
        robot=e.robot,
        policy_rate=float(e.policy_rate),
        max_episode_time=float(e.max_episode_time),
        force_limit=float(e.force_limit),
        abort_on_collision=bool(e.abort_on_collision),
        randomize_goal=False,
    )
    kwargs.update(dict(e.task_kwargs))
    req = requirements or EnvRequirements()
    needed = dict(req.env_kwargs)
    if req.action_mode is not None:
        needed["action_mode"] = req.action_mode
    for key, value in needed.items():
        if key in kwargs and kwargs[key] != value:
            raise ValueError(
                f"the method needs {key}={value!r} but the experiment's env config sets {kwargs[key]!r}"
            )
        kwargs[key] = value
    env = gym.make(e.env_id, **kwargs)
    return env.unwrapped


def _plots(
    method: Method,
    demos: DemonstrationSet | None,
    traces: dict[str, list[EpisodeTrace]],
    train: list[EpisodeRecord],
    cfg: DictConfig,
    out: Path,
) -> list[str]:
    from lfd_torch.eval.plots import (
        component_views_of,
        plot_ellipsoids,
        plot_learning_curves,
        plot_trajectories,
    )

    notes = []
    name = str(cfg.method.name)
    demo_pos = [] if demos is None else [d.ee_position for d in demos]
    goal = demos[0].goal_pose.position if demos and demos[0].goal_pose is not None else None
    n = int(cfg.eval.plot_episodes)
    outlines = _fixture_outlines(cfg, method)
    for cond, tr in traces.items():
        tr = tr[:n]
        if not tr:
            continue
        ok = sum(t.record.success for t in tr)
        has_plan = all("generated" in t.data for t in tr)
        plot_trajectories(
            demo_pos,
            [t.data["generated"] for t in tr] if has_plan else [],
            out / f"trajectories_{cond}.png",
            executed=[t.executed for t in tr],
            goal=goal,
            title=f"{name}, seed {cfg.seed}, {cond}: {ok}/{len(tr)} plotted episodes succeeded",
            # the fixture stays at its nominal pose in these conditions (novel_goal moves it)
            outlines=outlines if cond in ("retrieval", "novel_initial") else (),
        )
    views = component_views_of(method)
    if views:
        plot_ellipsoids(views, out / "gaussians.png", title=f"{name}, seed {cfg.seed}")
    else:
        notes.append("gaussians.png skipped: the method exposes no Gaussians (component_views() hook)")
    if train:
        plot_learning_curves(
            [r.as_dict() for r in train], out / "learning_curve.png", title=f"{name}, seed {cfg.seed}"
        )
    return notes


def _fixture_outlines(cfg: DictConfig, method: Method) -> list[tuple[str, Any]]:
    """The task's x-z outlines of where the part cannot go (``cspace_outlines_xz``), shifted from the part
    site to the end-effector at the nominal fixture pose; [] for tasks without them."""
    try:
        env = make_env(cfg, method.env_requirements())
    except Exception:  # noqa: BLE001 - plots only
        return []
    try:
        if not hasattr(env, "cspace_outlines_xz"):
            return []
        env.reset(seed=0)
        shift = env.fixture_pos + np.array([0.0, 0.0, float(env.spec_scene.part_offset[2])])
        return [(label, line + shift[[0, 2]]) for label, line in env.cspace_outlines_xz()]
    finally:
        env.close()


class _PeriodicEvaluation:
    """``evaluate(n_train_episodes)`` of :class:`~lfd_torch.eval.method.RunContext`: rolls out
    ``eval.periodic.condition`` with ``eval.periodic.params`` through :func:`run_episode` (one env for
    all rounds, built on first use). Record ``i`` of the round after ``n`` training episodes has the
    condition ``"<condition>@training"`` (its own rows, apart from the final evaluation),
    ``episode = n * n_specs + i`` and ``extras["train_episodes"] = n``; each is logged for resuming,
    and a round an interrupted run already logged is not rolled out again."""

    def __init__(self, cfg, method, requirements, demos, settings, partial, done) -> None:
        self.cfg, self.method, self.requirements, self.demos = cfg, method, requirements, demos
        self.settings, self.partial = settings, partial
        per = cfg.eval.periodic
        self.condition = None if per.condition is None else str(per.condition)
        self.params = OmegaConf.to_container(per.params, resolve=True) or {}
        self.label = f"{self.condition}@training"
        self._done = {k: r for k, r in done.items() if k[0] == "eval" and k[1] == self.label}
        self._new: dict[tuple[str, str, int], EpisodeRecord] = {}
        self._env: Any = None
        self._specs: list[Any] | None = None
        self.wall_s = 0.0

    def __call__(self, n_train_episodes: int) -> list[EpisodeRecord]:
        from dataclasses import replace

        t0 = time.perf_counter()
        if self._env is None:
            self._env = make_env(self.cfg, self.requirements)
            self._specs = make_episode_specs(
                str(self.condition),
                env=self._env,
                demos=self.demos,
                run_seed=int(self.cfg.seed),
                **{**self.settings, **self.params},
            )
        assert self._specs is not None
        n = int(n_train_episodes)
        out = []
        for spec in self._specs:
            key = ("eval", self.label, n * len(self._specs) + spec.episode)
            rec = self._done.get(key) or self._new.get(key)
            if rec is None:
                rec = run_episode(
                    self._env,
                    self.method,
                    replace(
                        spec,
                        condition=self.label,
                        episode=key[2],
                        description={**spec.description, "train_episodes": n},
                    ),
                    seed=int(self.cfg.seed),
                    name=str(self.cfg.method.name),
                    settle_time=float(self.cfg.env.settle_time),
                ).record
                self.partial.append(rec)
            self._new[key] = rec
            out.append(rec)
        self.wall_s += time.perf_counter() - t0
        return out

    def records(self, max_train_episodes: int) -> list[EpisodeRecord]:
        """Every round's records (logged before an interruption or new), in the order of training."""
        allrec = {**self._done, **self._new}
        keep = [r for r in allrec.values() if int(r.extras.get("train_episodes", -1)) <= max_train_episodes]
        return sorted(keep, key=lambda r: r.episode)

    def close(self) -> None:
        if self._env is not None:
            self._env.close()
            self._env = None


def run_experiment(
    cfg: DictConfig,
    output_dir: str | Path,
    *,
    method_factory: Callable[[DictConfig], Method] | None = None,
) -> RunResults:
    """Run one (method, seed) of an experiment into ``output_dir`` (see the module docstring).

    :param cfg: the composed config (:class:`~lfd_torch.eval.config.ExperimentConfig` schema).
    :param output_dir: the run directory (Hydra's ``runtime.output_dir``).
    :param method_factory: builds the method from the config (default: :func:`build_method` of
        ``cfg.method``).
    :returns: the run's results (also written to ``output_dir/results.json``).
    """
    validate_config(cfg)  # before anything runs (also catches keys appended with `+key=`)
    out = Path(output_dir)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    setup_job(int(cfg.seed), int(cfg.runtime.torch_threads), bool(cfg.runtime.deterministic))
    resolved = OmegaConf.to_container(cfg, resolve=True)
    assert isinstance(resolved, dict)
    chash = config_hash(resolved)
    results_path = out / "results.json"
    if cfg.runtime.resume and results_path.exists():
        from lfd_torch.eval.results import load_results

        try:
            old = load_results(results_path)
        except (ValueError, OSError):
            old = {}
        if old.get("complete") and old.get("config_hash") == chash:
            log.info("complete results for this config exist, skipping: %s", results_path)
            eps = [EpisodeRecord.from_dict(e) for e in old["episodes"]]
            return RunResults(
                experiment=old["experiment"],
                method=old["method"],
                seed=old["seed"],
                config=old["config"],
                config_hash=chash,
                provenance=old["provenance"],
                complete=True,
                timing=old.get("timing", {}),
                dataset=old.get("dataset", {}),
                conditions=old.get("conditions", {}),
                episodes=eps,
                extensions={**old.get("extensions", {}), "skipped_as_complete": True},
            )
    OmegaConf.save(cfg, out / "resolved_config.yaml", resolve=True)
    res = RunResults(
        experiment=str(cfg.name),
        method=str(cfg.method.name),
        seed=int(cfg.seed),
        config=resolved,
        config_hash=chash,
        provenance=provenance(),
    )
    partial = PartialEpisodes(out / "episodes.partial.jsonl", chash)
    done = partial.load() if cfg.runtime.resume else {}
    if not cfg.runtime.resume and partial.path.exists():
        partial.path.unlink()

    demos, res.dataset, timing = load_demonstrations(cfg, out)
    res.timing.update(timing)
    method = (method_factory or (lambda c: build_method(c.method)))(cfg)
    name, seed = str(cfg.method.name), int(cfg.seed)
    requirements = method.env_requirements()

    ev = cfg.eval
    settings = {
        k: ev[k] for k in ("n_retrieval", "n_novel_initial", "n_novel_goal", "goal_offset_xy", "goal_yaw_deg")
    }
    settings["novel_seed"] = int(ev.novel_seed)

    t0 = time.perf_counter()
    periodic = _PeriodicEvaluation(cfg, method, requirements, demos, settings, partial, done)
    method.begin_run(
        RunContext(out, seed, periodic if periodic.condition else None, int(cfg.eval.periodic.every))
    )
    budget = Budget(**OmegaConf.to_container(cfg.budget, resolve=True))  # type: ignore[arg-type]
    try:
        train = method.learn(lambda: make_env(cfg, requirements), demos, budget, callbacks=[partial.append])
    finally:
        periodic.close()
    for rec in train:
        if rec.stage != "train":
            raise ValueError(f"{name}.learn returned a record with stage={rec.stage!r} (must be 'train')")
    res.episodes.extend(train)
    res.episodes.extend(periodic.records(max_train_episodes=len(train)))
    res.timing["learn_s"] = time.perf_counter() - t0
    res.timing["periodic_eval_s"] = periodic.wall_s

    env = make_env(cfg, requirements)
    t0 = time.perf_counter()
    traces: dict[str, list[EpisodeTrace]] = {}

    def roll(spec) -> EpisodeTrace:
        return run_episode(env, method, spec, seed=seed, name=name, settle_time=float(cfg.env.settle_time))

    try:
        for cond in ev.conditions:
            params = OmegaConf.to_container(ev.condition_params, resolve=True).get(cond) or {}
            specs = make_episode_specs(cond, env=env, demos=demos, run_seed=seed, **{**settings, **params})
            traces[cond] = []
            n_ok = 0
            bar = tqdm(specs, desc=f"{name} s{seed} {cond}", disable=not ev.progress, leave=False)
            for spec in bar:
                key = ("eval", cond, spec.episode)
                if key in done:
                    rec = done[key]
                    # re-roll only what is needed for the plots
                    if len(traces[cond]) < int(ev.plot_episodes) and ev.plots:
                        traces[cond].append(roll(spec))
                else:
                    tr = roll(spec)
                    rec = tr.record
                    partial.append(rec)
                    if len(traces[cond]) < int(ev.plot_episodes):
                        traces[cond].append(tr)
                res.episodes.append(rec)
                n_ok += rec.success
                bar.set_postfix(success=f"{n_ok}/{spec.episode + 1}")
            res.conditions[cond] = {"n_episodes": len(specs), "complete": True}
            res.write(results_path)  # partial results are visible while the run goes on
    finally:
        env.close()
    res.timing["rollout_s"] = time.perf_counter() - t0
    if ev.plots:
        t0 = time.perf_counter()
        notes = _plots(method, demos, traces, train, cfg, out)
        method.run_plots(out, traces)
        res.timing["plots_s"] = time.perf_counter() - t0
        if notes:
            res.extensions["notes"] = notes
    ext = method.run_extensions()
    if ext:
        res.extensions["method"] = ext
    res.timing["total_s"] = time.perf_counter() - t_start
    res.provenance["finished_at"] = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    res.complete = True
    res.write(results_path)
    table = to_markdown(summarize([{**e.as_dict(), "_complete": True} for e in res.episodes]))
    (out / "table.md").write_text(table)
    log.info("run finished in %.1f s -> %s\n%s", res.timing["total_s"], results_path, table)
    return res
