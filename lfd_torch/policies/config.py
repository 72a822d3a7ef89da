"""Dataclass configurations of the LfD policies (Hydra structured configs mirror these one to one).

Only plain types (``int``, ``float``, ``bool``, ``str``, ``Optional``, ``list``) and nested dataclasses,
so ``hydra.core.config_store.ConfigStore.store(node=TwoPhaseConfig)`` type-checks a YAML override
before anything runs. :func:`build_config` turns a (nested) mapping into the dataclass and rejects
unknown keys, so ``make_policy("two_phase", tracking={"threshold": 1e-4})`` fails loudly on a typo.

Units: metres, seconds, newtons, newton-metres, N/m for stiffness.

Each dataclass checks its value ranges in ``__post_init__`` (``ValueError`` starting with the field
name; :func:`build_config` prefixes the names of nested fields, ``band.beta must be > 0 ...``), so a
bad value fails when the config is built, before anything is fitted or rolled out.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, TypeVar

__all__ = [
    "CRITERIA",
    "POLICY_CONFIGS",
    "ModelSelectionConfig",
    "SegmentationConfig",
    "AlignmentConfig",
    "TrackingConfig",
    "WrenchBandConfig",
    "TwoPhaseConfig",
    "TPGMMBaselineConfig",
    "TPGMMK8Config",
    "TPGMMK13Config",
    "TPGMMBICConfig",
    "build_config",
    "require",
    "require_positive",
    "require_non_negative",
]


def require(ok: bool, key: str, rule: str, value: Any) -> None:
    """Raise ``ValueError("<key> must be <rule>, got <value>")`` unless ``ok`` (the config value checks
    of the policies and of the experiments, :mod:`lfd_torch.eval.config`)."""
    if not ok:
        raise ValueError(f"{key} must be {rule}, got {value!r}")


def require_positive(key: str, value: float) -> None:
    """``value > 0`` and finite, else ``ValueError`` naming ``key``."""
    require(math.isfinite(value) and value > 0, key, "> 0 (and finite)", value)


def require_non_negative(key: str, value: float) -> None:
    """``value >= 0`` and finite, else ``ValueError`` naming ``key``."""
    require(math.isfinite(value) and value >= 0, key, ">= 0 (and finite)", value)


#: K selection criteria of :func:`lfd_torch.mixtures.select_gmm` / ``select_tpgmm``
CRITERIA = ("bic", "aic", "heldout")


def _check_mixture_fit(obj: Any) -> None:
    """The fields of a mixture fit: ``k`` (None = selected by ``criterion`` over ``ks``), ``ks``,
    ``criterion``, ``n_init``, ``reg_covar``, ``max_iter``."""
    require(obj.k is None or obj.k >= 1, "k", ">= 1 or null (selected by criterion over ks)", obj.k)
    require(obj.criterion in CRITERIA, "criterion", f"one of {list(CRITERIA)}", obj.criterion)
    require(len(obj.ks) > 0, "ks", "at least one candidate K", obj.ks)
    require(all(k >= 1 for k in obj.ks), "ks", "candidates >= 1", obj.ks)
    require(obj.n_init >= 1, "n_init", ">= 1", obj.n_init)
    require_non_negative("reg_covar", obj.reg_covar)
    require(obj.max_iter >= 1, "max_iter", ">= 1", obj.max_iter)


@dataclass
class ModelSelectionConfig:
    """Number of Gaussians K of one mixture: fixed (``k``) or selected over ``ks`` (``k=None``).

    :ivar k: fixed K, or None to select it by ``criterion`` (seed 000 sec. 3.3: BIC).
    :ivar ks: candidates of the sweep (those above the data's limit are dropped: N points for
        BIC / AIC, the smallest leave-one-demonstration-out training set for ``"heldout"``).
    :ivar criterion: ``"bic"`` (default, the paper's), ``"aic"``, or ``"heldout"``: the
        leave-one-demonstration-out predictive log-likelihood per point, which does not depend on how
        densely the demonstrations are resampled (:mod:`lfd_torch.mixtures.selection`).
    :ivar n_init: k-means++ restarts per candidate.
    :ivar reg_covar: covariance floor relative to each dimension's variance (``reg_scale="variance"``).
    :ivar max_iter: EM iterations at most.  :ivar seed: seed of the k-means++ initialisation.
    """

    k: int | None = None
    ks: list[int] = field(default_factory=lambda: list(range(1, 13)))
    criterion: str = "bic"
    n_init: int = 3
    reg_covar: float = 1e-4
    max_iter: int = 200
    seed: int = 0

    def __post_init__(self) -> None:
        _check_mixture_fit(self)


@dataclass
class SegmentationConfig:
    """Phase separation (seed 000 sec. 3.1).

    :ivar source: ``"labels"`` (the demonstrator's phase labels and measured switch pose) or ``"auto"``
        (:func:`lfd_torch.align.segmentation.segment_two_phases` on velocity / acceleration).
    :ivar smooth_s, min_fraction: passed to the automatic segmentation.
    :ivar features: which features the automatic segmentation uses.
    :ivar still_speed: rest speed [m/s] below which leading / trailing samples are not searched.
    """

    source: str = "labels"
    smooth_s: float = 0.05
    min_fraction: float = 0.1
    still_speed: float = 2e-3
    features: list[str] = field(default_factory=lambda: ["speed", "acceleration"])


@dataclass
class AlignmentConfig:
    """Per-phase temporal alignment (seed 000 sec. 3.1) and resampling.

    :ivar dtw: align each phase's demos by DTW to the medoid demo before resampling.
    :ivar band: Sakoe-Chiba radius as a fraction of the longest segment (None = full matrix).
    :ivar backend: DTW back end (``"torch"``, ``"tslearn"``, ``"auto"``).
    """

    dtw: bool = True
    band: float | None = None
    backend: str = "torch"


@dataclass
class TrackingConfig:
    """Point-by-point tracking of the plan (seed 000 sec. 3.2).

    :ivar threshold: advance to the next point once ``||p_plan - p_measured|| < threshold`` [m]
        (0.2 mm in the paper).
    :ivar timeout_s: ... or once the point has been commanded this long [s] (contact cannot deadlock
        the tracker; the paper has no timeout).
    :ivar d_pos: translational damping [N s/m]; ``k_ori = sqrt(k_pos)``, ``d_ori = sqrt(d_pos)``
        (seed 000 sec. 3.2).
    """

    threshold: float = 2e-4
    timeout_s: float = 0.1
    d_pos: float = 100.0

    def __post_init__(self) -> None:
        require_positive("threshold", self.threshold)
        require_positive("timeout_s", self.timeout_s)
        require_non_negative("d_pos", self.d_pos)


@dataclass
class WrenchBandConfig:
    """Wrench feed-forward and safety band (seed 000 sec. 2.2.3, eq. 8).

    The band is ``|v_i^T (w_measured - w_hat)| <= beta sqrt(lambda_i)`` for every eigenpair
    ``(lambda_i, v_i)`` of the predicted wrench covariance plus the noise floor
    ``diag(force_noise^2 I3, torque_noise^2 I3)``; see :func:`lfd_torch.policies.wrench.wrench_band`.

    :ivar enabled: check the band (stop with ``stop_reason="wrench_band"`` when left).
    :ivar beta: band width in standard deviations (the paper: beta > 1).
    :ivar force_noise: noise floor std of the force [N].  :ivar torque_noise: of the moment [N m].
    :ivar blocks: ``"force_torque"`` (eigenbasis of the force and of the moment block separately, so
        no eigenvector mixes N with N m; default) or ``"full"`` (the 6x6 covariance as the issue writes).
    :ivar covariance: GMR covariance form, ``"exact"`` (mixture covariance, includes the spread of the
        component means; default) or ``"sum_h2"`` (the paper's eq. 8 ``sum_k h_k^2 Sigma_k``).
    :ivar start: when the band (and the feed-forward) becomes active: ``"phase"`` (plan points of the
        assembling phase, the two-phase method) or ``"contact"`` (from the first measured ``|f| >
        contact_force``, the baselines).
    :ivar contact_force: contact detection threshold [N].
    :ivar patience: consecutive violating commands before stopping (1 = stop at the first).
    :ivar feedforward: send the predicted wrench as the controller's feed-forward term while active.
    :ivar ff_scale: scale of the feed-forward term.
    :ivar query_period_s: re-query the wrench GMR at the measured position at most this often [s]
        (0 = every command).
    """

    enabled: bool = True
    beta: float = 3.0
    force_noise: float = 1.0
    torque_noise: float = 0.1
    blocks: str = "force_torque"
    covariance: str = "exact"
    start: str = "phase"
    contact_force: float = 1.0
    patience: int = 1
    feedforward: bool = True
    ff_scale: float = 1.0
    query_period_s: float = 0.0

    def __post_init__(self) -> None:
        require_positive("beta", self.beta)
        require_non_negative("force_noise", self.force_noise)
        require_non_negative("torque_noise", self.torque_noise)
        require_non_negative("contact_force", self.contact_force)
        require_non_negative("query_period_s", self.query_period_s)
        require(math.isfinite(self.ff_scale), "ff_scale", "finite", self.ff_scale)
        require(self.patience >= 1, "patience", ">= 1", self.patience)


@dataclass
class PolicyCommonConfig:
    """What the two-phase policy and the single TP-GMM baselines share (same orientation / wrench
    policies, tracking and band, for fairness as in seed 000 sec. 3.3).

    :ivar segmentation: phase separation.  :ivar alignment: DTW alignment and resampling.
    :ivar orientation: K of the tangent-space orientation GMM(s).  :ivar wrench: K of the wrench GMM.
    :ivar frame_weights: alpha-TP-GMR (seed 000 eq. 4) for the (approaching) trajectory model.
    :ivar frame_weight_norm: ``"fro"`` or ``"spectral"`` (see ``frame_weights_from_demos``).
    :ivar fusion: TP-GMR fusion order, ``"outputs"`` (seed 000 eq. 3) or ``"components"``.
    :ivar orientation_mode: ``"plan"`` (orientation precomputed along the plan, as the paper's
        experiment) or ``"online"`` (re-queried from the measured position, eq. 7).
    :ivar requery_period_s: online orientation re-query period [s] (0 = every command).
    :ivar tracking: point-by-point tracking.  :ivar band: the wrench safety band.
    """

    segmentation: SegmentationConfig = field(default_factory=SegmentationConfig)
    alignment: AlignmentConfig = field(default_factory=AlignmentConfig)
    orientation: ModelSelectionConfig = field(
        default_factory=lambda: ModelSelectionConfig(ks=list(range(1, 9)))
    )
    wrench: ModelSelectionConfig = field(default_factory=lambda: ModelSelectionConfig(ks=list(range(1, 9))))
    frame_weights: bool = True
    frame_weight_norm: str = "fro"
    fusion: str = "outputs"
    orientation_mode: str = "plan"
    requery_period_s: float = 0.0
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
    band: WrenchBandConfig = field(default_factory=WrenchBandConfig)

    def __post_init__(self) -> None:
        require_non_negative("requery_period_s", self.requery_period_s)


@dataclass
class TwoPhaseConfig(PolicyCommonConfig):
    """The two-phase framework of seed 000 (approaching + assembling policies, switch strategy).

    :ivar n_approach: points of the generated approaching trajectory (phase grid ``t in [0, 1]``).
    :ivar n_assembly: points of the generated assembling trajectory.
    :ivar approach: K of the approaching TP-GMM (BIC by default; the paper got 8).
    :ivar assembly: K of the assembling TP-GMM (BIC by default; the paper got 5).
    :ivar frame_weights: alpha-TP-GMR for the approaching policy (seed 000 eq. 4); the assembling
        policy always uses alpha = 1. Other shared fields: :class:`PolicyCommonConfig`.
    :ivar pre_frame_training: pre-assembly frame of each demo when fitting: ``"measured"`` (its own
        measured switch pose) or ``"composed"`` (the eq. 9 average composed with its goal).
    :ivar pre_frame_method: ``"relative"`` (average ``T_goal^-1 T_pre`` over demos; right when goals
        vary) or ``"absolute"`` (the paper's eq. 9: average the absolute poses, then ``A_pre / b_pre``).
    :ivar bridge_points: points interpolated between the cutting points; None = ``n~_ass`` (the index
        of the assembling cutting point, seed 000 sec. 2.2.1).
    :ivar k_pos_approaching / k_pos_assembling: stiffness per phase [N/m] (seed 000 sec. 3.2).
    """

    n_approach: int = 100
    n_assembly: int = 100
    approach: ModelSelectionConfig = field(default_factory=ModelSelectionConfig)
    assembly: ModelSelectionConfig = field(default_factory=ModelSelectionConfig)
    pre_frame_training: str = "measured"
    pre_frame_method: str = "relative"
    bridge_points: int | None = None
    k_pos_approaching: float = 6000.0
    k_pos_assembling: float = 3000.0

    def __post_init__(self) -> None:
        super().__post_init__()
        require(self.n_approach >= 2, "n_approach", ">= 2", self.n_approach)
        require(self.n_assembly >= 2, "n_assembly", ">= 2", self.n_assembly)
        require(
            self.bridge_points is None or self.bridge_points >= 0,
            "bridge_points",
            ">= 0 or null",
            self.bridge_points,
        )
        require_positive("k_pos_approaching", self.k_pos_approaching)
        require_positive("k_pos_assembling", self.k_pos_assembling)


@dataclass
class TPGMMBaselineConfig(PolicyCommonConfig):
    """A single alpha-TP-GMR policy over the whole task (seed 000 sec. 3.3 baselines).

    Frames: initial and goal; orientation and wrench GMMs in the goal frame, fitted on the whole task
    (a baseline has no phase separation); the wrench band from the first contact.

    :ivar k: fixed K (8 or 13 in the paper) or None to select it over ``ks``.
    :ivar ks: candidates.  :ivar criterion: ``"bic"`` (default), ``"aic"`` or ``"heldout"``
        (:class:`ModelSelectionConfig`).
    :ivar n_points: points of the generated trajectory (default ``n_approach + n_assembly`` of the
        two-phase method, so path lengths compare at the same resolution).
    :ivar k_pos: the one stiffness used throughout [N/m]. Default 3000 (the compliant, assembling
        set): the baselines cannot switch gains (no pre-assembly pose), and the stiff set would make
        every contact of the insertion harder on them.
    :ivar wrench_data: data of the wrench GMM: ``"assembling"`` (default; the proposed wrench policy,
        fitted on the assembling phase -- seed 000 sec. 3.3 uses "the proposed orientation and wrench
        policy" for the baselines for fairness; needs phase labels or ``segmentation.source="auto"``)
        or ``"whole"`` (the whole demonstrations, no phase knowledge at all).
    """

    k: int | None = 8
    ks: list[int] = field(default_factory=lambda: list(range(1, 16)))
    criterion: str = "bic"
    n_init: int = 3
    reg_covar: float = 1e-4
    max_iter: int = 200
    seed: int = 0
    n_points: int = 200
    k_pos: float = 3000.0
    wrench_data: str = "assembling"
    band: WrenchBandConfig = field(default_factory=lambda: WrenchBandConfig(start="contact"))

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_mixture_fit(self)
        require(self.n_points >= 2, "n_points", ">= 2", self.n_points)
        require_positive("k_pos", self.k_pos)


@dataclass
class TPGMMK8Config(TPGMMBaselineConfig):
    """``tpgmm_k8``: K = 8 (the paper's under-fitting baseline)."""

    k: int | None = 8


@dataclass
class TPGMMK13Config(TPGMMBaselineConfig):
    """``tpgmm_k13``: K = 13 (= 8 + 5, the paper's redundant-motion baseline)."""

    k: int | None = 13


@dataclass
class TPGMMBICConfig(TPGMMBaselineConfig):
    """``tpgmm_bic``: K selected over ``ks`` (by BIC unless ``criterion`` says otherwise)."""

    k: int | None = None


C = TypeVar("C")


def build_config(cls: type[C], values: Any = None, **overrides: Any) -> C:
    """Build config dataclass ``cls`` from a mapping / dataclass / None plus keyword overrides.

    Nested dataclass fields accept mappings (merged over *that field's* default, so
    ``make_policy("tpgmm_k8", band={"beta": 5})`` keeps the baselines' ``band.start = "contact"``) or
    instances. OmegaConf
    ``DictConfig`` objects work (they are mappings). Unknown keys raise ``TypeError`` naming them.
    """
    if not (isinstance(cls, type) and dataclasses.is_dataclass(cls)):
        raise TypeError(f"{cls!r} is not a config dataclass")
    base: dict[str, Any] = {}
    if dataclasses.is_dataclass(values) and not isinstance(values, type):
        base = {f.name: getattr(values, f.name) for f in dataclasses.fields(values)}
    elif isinstance(values, Mapping):
        base = dict(values)
    elif values is not None:
        raise TypeError(f"config values must be a mapping or a dataclass, got {type(values).__name__}")
    base.update(overrides)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(base) - set(fields))
    if unknown:
        raise TypeError(f"unknown option(s) {unknown} for {cls.__name__}; known: {sorted(fields)}")
    kwargs: dict[str, Any] = {}
    for name, value in base.items():
        default = _nested_default(cls, name)
        if default is not None:
            try:
                if isinstance(value, Mapping):  # merged over this field's own default (e.g. band.start)
                    value = build_config(type(default), default, **dict(value))
                else:
                    value = build_config(type(default), value)
            except ValueError as err:  # a nested value check: name the field's path
                raise ValueError(f"{name}.{err}") from err
        elif isinstance(value, (list, tuple)) or type(value).__name__ == "ListConfig":
            value = list(value)
        kwargs[name] = value
    return cls(**kwargs)


def _nested_default(cls: type, name: str) -> Any:
    """The default instance of field ``name`` of ``cls`` if it is a nested config dataclass, else None
    (read from the default factory: the annotations are strings under ``from __future__``)."""
    f = next(x for x in dataclasses.fields(cls) if x.name == name)
    if f.default_factory is not dataclasses.MISSING:
        probe = f.default_factory()
        if dataclasses.is_dataclass(probe) and not isinstance(probe, type):
            return probe
    return None


#: method name -> config dataclass (here, not in ``registry``, so the experiment schema can register
#: them without importing the policies)
POLICY_CONFIGS: dict[str, type] = {
    "two_phase": TwoPhaseConfig,
    "tpgmm_k8": TPGMMK8Config,
    "tpgmm_k13": TPGMMK13Config,
    "tpgmm_bic": TPGMMBICConfig,
}
