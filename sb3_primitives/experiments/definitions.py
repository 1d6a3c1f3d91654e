"""The paper's experiments as data: phases (tasks in order), methods (how a model is built and carried over), protocol.

An :class:`Experiment` is a sequence of :class:`Phase` s. A phase trains on one env id for the run's budget (frames,
``budget_scale`` times the ``--budget``), evaluating every ``eval_freq`` frames; a phase with a threshold and
``stop_at_threshold`` ends as soon as an evaluation reaches it (the Four-rooms continual protocol, paper appendix E).
How a phase's model comes from the previous one is the phase's ``entry``:

- ``"new"``: a fresh model (the first phase; AntMaze's walker),
- ``"continue"``: the same model on the new env (``set_env``: same spaces, optimizer state kept),
- ``"transfer"``: ``transfer_to_env`` (a new model with the same parameters: MiniGrid retrain A -> B),
- ``"copy"``: ``combine(model, model)`` on the new env (K -> 2K, the same distribution and V: copy and combine),
- ``"copies"``: ``transfer_to_env(model, env, primitives=phase.copies)`` (AntMaze: four copies of the walker, the
  observation grows by the goal).

``start`` names the phase whose final model the phase starts from (default the previous one: AntMaze's 3- and
10-goal mazes both start from the walker). A :class:`Method` decides what the entry means for its model: the
primitives (and the learned gate, and the recurrent primitives) follow it; ``flat_transfer`` (the paper's "transfer
A2C": one flat policy fine-tuned from task to task) replaces ``copy`` / ``copies`` by ``transfer``; ``flat`` and
``primitives_scratch`` start every phase afresh (the "from scratch" baselines, ``phase.n_primitives`` primitives).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any

from sb3_primitives.common.checks import OptionError, check_bool, check_choice, check_float, check_int, check_optional
from sb3_primitives.presets import preset
from sb3_primitives.tools.continual import FOUR_ROOMS_THRESHOLDS

ENTRIES = ("new", "continue", "transfer", "copy", "copies")

#: Appendix C (MiniGrid, also Four-rooms): A2C, RMSprop, lr 7e-4, gamma 0.99, GAE 0.95, entropy 0.01, vf 0.5, clip 0.5.
#: The batch of 64 frames = ``n_envs * n_steps`` = 8 x 8.
A2C_PAPER: dict[str, Any] = dict(
    learning_rate=7e-4, n_steps=8, gamma=0.99, gae_lambda=0.95, ent_coef=0.01, vf_coef=0.5, max_grad_norm=0.5
)

#: Appendix D (bandits): PPO, 10 epochs, Adam, batch 64, gamma 0.99, entropy 0, value coefficient 1, gradient clip
#: 0.5; learning rate 3e-4 instead of the paper's 3e-5 (a 10M-frame setting) at small budgets.
PPO_BANDITS: dict[str, Any] = dict(
    learning_rate=3e-4, n_steps=256, batch_size=64, n_epochs=10, gamma=0.99, ent_coef=0.0, vf_coef=1.0, max_grad_norm=0.5
)

#: AntMaze (appendix F is silent on PPO's settings): 2048 frames per rollout over 8 envs, SB3's other defaults.
PPO_ANTMAZE: dict[str, Any] = dict(n_steps=256, batch_size=256, n_epochs=5, learning_rate=3e-4)

#: Option-Critic (PPOC) on the A2C experiments, which give no PPO settings: the A2C values where they apply.
PPO_OPTION_CRITIC: dict[str, Any] = dict(
    learning_rate=7e-4, n_steps=128, batch_size=64, n_epochs=4, gamma=0.99, gae_lambda=0.95, ent_coef=0.01, max_grad_norm=0.5
)


def minigrid_policy_kwargs(n_primitives: int | None, size: int = 64) -> dict[str, Any]:
    """
    The MiniGrid model (appendix C): the shared-vocabulary mission GRU + CNN extractor, one per primitive.

    :param n_primitives: K (None: a flat policy's kwargs)
    :param size: Embedding and GRU width (paper: 128; 64 for CPU budgets)
    :return: ``policy_kwargs``
    """
    from sb3_primitives.envs import MiniGridFeaturesExtractor

    kwargs: dict[str, Any] = dict(
        features_extractor_class=MiniGridFeaturesExtractor,
        features_extractor_kwargs=dict(embedding_dim=size, gru_hidden=size),
        net_arch=[64],
    )
    if n_primitives is not None:
        kwargs.update(n_primitives=n_primitives, latent_dim=16)
    return kwargs


@dataclass(frozen=True)
class Phase:
    """
    One task of an experiment.

    :param name: Short name (unique in the experiment), used in result keys: ``"A"``, ``"2goals"``
    :param env_id: Gymnasium id
    :param entry: How the phase's model comes from ``start``'s final model (module docstring)
    :param start: Name of the phase whose final model is the start (None: the previous phase)
    :param threshold: Success threshold: frames-to-threshold is reported (None: not reported)
    :param stop_at_threshold: End the phase at the first evaluation that reaches ``threshold``
    :param budget_scale: The phase's budget is ``budget_scale * budget`` frames
    :param n_primitives: K of a fresh model in this phase (None: the experiment's)
    :param copies: The primitives copied by ``entry="copies"``
    :param evaluate_on: Env ids evaluated at the phase's end without training (zero-shot)
    """

    name: str
    env_id: str
    entry: str = "continue"
    start: str | None = None
    threshold: float | None = None
    stop_at_threshold: bool = False
    budget_scale: float = 1.0
    n_primitives: int | None = None
    copies: tuple[int, ...] | None = None
    evaluate_on: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        check_choice("entry", self.entry, ENTRIES)
        check_optional(check_float, "threshold", self.threshold, minimum=0.0, maximum=1.0)
        check_bool("stop_at_threshold", self.stop_at_threshold)
        if self.stop_at_threshold and self.threshold is None:
            raise OptionError(f"phase {self.name}: stop_at_threshold needs a threshold")
        check_float("budget_scale", self.budget_scale, minimum=0.0, min_inclusive=False)
        check_optional(check_int, "n_primitives", self.n_primitives, minimum=1)
        if (self.entry == "copies") != (self.copies is not None):
            raise OptionError(f"phase {self.name}: copies must be given exactly when entry='copies'")


@dataclass(frozen=True)
class Experiment:
    """
    One experiment of the paper.

    :param name: Its name on the command line
    :param title: One line
    :param paper: Where in the paper, and its claim with its numbers
    :param phases: The tasks, in order
    :param algo: ``"a2c"`` or ``"ppo"``: the algorithm family of every method but Option-Critic (PPO)
    :param hyperparams: Keyword arguments of the algorithm
    :param n_envs: Training envs
    :param n_primitives: K of the first phase's model
    :param policy_kwargs: The primitives' ``policy_kwargs`` (without ``n_primitives``)
    :param flat_policy_kwargs: The flat baselines' ``policy_kwargs``
    :param score_keys: The result keys aggregated as the experiment's tasks (``"<phase>"``: success at the phase's
        end; ``"<phase>-><env id>"``: a zero-shot evaluation)
    :param claim_metric: ``"success"`` (the score keys, higher is better) or ``"frames"`` (frames per phase to its
        threshold, the whole phase budget when not reached; lower is better)
    :param paper_budget: Frames per phase in the paper (verdicts below it read "not yet run at the paper's budget")
    :param default_budget: Frames per phase when ``--budget`` is not given
    :param default_methods: Methods when ``--methods`` is not given
    :param paper_numbers: The paper's numbers, per method and score key, where it reports them
    :param unsupported: Method name -> why it does not apply
    """

    name: str
    title: str
    paper: str
    phases: tuple[Phase, ...]
    algo: str
    hyperparams: dict[str, Any]
    n_envs: int
    n_primitives: int
    policy_kwargs: dict[str, Any]
    flat_policy_kwargs: dict[str, Any]
    score_keys: tuple[str, ...]
    claim_metric: str = "success"
    paper_budget: int = 10_000_000
    default_budget: int = 20_000
    default_methods: tuple[str, ...] = ("primitives", "flat_transfer")
    paper_numbers: dict[str, dict[str, float]] = field(default_factory=dict)
    unsupported: dict[str, str] = field(default_factory=dict)
    minigrid: bool = False

    def __post_init__(self) -> None:
        check_choice("algo", self.algo, ("a2c", "ppo"))
        check_choice("claim_metric", self.claim_metric, ("success", "frames"))
        names = [phase.name for phase in self.phases]
        if len(set(names)) != len(names):
            raise OptionError(f"experiment {self.name}: phase names must be unique, got {names}")
        if self.phases[0].entry != "new":
            raise OptionError(f"experiment {self.name}: the first phase must have entry='new'")
        for i, phase in enumerate(self.phases):
            if phase.start is not None and phase.start not in names[:i]:
                raise OptionError(f"experiment {self.name}: phase {phase.name} starts from unknown phase {phase.start}")

    def phase(self, name: str) -> Phase:
        return next(phase for phase in self.phases if phase.name == name)

    def start_of(self, index: int) -> int | None:
        """:return: index of the phase whose final model phase ``index`` starts from (None for a new model)"""
        phase = self.phases[index]
        if phase.entry == "new":
            return None
        if phase.start is None:
            return index - 1
        return [p.name for p in self.phases].index(phase.start)

    def to_dict(self) -> dict[str, Any]:
        """:return: JSON-serialisable (classes by their qualified name)"""
        return _jsonable(asdict(self))


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, type):
        return f"{value.__module__}.{value.__qualname__}"
    return value


@dataclass(frozen=True)
class Method:
    """
    How a method builds its model and carries it over the phases.

    :param name: Its name on the command line
    :param family: ``"primitives"``, ``"flat"``, ``"option_critic"``, ``"recurrent"`` or ``"mlsh"``
    :param carry: Whether the model moves from phase to phase (False: every phase starts afresh)
    :param policy_kwargs: Added to the experiment's primitives ``policy_kwargs``
    :param description: One line
    :param hyperparams: Added to the experiment's algorithm keywords (before ``--hyperparams``)
    """

    name: str
    family: str
    carry: bool
    description: str
    policy_kwargs: dict[str, Any] = field(default_factory=dict)
    hyperparams: dict[str, Any] = field(default_factory=dict)

    def entry(self, phase: Phase) -> str:
        """:return: The phase's entry for this method"""
        if phase.entry == "new" or not self.carry:
            return "new"
        if self.family in ("flat", "option_critic") and phase.entry in ("copy", "copies"):
            return "transfer"
        if self.family == "option_critic" and phase.entry == "transfer":
            return "continue"  # transfer_to_env takes ActorCriticPolicy models; same spaces: the same model
        return phase.entry


_COMPETITION = preset("competition")  # the reproduce method of that name

#: every method an experiment can run, by its name on the command line (``--methods``)
METHODS: dict[str, Method] = {
    m.name: m
    for m in (
        Method("primitives", "primitives", True, "the paper's method: information-gated primitives, carried over"),
        Method("primitives_scratch", "primitives", False, "primitives trained afresh on every phase"),
        Method(
            "learned_gate",
            "primitives",
            True,
            "primitives with a learned gate (the paper's explicit high-level policy)",
            dict(gating="learned"),
        ),
        Method(
            "competition",
            "primitives",
            True,
            "the paper's method with preset('competition'): a sharp, balanced, persistent selection (docs/DESIGN.md §1)",
            _COMPETITION["policy_kwargs"],
            {k: v for k, v in _COMPETITION.items() if k != "policy_kwargs"},
        ),
        Method("recurrent", "recurrent", True, "recurrent primitives (a GRU per primitive, appendix observation-rnn)"),
        Method("flat", "flat", False, "stock SB3 A2C / PPO trained afresh on every phase"),
        Method("flat_transfer", "flat", True, "stock SB3 A2C / PPO fine-tuned from phase to phase (transfer A2C)"),
        Method("option_critic", "option_critic", True, "Option-Critic (PPOC), carried over where the spaces match"),
        Method(
            "mlsh",
            "mlsh",
            False,
            "MLSH (Frans et al. 2018): sub-policies meta-trained over the env's tasks (a fresh master per task), "
            "evaluated as it stands at the end (its master adapted to the last task drawn) on the env's own tasks",
        ),
    )
}

#: MLSH (Frans et al. 2018) on the bandits, values of benchmarks/mlsh_bandits.py: 50-step rollouts (one episode per
#: env), sub-policy lr 1e-3, master lr 1e-2 (MLSH's), a choice every 10 steps, 3 warm-up + 3 joint rollouts per task.
PPO_MLSH: dict[str, Any] = dict(
    learning_rate=1e-3,
    master_learning_rate=1e-2,
    n_steps=50,
    batch_size=64,
    master_batch_size=64,
    n_epochs=10,
    gamma=0.99,
    gae_lambda=0.98,
    macro_duration=10,
    warmup_time=3,
    train_time=3,
)


def _four_rooms() -> Experiment:
    names = ("2goals", "4goals", "8goals")
    phases = tuple(
        Phase(name, env_id, entry="new" if i == 0 else "continue", threshold=threshold, stop_at_threshold=True)
        for i, (name, (env_id, threshold)) in enumerate(zip(names, FOUR_ROOMS_THRESHOLDS))
    )
    return Experiment(
        name="fourrooms_continual",
        title="Four-rooms continual learning, 2 -> 4 -> 8 goals, thresholds 100 / 100 / 60 %",
        paper="§4.2 Fig. continual learning, appendix E: the primitives need fewer frames per stage than a flat A2C "
        "transferred from stage to stage; the flat policy does not reach 100 % on 8 goals after 10M frames",
        phases=phases,
        algo="a2c",
        hyperparams=A2C_PAPER,
        n_envs=8,
        n_primitives=2,
        policy_kwargs=dict(net_arch=[64], latent_dim=16),
        flat_policy_kwargs=dict(net_arch=[64]),
        score_keys=names,
        claim_metric="frames",
        paper_budget=10_000_000,
        default_budget=20_000,
    )


def _bandits() -> Experiment:
    return Experiment(
        name="bandits",
        title="2D moving bandits: success rate, both primitives active",
        paper="appendix D Fig. 2D bandits: the two primitives reach a higher success rate than a flat policy and both "
        "stay active",
        phases=(Phase("bandits", "Primitives-MovingBandits-v0", entry="new"),),
        algo="ppo",
        hyperparams=PPO_BANDITS,
        n_envs=8,
        n_primitives=2,
        policy_kwargs=dict(net_arch=[64, 64], latent_dim=16),
        flat_policy_kwargs=dict(net_arch=[64, 64]),
        score_keys=("bandits",),
        paper_budget=10_000_000,
        default_budget=50_000,
    )


TASK_A, TASK_B, TASK_C = "Primitives-Pickup-v0", "Primitives-Unlock-v0", "Primitives-UnlockPickup-v0"
#: "More sample efficient on B" (the paper's curves) as frames to this success on B (the paper gives no number); B ends
#: there, as Four-rooms' stages do: at 1M frames a flat transfer saturates B (1.0 by 200k), so final success cannot rank
B_THRESHOLD = 0.9
_MINIGRID = dict(
    algo="a2c",
    hyperparams=A2C_PAPER,
    n_envs=8,
    n_primitives=2,
    paper_budget=10_000_000,  # rl-starter-files' default frames, whose settings the paper's match
    default_budget=10_000,
    minigrid=True,
)
_NO_OC_COPY = {"option_critic": "copy and combine copies primitives; Option-Critic has no such operation"}


def _retrain() -> Experiment:
    return Experiment(
        name="minigrid_retrain",
        title="MiniGrid retrain: 2 primitives on A (Pickup), transferred to B (Unlock)",
        paper="§4.2 Fig. multitask training (bottom left): the primitives are more sample efficient on B than transfer A2C",
        phases=(
            Phase("A", TASK_A, entry="new"),
            Phase("B", TASK_B, entry="transfer", threshold=B_THRESHOLD, stop_at_threshold=True),
        ),
        policy_kwargs=dict(),
        flat_policy_kwargs=dict(),
        score_keys=("B",),
        claim_metric="frames",
        **_MINIGRID,  # type: ignore[arg-type]
    )


def _copy_combine() -> Experiment:
    return Experiment(
        name="minigrid_copy_combine",
        title="MiniGrid copy and combine: 2 primitives on A, copied to 4, trained on B",
        paper="§4.2 Fig. multitask training (bottom middle): the copied four-primitive model is more sample efficient on "
        "B than the baselines",
        phases=(
            Phase("A", TASK_A, entry="new"),
            Phase("B", TASK_B, entry="copy", n_primitives=4, threshold=B_THRESHOLD, stop_at_threshold=True),
        ),
        policy_kwargs=dict(),
        flat_policy_kwargs=dict(),
        score_keys=("B",),
        claim_metric="frames",
        default_methods=("primitives", "primitives_scratch", "flat_transfer"),
        unsupported=_NO_OC_COPY,
        **_MINIGRID,  # type: ignore[arg-type]
    )


def _zero_shot() -> Experiment:
    return Experiment(
        name="minigrid_zero_shot",
        title="MiniGrid zero-shot: primitives trained on C (UnlockPickup), evaluated on A and B",
        paper="§4.2 Fig. multitask training (bottom right): primitives trained on C generalise zero-shot to A and B",
        phases=(Phase("C", TASK_C, entry="new", budget_scale=2.0, evaluate_on=(TASK_A, TASK_B)),),
        policy_kwargs=dict(),
        flat_policy_kwargs=dict(),
        score_keys=(f"C->{TASK_A}", f"C->{TASK_B}"),
        default_methods=("primitives", "flat"),
        **dict(_MINIGRID, n_primitives=4),  # type: ignore[arg-type]
    )


def _antmaze() -> Experiment:
    return Experiment(
        name="antmaze",
        title="AntMaze: 1 walking primitive, copied 4 times, cross maze with 3 / 10 goals",
        paper="§4.2 Table (500 trajectories): success 68 ± 3 % (3 goals) / 40 ± 3 % (10 goals) for the primitives; flat "
        "PPO 11 / 4 %, option-critic 18 / 7 %, explicit high-level policy 21 / 11 %",
        phases=(
            Phase("walk", "Primitives-AntArena-v0", entry="new", n_primitives=1),
            Phase("cross3", "Primitives-AntCross3-v0", entry="copies", start="walk", copies=(0, 0, 0, 0), n_primitives=4),
            Phase("cross10", "Primitives-AntCross10-v0", entry="copies", start="walk", copies=(0, 0, 0, 0), n_primitives=4),
        ),
        algo="ppo",
        hyperparams=PPO_ANTMAZE,
        n_envs=8,
        n_primitives=1,
        policy_kwargs=dict(net_arch=[64, 64], latent_dim=16),
        flat_policy_kwargs=dict(net_arch=[64, 64]),
        score_keys=("cross3", "cross10"),
        paper_budget=5_000_000,
        default_budget=15_000,
        paper_numbers={
            "primitives": {"cross3": 0.68, "cross10": 0.40},
            "flat_transfer": {"cross3": 0.11, "cross10": 0.04},
            "option_critic": {"cross3": 0.18, "cross10": 0.07},
            "learned_gate": {"cross3": 0.21, "cross10": 0.11},
        },
        unsupported={"option_critic": "the maze's observation grows by the goal; Option-Critic models cannot be grown"},
    )


#: every experiment of the paper, by its name on the command line (``sb3-primitives reproduce NAME``)
EXPERIMENTS: dict[str, Experiment] = {
    e.name: e for e in (_four_rooms(), _bandits(), _retrain(), _copy_combine(), _zero_shot(), _antmaze())
}


@dataclass(frozen=True)
class Protocol:
    """
    Budget and evaluation protocol of a run.

    :param budget: Frames per phase (times the phase's ``budget_scale``)
    :param eval_freq: Frames between evaluations (also the checkpoint interval)
    :param n_eval_episodes: Episodes per evaluation (paper: 500)
    :param n_eval_envs: Parallel evaluation envs (the episodes are split over them; paper: 10)
    :param deterministic: Evaluate deterministically (default False: the policy acting as in training, the paper's metric)
    :param env_kwargs: Keyword arguments of every env (``max_steps=20``: short episodes for checks)
    :param hyperparams: Overrides of the experiment's algorithm hyperparameters
    """

    budget: int
    eval_freq: int
    n_eval_episodes: int = 500
    n_eval_envs: int = 10
    deterministic: bool = False
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    hyperparams: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        check_int("budget", self.budget, minimum=1)
        check_int("eval_freq", self.eval_freq, minimum=1)
        check_int("n_eval_episodes", self.n_eval_episodes, minimum=1)
        check_int("n_eval_envs", self.n_eval_envs, minimum=1)
        check_bool("deterministic", self.deterministic)
        for name in ("env_kwargs", "hyperparams"):
            if not isinstance(getattr(self, name), dict):
                raise OptionError(f"{name} must be a dict, got {getattr(self, name)!r}")

    @classmethod
    def default(cls, experiment: Experiment, budget: int | None = None, **kwargs: Any) -> Protocol:
        """The experiment's default budget, and one evaluation per fifth of it unless ``eval_freq`` is given."""
        budget = experiment.default_budget if budget is None else check_int("budget", budget, minimum=1)
        kwargs.setdefault("eval_freq", max(budget // 5, 1))
        return cls(budget=budget, **kwargs)


def get_experiment(name: str) -> Experiment:
    """:return: The experiment called ``name`` (an :class:`OptionError` naming the known ones otherwise)"""
    return EXPERIMENTS[check_choice("experiment", name, sorted(EXPERIMENTS))]


def check_methods(experiment: Experiment, methods: Sequence[str]) -> list[str]:
    """:return: The methods, checked against :data:`METHODS` and the experiment's unsupported ones"""
    if isinstance(methods, str) or not methods:
        raise OptionError(f"methods must be a non-empty list of {sorted(METHODS)}, got {methods!r}")
    checked = [check_choice("methods", m, sorted(METHODS)) for m in methods]
    if len(set(checked)) != len(checked):
        raise OptionError(f"methods must not repeat, got {list(methods)}")
    for method in checked:
        if METHODS[method].family == "mlsh" and experiment.name != "bandits":
            raise OptionError(
                f"method {method} does not apply to {experiment.name}: MLSH meta-trains over a distribution of tasks, "
                "which only the moving bandits define here (set_task)"
            )
        if method in experiment.unsupported:
            raise OptionError(f"method {method} does not apply to {experiment.name}: {experiment.unsupported[method]}")
    return checked


def with_phases(experiment: Experiment, **changes: Any) -> Experiment:
    """A copy of ``experiment`` with fields changed (tests: tiny variants)."""
    return replace(experiment, **changes)
