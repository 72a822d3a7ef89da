r"""Correction-augmented GMM policies (seed 001, Algorithm 1) as one :class:`~lfd_torch.eval.method.Method`.

Policy learning (offline, once; sec. II-B):

1. each demonstration's joint trajectory (all 7 joints: the teacher *tries* to hold joint 3 fixed,
   sec. III-B, and holds it at a slightly different angle in each demonstration, so it is modelled
   too) is aligned by DTW (:func:`lfd_torch.align.dtw_align`) to a template, the
   demonstration with the least total DTW cost to the others (:func:`lfd_torch.align.dtw_medoid`);
2. the aligned demonstrations are resampled to ``n_points`` (N) samples each and paired with the
   decaying variable ``x = 0 .. 1`` (linear in the template's time);
3. a GMM on ``[x, q_1, ..., q_7]`` (D = 8) by k-means(++)-initialised EM, K chosen by BIC
   from ``ks`` (:func:`lfd_torch.mixtures.select_gmm`). BIC here is ``-2 log L + n_p log N`` with N
   the number of fitted points: seed 001's eq. 2 prints ``log K``, which we read as a typo, as the
   core models do;
4. GMR (eq. 4-5) with ``x`` as the query gives the joint reference ``q(x)``; an episode plays
   ``x = k / (n_plan - 1)`` at env step ``k`` (``n_plan`` = the template's duration at the env's rate),
   through the env's joint impedance controller
   (``action_mode="joint"``). The robot's actual start is blended into the reference over the first
   ``start_blend`` of x (a minimum-jerk fade of the offset ``q_start - q(0)``).

Policy reinforcement (``learn``, sec. II-C; ``strategy="correction"``): training episodes (the
``insert_rotate_start`` starts, seeds apart from the evaluation's) go through the same
:func:`~lfd_torch.eval.rollout.run_episode` with ``stage="train"``. The env aborts at the first
unexpected collision (:mod:`lfd_torch.sim.tasks.insert_rotate`) and keeps the pose; the policy reads
``x~`` of the collision's policy step, the simulated :class:`Operator` returns the corrected joints
``y~`` at ``x~``, and one Gaussian is added (eq. 6-8, :func:`lfd_torch.mixtures.add_correction`:
``alpha``, ``sigma_x_form`` -- ``"variance"``, eq. 8 read literally, or ``"std"``, its ``x~^-`` /
``x~^+`` taken from the original K centres as eq. 8 says -- and ``sigma_y``,
None = the output variances of the component most responsible at ``x~``, the "position variance
allowed for the task" read off the demonstrations; a positive number = that variance [rad^2] on every
joint). Re-plan, repeat until an episode has no unexpected collision or ``max_corrections`` (8) are
spent (or ``budget.episodes``). An episode that ends short of the goal without any collision
(``failure_reason="not_seated"``) asks for a correction at ``x~ = 1`` too (``correct_not_seated``,
our extension: the paper's GMR "does not draw the robot to the target position" either, sec. III-B);
one that the env aborts without an unexpected collision (``excessive_force``) is corrected at the
abort's ``x~`` (:func:`stop_point`; until issue 13's tight run it was put at ``x~ = 1`` as well).
Note that with eq. 8's block-diagonal covariance ``Sigma_y`` does not
enter the GMR *mean* (eq. 4 has ``Sigma_yx = 0`` for the added component): it changes only eq. 5.

The episode life cycle (the training loop above, the plan playback, the collision bookkeeping and
the records) is :class:`~lfd_torch.policies.corrections_base.CorrectionLoopPolicy`, shared by the
joint-space and the target-frame policy; this module holds the model.

Baselines (the same class): ``strategy="redemonstration"`` -- at a collision, the teacher records one
more whole demonstration (:func:`~lfd_torch.sim.insert_rotate_teacher.record_insert_rotate_demonstrations`,
seeds apart from the set's) and the model is refitted from all of them (effort: demonstrated points
instead of corrections); ``strategy="none"`` -- no correction: one training roll-out of the fitted model.

Every training record has the metrics ``corrections_used`` (in the model of that episode),
``collision_x`` (the collision's ``x~``, NaN without one), ``collision_step``, ``demonstrations_used``,
``demonstrated_points`` (points of the demonstrations in the model), ``n_components`` (K incl. the
added ones), ``operator_wrong`` (1 when the operator's correction after this episode was a wrong one);
evaluation records carry the same numbers of the final model.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from lfd_torch.align import dtw_align, dtw_medoid, resample
from lfd_torch.data import DemonstrationSet
from lfd_torch.eval.method import (
    EnvRequirements,
    EpisodeContext,
    RunContext,
)
from lfd_torch.mixtures import GMM, add_correction, select_gmm
from lfd_torch.policies.corrections_base import (
    CorrectionLoopPolicy,
    RunSeeds,
    build_policy_config,
    stop_point,
)

__all__ = [
    "OperatorConfig",
    "Operator",
    "CorrectionPolicyConfig",
    "CorrectionGMMPolicy",
    "CorrectionEvent",
    "MOVING_JOINTS",
    "RunSeeds",
    "stop_point",
]

#: the joints the operator moves: all but joint 3 (index 2), which a person dragging the robot keeps
MOVING_JOINTS = (0, 1, 3, 4, 5, 6)
_FIXED = 2
_NJ = 7
STRATEGIES = ("correction", "redemonstration", "none")


def _check(cond: bool, name: str, what: str, value: Any) -> None:
    if not cond:
        raise ValueError(f"{name} must be {what}, got {value!r}")


def check_common_fields(cfg: Any, strategies: Sequence[str]) -> None:
    """Validate the fields both correction policies' configs share (strategy, N, K, eq. 6-8's
    options, the budget, the start blend); each config checks its own fields after this."""
    _check(cfg.strategy in strategies, "strategy", f"one of {list(strategies)}", cfg.strategy)
    _check(cfg.n_points >= 10, "n_points", ">= 10", cfg.n_points)
    _check(len(cfg.ks) > 0 and min(cfg.ks) >= 1, "ks", "a non-empty list of K >= 1", cfg.ks)
    _check(cfg.k is None or cfg.k >= 1, "k", "None or >= 1", cfg.k)
    _check(0.0 < cfg.alpha <= 1.0, "alpha", "in (0, 1]", cfg.alpha)
    _check(cfg.sigma_x_form in ("variance", "std"), "sigma_x_form", "'variance' or 'std'", cfg.sigma_x_form)
    _check(cfg.max_corrections >= 0, "max_corrections", ">= 0", cfg.max_corrections)
    _check(0.0 < cfg.start_blend <= 1.0, "start_blend", "in (0, 1]", cfg.start_blend)


@dataclass(frozen=True)
class OperatorConfig:
    """The simulated operator (see :class:`Operator`); results depend on these, so they are recorded.

    :param bias: fraction of the way from the collision pose to the ideal pose the operator stops
        short of (0 = reaches the ideal; default 0.25).
    :param noise_position: standard deviation [m] of the reached tip position per axis (default 0.5 mm).
    :param noise_yaw_deg: standard deviation of the reached lug yaw [deg] (default 0.5 deg).
    :param noise_joint: standard deviation [rad] of further per-joint noise on the six moving joints
        (default 0.5 mrad, ~0.3 mm at the tip).
    :param error_rate: per-episode chance that the correction is a wrong one (default 0.1).
    :param wrong_offset: a wrong correction aims at the ideal pose displaced by this [m] in a random
        horizontal direction (default 5 mm, beyond the 2 mm clearance).
    :param tie: [m] reference points within this of the nearest one count as equally near; the
        operator picks the one furthest along the reference (default 1 mm).
    """

    bias: float = 0.25
    noise_position: float = 0.0005
    noise_yaw_deg: float = 0.5
    noise_joint: float = 0.0005
    error_rate: float = 0.1
    wrong_offset: float = 0.005
    tie: float = 0.001

    def __post_init__(self) -> None:
        _check(0.0 <= self.bias < 1.0, "operator.bias", "in [0, 1)", self.bias)
        for name in ("noise_position", "noise_yaw_deg", "noise_joint", "wrong_offset"):
            v = getattr(self, name)
            _check(math.isfinite(v) and v >= 0, f"operator.{name}", ">= 0", v)
        _check(0.0 <= self.error_rate <= 1.0, "operator.error_rate", "in [0, 1]", self.error_rate)
        _check(self.tie >= 0, "operator.tie", ">= 0 m", self.tie)


@dataclass
class CorrectionEvent:
    """One correction: where it happened and what the operator did.

    :ivar episode: training episode. :ivar x_tilde: decaying variable. :ivar y_tilde: (7,) joints.
    :ivar tip_collision / tip_ideal / tip_reached: (3,) part-site positions (fixture frame) [m].
    :ivar yaw_collision / yaw_ideal / yaw_reached: lug yaw [rad]. :ivar wrong: a wrong correction.
    :ivar geom_pair: the colliding geoms. :ivar phase: the task phase at the collision.
    """

    episode: int
    x_tilde: float
    y_tilde: list[float]
    tip_collision: list[float]
    tip_ideal: list[float]
    tip_reached: list[float]
    yaw_collision: float
    yaw_ideal: float
    yaw_reached: float
    wrong: bool
    geom_pair: str
    phase: str


class Operator:
    """A person who "moves the robot to the right position at x~" (seed 001 sec. II-C), simulated.

    Model: the collision-free reference is the teacher's nominal motion without overshoot, trembling or
    hesitation (:func:`~lfd_torch.sim.insert_rotate_teacher.nominal_reference`). At a collision the
    robot stands at tip position ``p_c`` / lug yaw ``psi_c`` (fixture frame). The operator's ideal
    pose is the reference point nearest to it in tip position (where the part should be, seen from
    where it is; of the points within ``tie`` of the nearest, the one furthest along the reference, so
    that at a rotation -- where the tip stays put -- the operator turns the part on to the lock).
    The operator moves the part ``1 - bias`` of the way
    there (stopping short), with Gaussian noise ``noise_position`` per axis and ``noise_yaw_deg`` on the
    yaw; with probability ``error_rate`` (drawn once per episode) the target is wrong, the ideal pose
    displaced by ``wrong_offset`` in a random horizontal direction. The pose is turned into joints with
    joint 3 at its fixed value (kinesthetic: the operator drags the robot; IK from the collision
    configuration, joint 3 kept where it is), plus ``noise_joint`` per moving joint.

    :param env: the insert-and-rotate env (its frames; the reference is computed on it once).
    :param cfg: :class:`OperatorConfig`. :param seed: seed of the operator's draws (an int or a
        tuple of ints, as :func:`numpy.random.default_rng` takes). The policies pass
        ``(train_seed + 17, run seed)`` (:class:`RunSeeds`): each demonstration set's operator draws
        its own noise and wrong corrections.
    """

    def __init__(self, env: Any, cfg: OperatorConfig, seed: int | tuple[int, ...], joint3: float) -> None:
        from lfd_torch.sim.insert_rotate_teacher import nominal_reference

        self.env, self.cfg = env, cfg
        self.rng = np.random.default_rng(seed)
        self.joint3 = float(joint3)
        self.reference = nominal_reference(env, joint3=self.joint3)
        import mujoco

        self._scratch = mujoco.MjData(env.model)

    def correct(self, x_tilde: float, episode: int) -> tuple[np.ndarray, CorrectionEvent]:
        """The corrected joints ``y~`` (7,) for the robot's pose now (the collision).

        :returns: ``(y~, event)``.
        """
        from lfd_torch.sim.insert_rotate_teacher import ik_joint_fixed
        from lfd_torch.sim.tasks.base import quat_from_axis_angle

        env, c, rng = self.env, self.cfg, self.rng
        p_c = env.part_in_fixture().copy()
        yaw_c = env.lug_angle()
        ref = self.reference
        d = np.linalg.norm(ref["tip"] - p_c, axis=1)
        # the furthest point along the reference within ``tie`` of the nearest (the rotation keeps
        # the tip where it is: among equally near points the operator moves the part on, not back)
        i = int(np.flatnonzero(d <= d.min() + c.tie)[-1])
        p_star, yaw_star = ref["tip"][i].copy(), float(ref["yaw"][i])
        wrong = bool(rng.uniform() < c.error_rate)
        if wrong:
            a = rng.uniform(0.0, 2 * math.pi)
            p_star = p_star + c.wrong_offset * np.array([math.cos(a), math.sin(a), 0.0])
        k = 1.0 - c.bias
        p = p_c + k * (p_star - p_c) + rng.normal(0.0, c.noise_position, 3)
        yaw = yaw_c + k * (yaw_star - yaw_c) + math.radians(c.noise_yaw_deg) * rng.normal()
        pe, qe = env.fixture_to_ee_pose(p, quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), yaw))
        q_c = env.driver.joint_positions()
        q, _ = ik_joint_fixed(env.model, self._scratch, pe, qe, q_c, handles=env.driver.handles)
        y = q.copy()
        y[list(MOVING_JOINTS)] += rng.normal(0.0, c.noise_joint, len(MOVING_JOINTS))
        fc = env.first_collision
        ev = CorrectionEvent(
            episode=int(episode),
            x_tilde=float(x_tilde),
            y_tilde=[float(v) for v in y],
            tip_collision=[float(v) for v in p_c],
            tip_ideal=[float(v) for v in ref["tip"][i]],
            tip_reached=[float(v) for v in p],
            yaw_collision=float(yaw_c),
            yaw_ideal=float(yaw_star),
            yaw_reached=float(yaw),
            wrong=wrong,
            geom_pair="" if fc is None else f"{fc.geom1} / {fc.geom2}",
            phase=str(getattr(fc, "phase", "")),
        )
        return y, ev


@dataclass(frozen=True)
class CorrectionPolicyConfig:
    """Options of :class:`CorrectionGMMPolicy` (module docstring).

    :param strategy: ``"correction"`` (Algorithm 1), ``"redemonstration"`` or ``"none"``.
    :param n_points: N, samples per aligned demonstration. :param ks: candidate K for BIC.
    :param k: a fixed K instead of BIC (None: BIC). :param n_init: EM restarts per K.
    :param reg_covar: EM covariance floor (relative, see :class:`~lfd_torch.mixtures.GMM`).
    :param dtw_band: Sakoe-Chiba radius of the DTW (None: full).
    :param alpha: eq. 6's factor in (0, 1]. :param sigma_x_form: ``"variance"`` or ``"std"`` (eq. 8).
    :param sigma_y: None (the responsible component's output variances) or a variance [rad^2] > 0.
    :param max_corrections: the correction budget (re-demonstrations for that strategy).
    :param start_blend: share of x over which the start offset fades out.
    :param correct_not_seated: also ask for a correction when an episode ends short of the goal
        without a collision (an extension: Algorithm 1 corrects collisions only): at ``x~ = 1`` when
        not seated, at the abort's ``x~`` after an ``excessive_force`` abort (:func:`stop_point`).
    :param train_seed: base seed of the training starts and the operator (with the run seed:
        :class:`RunSeeds`). :param operator: :class:`OperatorConfig` fields.
    :param redemo_seed: base seed of re-demonstrations (with the run seed: :class:`RunSeeds`).
    """

    strategy: str = "correction"
    n_points: int = 200
    ks: tuple[int, ...] = tuple(range(1, 13))
    k: int | None = None
    n_init: int = 2
    reg_covar: float = 1e-4
    dtw_band: int | None = None
    alpha: float = 1.0
    sigma_x_form: str = "variance"
    sigma_y: float | None = None
    max_corrections: int = 8
    start_blend: float = 0.25
    correct_not_seated: bool = True
    train_seed: int = 300_000
    redemo_seed: int = 700_000
    operator: OperatorConfig = field(default_factory=OperatorConfig)

    def __post_init__(self) -> None:
        check_common_fields(self, STRATEGIES)
        _check(self.sigma_y is None or self.sigma_y > 0, "sigma_y", "None or > 0", self.sigma_y)


def _build_config(params: Mapping[str, Any]) -> CorrectionPolicyConfig:
    return build_policy_config(CorrectionPolicyConfig, params, "corrections")


class CorrectionGMMPolicy(CorrectionLoopPolicy):
    """Seed 001's joint-space GMM / GMR policy with local human corrections (module docstring).

    :param name: method name in the results. :param params: :class:`CorrectionPolicyConfig` fields
        (``operator`` as a mapping of :class:`OperatorConfig` fields).
    """

    def __init__(self, name: str | None = None, **params: Any) -> None:
        super().__init__()
        self.cfg = _build_config(params)
        self.name = (
            name
            or {"correction": "corrections", "redemonstration": "redemonstration", "none": "no_correction"}[
                self.cfg.strategy
            ]
        )
        self.gmm: GMM | None = None
        self.gmm_initial: GMM | None = None
        self._plan: np.ndarray | None = None  # (n_plan, 7) the GMR plan of ``_plan_model``
        self._plan_model: GMM | None = None
        self._redemos = 0
        self._history: list[np.ndarray] = []  # the GMR reference of every model (before / after)
        self._out: Path | None = None
        self._train_tips: list[np.ndarray] = []

    def env_requirements(self) -> EnvRequirements:
        return EnvRequirements(action_mode="joint")

    def begin_run(self, run: RunContext) -> None:
        super().begin_run(run)
        self._out = Path(run.output_dir)

    # ------------------------------------------------------------------ policy learning (sec. II-B)
    def fit(self, demos: DemonstrationSet) -> CorrectionGMMPolicy:
        """DTW -> resample to N -> k-means-initialised EM -> K by BIC (module docstring)."""
        if len(demos) < 1:
            raise ValueError("the corrections policy needs at least one demonstration")
        if demos[0].joint_positions is None or demos[0].joint_positions.shape[-1] != 7:
            raise ValueError("the corrections policy needs 7-joint joint_positions in the demonstrations")
        c = self.cfg
        qs = [d.joint_positions.to(torch.float64) for d in demos]
        self.joint3 = float(torch.cat([q[:, _FIXED] for q in qs]).mean())
        moving = qs
        t = 0 if len(moving) == 1 else dtw_medoid(moving, band=c.dtw_band, backend="torch")
        aligned, _ = dtw_align(moving, moving[t], band=c.dtw_band, backend="torch")  # (M, R, 7)
        data = resample(aligned, c.n_points)  # (M, N, 7)
        x = torch.linspace(0.0, 1.0, c.n_points, dtype=torch.float64)
        pts = torch.cat([x.expand(len(moving), -1).unsqueeze(-1), data], -1)  # (M, N, 8)
        self.data_x = pts.numpy()
        X = pts.reshape(-1, pts.shape[-1])
        if c.k is not None:
            gmm = GMM(n_components=c.k, reg_covar=c.reg_covar, n_init=c.n_init, seed=0).fit(X)
            self.bic_k = c.k
        else:
            sel = select_gmm(X, ks=[k for k in c.ks if k * 2 <= X.shape[0]], n_init=c.n_init,
                             reg_covar=c.reg_covar, seed=0, progress=False)  # fmt: skip
            gmm, self.bic_k = sel.model, sel.best_k
        self.gmm = self.gmm_initial = gmm
        fps = float(demos.fps)
        self.template_duration = (len(moving[t]) - 1) / fps
        self.demos = demos
        self._history = [self.reference(200)]
        return self

    def reference(self, n: int, gmm: GMM | None = None) -> np.ndarray:
        """GMR (eq. 4) on ``n`` points of ``x`` in [0, 1]: (n, 7) joints."""
        g = self.gmm if gmm is None else gmm
        if g is None:
            raise RuntimeError("the policy is not fitted: call fit (or learn) first")
        x = torch.linspace(0.0, 1.0, n, dtype=torch.float64)
        mean, _ = g.predict(x.unsqueeze(-1), [0], list(range(1, _NJ + 1)))
        return mean.detach().numpy().copy()

    # ------------------------------------------------------------------ policy reinforcement (sec. II-C)
    def _n_components(self) -> int:
        return 0 if self.gmm is None else self.gmm.n_components

    def _after_training_episode(self, trace: Any, env: Any) -> None:
        self._train_tips.append(np.asarray(self._tips, float))

    def _add_operator_correction(self, env: Any, event: CorrectionEvent, y_joints: np.ndarray) -> None:
        """One Gaussian (eq. 6-8) at ``(x~, y~)`` in joint space; the GMR reference kept for the plots."""
        c = self.cfg
        self.gmm = add_correction(
            self.gmm, event.x_tilde, torch.as_tensor(y_joints), alpha=c.alpha,
            sigma_y=None if c.sigma_y is None else torch.full((_NJ,), float(c.sigma_y)),
            sigma_x_form=c.sigma_x_form,  # type: ignore[arg-type]
            original_components=self.bic_k,
        )  # fmt: skip
        self._history.append(self.reference(200))

    def _revise(self, episode: int, demonstrations: DemonstrationSet) -> None:
        """``strategy="redemonstration"``: one more whole demonstration, then refit from all."""
        from lfd_torch.sim.insert_rotate_teacher import record_insert_rotate_demonstrations

        if self.cfg.strategy != "redemonstration":
            super()._revise(episode, demonstrations)
        assert self.demos is not None
        new = record_insert_rotate_demonstrations(
            1, self.run_seeds.redemo(episode), fps=float(demonstrations.fps)
        )
        self._redemos += 1
        history = self._history
        self.fit(DemonstrationSet([*self.demos, *new], fps=self.demos.fps, robot_type=self.demos.robot_type))
        self._history = [*history, self.reference(200)]  # (fit starts a new history)

    # ------------------------------------------------------------------ acting
    def reset(self, context: EpisodeContext) -> None:
        env = context.env
        if self._plan_model is not self.gmm or self._plan is None:
            self.n_plan = max(2, int(round(self.template_duration / env.dt)) + 1)
            self._plan = self.reference(self.n_plan)
            self._plan_model = self.gmm
        q0 = env.driver.joint_positions()
        off = q0 - self._plan[0]
        s = np.clip(np.linspace(0.0, 1.0, self.n_plan) / self.cfg.start_blend, 0.0, 1.0)
        fade = 1.0 - s**3 * (10 - 15 * s + 6 * s**2)
        self._episode_plan = self._plan + fade[:, None] * off
        self._begin_episode(env)

    def _extra_metrics(self) -> dict[str, float]:
        return {"redemonstrations_used": float(self._redemos)}

    # ------------------------------------------------------------------ outputs
    def component_views(self) -> list[Any]:
        """Fig. 4 / 6 style views for :func:`lfd_torch.eval.plots.plot_ellipsoids`: the Gaussians over
        ``(x, q_1, q_7)`` (q_7 turns the lug) before and after the corrections."""
        from lfd_torch.eval.plots import ComponentView

        if self.gmm is None or self.data_x is None:
            return []
        views = []
        for label, g in (("before corrections", self.gmm_initial), ("after corrections", self.gmm)):
            assert g is not None
            for dims, nm in (([0, 1, 7], "x, q1, q7"),):
                views.append(
                    ComponentView(
                        f"{label}: {nm} (K = {g.n_components})",
                        g.means[:, dims].detach().numpy(),
                        g.covariances[:, dims][:, :, dims].detach().numpy(),
                        [d[:, dims] for d in self.data_x],
                    )
                )
        return views

    def run_plots(self, output_dir: Path, traces: Mapping[str, Sequence[Any]]) -> list[Path]:
        """Fig. 6 (GMM and GMR in joint space before / after, added Gaussians marked) and Fig. 8 (the
        corrections and the trajectories in Cartesian space)."""
        from lfd_torch.policies.corrections_plots import plot_corrections_cartesian, plot_joint_space

        if self.gmm is None or self.data_x is None:
            return []
        out = [plot_joint_space(self, Path(output_dir) / "corrections_joint_space.png")]
        out.append(plot_corrections_cartesian(self, traces, Path(output_dir) / "corrections_cartesian.png"))
        return out

    def _extra_extensions(self) -> dict[str, Any]:
        return {"redemonstrations": self._redemos}


def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    return v


def with_operator(cfg: CorrectionPolicyConfig, **changes: Any) -> CorrectionPolicyConfig:
    """``cfg`` with operator fields changed (a new value; ``cfg`` unchanged)."""
    return replace(cfg, operator=replace(cfg.operator, **changes))
