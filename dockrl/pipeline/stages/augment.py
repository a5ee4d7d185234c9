"""The ``augment`` stage: mirrored and perception-noise copies of episodes, with provenance.

Configured by the spec's ``[augment]`` table (``dock-forward`` carries a mirror; backward
docking has none -- the panel is on the robot's left -- only noise)::

    [augment.mirror]                  # the left-right symmetry of docking
    negate = ["phi", "alpha"]         # variables whose sign flips
    reflect = { head_pan = 1.658 }    # x -> 2 c - x about a centre c
    swap_components = [["size_left", "size_right"]]   # variables that exchange
    swap = [["L", "R"], ["TL", "TR"]] # action pairs that exchange
    images = true                     # flip camera images horizontally (default)

    [augment.noise]
    sigma = { d = 0.5, phi = 0.3, alpha = 0.01 }   # per variable, its units

Variable names refer to the spec's variables; the transforms act on the
source's continuous feature components, and every episode is re-discretized
afterwards (so the output always has the discrete columns, and the drop
rule of :mod:`dockrl.pipeline.stages.discretize` applies to noisy states).
A mirrored label's ``action`` vector is that label's command (the sidecar's
``action_commands``, layout 3); noise leaves a value marked absent at its fill.

Output episodes, per source episode *e* in order: the original (``augmented
false``), its mirror (``--mirror``), ``K`` noisy copies of the original and,
with ``--mirror``, ``K`` of the mirror (``--noise``, ``--copies K``). Each
records ``source_episode``, ``transform`` (``identity`` | ``mirror`` |
``noise`` | ``mirror+noise``), ``params`` (sigma, seed, copy) and
``augmented`` in its provenance record (:class:`~dockrl.datasets.lerobot.sidecar.EpisodeProvenance`;
the recording it came from, ``source_file`` / ``file_episode``, is kept). Noise of copy *k* of
episode *e* is drawn from ``default_rng([seed, e, k, mirrored])``, so results
do not depend on order or workers. The source dataset is only read.

Pixels: an output episode whose pixels equal the source's (the original,
noise copies, a mirror with ``images = false``) reuses the source's
encoded video segment and pixel histogram (no decode, no re-encode; see
:mod:`dockrl.datasets.lerobot.reuse`); a mirrored episode (or one that lost frames
to the drop rule) decodes, flips and re-encodes its frames streaming, a
few frames in memory.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dockrl.datasets.lerobot.layout import ACTION, ACTION_INDEX, commands_of
from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.datasets.lerobot.reuse import Pixels, PixelSource
from dockrl.datasets.lerobot.sidecar import EpisodeProvenance
from dockrl.datasets.lerobot.stats import Stats
from dockrl.datasets.lerobot.values import EpisodeTasks
from dockrl.datasets.spec.discretizer import Discretizer, SpecBundle, load_spec
from dockrl.errors import SpecError
from dockrl.io.table import check_keys
from dockrl.pipeline.stages.binding import Binding, bind_spec, require_discretized
from dockrl.pipeline.stages.discretize import (
    Frames,
    check_output,
    discrete_features,
    discretize_frames,
    frame_tasks,
    kept_tasks,
    output_metadata,
    unchanged_stats,
    write_frames_dataset,
)
from dockrl.progress import Progress, emit

_MIRROR_KEYS = {"negate", "reflect", "swap_components", "swap", "images"}


@dataclass(frozen=True)
class MirrorSpec:
    """The left-right mirror: variables negated / reflected / exchanged, actions swapped."""

    negate: tuple[str, ...] = ()
    reflect: Mapping[str, float] = field(default_factory=dict)
    swap_components: tuple[tuple[str, str], ...] = ()
    swap: tuple[tuple[str, str], ...] = ()
    images: bool = True

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready parameters (recorded in the provenance)."""
        return {
            "negate": list(self.negate),
            "reflect": dict(self.reflect),
            "swap_components": [list(p) for p in self.swap_components],
            "swap": [list(p) for p in self.swap],
            "images": self.images,
        }


def _names(value: Any, where: str) -> tuple[str, ...]:
    if not isinstance(value, Sequence) or isinstance(value, str):
        msg = f"{where}: must be a list of names"
        raise SpecError(msg)
    if not all(isinstance(v, str) for v in value):
        msg = f"{where}: must be a list of names"
        raise SpecError(msg)
    return tuple(value)


def _pairs(value: Any, where: str) -> tuple[tuple[str, str], ...]:
    if not isinstance(value, Sequence) or isinstance(value, str):
        msg = f"{where}: must be a list of [a, b] pairs"
        raise SpecError(msg)
    out = []
    for pair in value:
        names = _names(pair, where)
        if len(names) != 2:
            msg = f"{where}: {list(names)}: needs exactly two names"
            raise SpecError(msg)
        out.append((names[0], names[1]))
    return tuple(out)


def _variable(disc: Discretizer, name: str, where: str) -> int:
    if name not in disc.names:
        msg = f"{where}: {name!r}: not a variable of the spec ({list(disc.names)})"
        raise SpecError(msg)
    return disc.names.index(name)


def parse_mirror(bundle: SpecBundle) -> MirrorSpec:
    """Validate ``[augment.mirror]`` of ``bundle``; SpecError names the field."""
    where = f"{bundle.source}: augment.mirror"
    raw = bundle.augment.get("mirror")
    if not isinstance(raw, Mapping):
        msg = f"{where}: missing (a [augment.mirror] table is needed for mirror=True)"
        raise SpecError(msg)
    check_keys(raw, _MIRROR_KEYS, bundle.source, "augment.mirror", SpecError)
    disc = bundle.discretizer
    negate = _names(raw.get("negate", []), f"{where}.negate")
    for name in negate:
        _variable(disc, name, f"{where}.negate")
    reflect_raw = raw.get("reflect", {})
    if not isinstance(reflect_raw, Mapping):
        msg = f"{where}.reflect: must map variable names to centres"
        raise SpecError(msg)
    reflect: dict[str, float] = {}
    for name, centre in reflect_raw.items():
        _variable(disc, str(name), f"{where}.reflect")
        if isinstance(centre, bool) or not isinstance(centre, int | float):
            msg = f"{where}.reflect.{name}: must be a number"
            raise SpecError(msg)
        reflect[str(name)] = float(centre)
    comps = _pairs(raw.get("swap_components", []), f"{where}.swap_components")
    for a, b in comps:
        _variable(disc, a, f"{where}.swap_components")
        _variable(disc, b, f"{where}.swap_components")
    swap = _pairs(raw.get("swap", []), f"{where}.swap")
    bundle.actions.swap_table(swap, f"{where}.swap")
    images = raw.get("images", True)
    if not isinstance(images, bool):
        msg = f"{where}.images: must be true or false"
        raise SpecError(msg)
    return MirrorSpec(negate, reflect, comps, swap, images)


#: ``noise``: a number scaling ``[augment.noise].sigma``, or sigma per variable name
Noise = float | Mapping[str, float]


def resolve_noise(bundle: SpecBundle, noise: Noise | None) -> dict[str, float]:
    """Per-variable sigma: ``{"d": 0.5, "alpha": 0.02}`` explicitly, or a number
    scaling ``[augment.noise].sigma``.

    >>> from dockrl.datasets.spec.discretizer import load_preset
    >>> resolve_noise(load_preset("dock-forward"), 2.0)
    {'d': 1.0, 'phi': 0.6, 'alpha': 0.02}
    >>> resolve_noise(load_preset("dock-forward"), {"alpha": 0.05})
    {'alpha': 0.05}
    """
    if noise is None:
        return {}
    if isinstance(noise, Mapping):
        sigma = _explicit_sigma(noise)
        where = "noise"
    elif isinstance(noise, int | float) and not isinstance(noise, bool):
        sigma = _configured_sigma(bundle, float(noise))
        where = f"{bundle.source}: augment.noise"
    else:
        msg = f"noise: expected a number or a mapping NAME -> sigma, got {noise!r}"
        raise SpecError(msg)
    for name, value in sigma.items():
        _variable(bundle.discretizer, name, f"{where}.sigma")
        if not np.isfinite(value) or value < 0:
            msg = f"{where}.sigma.{name}: must be a finite number >= 0, got {value}"
            raise SpecError(msg)
    return sigma


def _explicit_sigma(noise: Mapping[str, float]) -> dict[str, float]:
    sigma: dict[str, float] = {}
    for name, value in noise.items():
        if isinstance(value, bool) or not isinstance(value, int | float):
            msg = f"noise.{name}: expected a number, got {value!r}"
            raise SpecError(msg)
        sigma[str(name)] = float(value)
    return sigma


def _configured_sigma(bundle: SpecBundle, scale: float) -> dict[str, float]:
    where = f"{bundle.source}: augment.noise"
    raw = bundle.augment.get("noise", {})
    table = raw.get("sigma") if isinstance(raw, Mapping) else None
    if not isinstance(table, Mapping) or not table:
        msg = f"{where}.sigma: missing; give noise per variable or configure it"
        raise SpecError(msg)
    sigma: dict[str, float] = {}
    for name, value in table.items():
        if isinstance(value, bool) or not isinstance(value, int | float):
            msg = f"{where}.sigma.{name}: must be a number"
            raise SpecError(msg)
        sigma[str(name)] = round(float(value) * scale, 12)
    return sigma


def _column(binding: Binding, disc: Discretizer, name: str) -> tuple[str, int]:
    return binding.columns[disc.names.index(name)]


def _action_permutation(binding: Binding, mirror: MirrorSpec) -> NDArray[np.int64]:
    """Permutation of the dataset's own action values that swaps the mirror's pairs."""
    if binding.action_mode != "index":
        msg = (
            f"{binding.bundle.source}: augment.mirror: mirroring continuous action commands"
            " is not supported (map them to discrete actions first)"
        )
        raise SpecError(msg)
    actions = binding.bundle.actions
    swap = actions.swap_table(mirror.swap)
    names = binding.dataset_action_names
    if names is None or len(names) <= 1:
        return swap
    ours = actions.indices(list(names))  # dataset index -> our index
    back = {int(a): i for i, a in enumerate(ours)}
    perm = []
    for i, a in enumerate(ours):
        target = int(swap[a])
        if target not in back:
            msg = (
                f"{binding.bundle.source}: augment.mirror.swap: {actions.names[target]!r}"
                f" (mirror of dataset action {names[i]!r}) is not an action of the dataset"
            )
            raise SpecError(msg)
        perm.append(back[target])
    return np.asarray(perm, dtype=np.int64)


def _mirrored_commands(
    index: NDArray[Any], commands: NDArray[Any], binding: Binding
) -> NDArray[Any]:
    """The ``action`` vectors of the mirrored labels (layout 3: the command of each label)."""
    if np.dtype(commands.dtype).kind in "iu":  # an index column of its own: already swapped
        return commands
    table = binding.action_commands
    if table is None:
        msg = (
            f"{binding.bundle.source}: augment.mirror: action: the dataset's meta/dockrl.json"
            " has no action_commands to write the mirrored labels' command vectors"
        )
        raise SpecError(msg)
    return commands_of(index, table).astype(commands.dtype)


def mirror_frames(frames: Frames, binding: Binding, mirror: MirrorSpec) -> Frames:
    """The mirrored episode (continuous columns, actions, images); an involution."""
    disc = binding.discretizer
    out = dict(frames)
    touched: dict[str, NDArray[Any]] = {}

    def col(feature: str) -> NDArray[Any]:
        if feature not in touched:
            touched[feature] = np.array(frames[feature], copy=True)
        return touched[feature]

    for name in mirror.negate:
        feature, pos = _column(binding, disc, name)
        col(feature)[:, pos] = -np.asarray(frames[feature])[:, pos]
    for name, centre in mirror.reflect.items():
        feature, pos = _column(binding, disc, name)
        col(feature)[:, pos] = 2.0 * centre - np.asarray(frames[feature])[:, pos]
    flags = {j: (f, p) for j, f, p, _ in binding.flags}
    for a, b in mirror.swap_components:
        ja, jb = disc.names.index(a), disc.names.index(b)
        pairs = [(binding.columns[ja], binding.columns[jb])]
        if ja in flags and jb in flags:
            pairs.append((flags[ja], flags[jb]))
        for (fa, pa), (fb, pb) in pairs:
            va, vb = np.asarray(frames[fa])[:, pa].copy(), np.asarray(frames[fb])[:, pb].copy()
            col(fa)[:, pa] = vb
            col(fb)[:, pb] = va
    out.update(touched)
    perm = _action_permutation(binding, mirror)
    action = np.asarray(frames[binding.action_feature])
    out[binding.action_feature] = perm[action.astype(np.int64)].astype(action.dtype)
    if binding.action_feature == ACTION_INDEX and ACTION in frames:
        out[ACTION] = _mirrored_commands(out[ACTION_INDEX], frames[ACTION], binding)
    if mirror.images:  # decoded images in ``frames`` (the stage itself flips a pixel stream)
        for key, value in frames.items():
            arr = np.asarray(value)
            if arr.ndim == 4 and arr.shape[-1] == 3 and arr.dtype == np.uint8:
                out[key] = np.ascontiguousarray(arr[:, :, ::-1, :])
    return out


def noise_frames(
    frames: Frames, binding: Binding, sigma: Mapping[str, float], rng: np.random.Generator
) -> Frames:
    """Gaussian perception noise on the configured variables (NaN stays NaN, a value an
    absent flag marks absent keeps its fill)."""
    disc = binding.discretizer
    out = dict(frames)
    touched: dict[str, NDArray[Any]] = {}
    for name in disc.names:  # fixed order: draws do not depend on the dict order
        if name not in sigma:
            continue
        feature, pos = _column(binding, disc, name)
        arr = touched.setdefault(feature, np.array(frames[feature], copy=True))
        jitter = rng.normal(0.0, sigma[name], size=len(arr))
        arr[:, pos] = (arr[:, pos].astype(np.float64) + jitter).astype(arr.dtype)
    for j, feature, pos, when in binding.flags:  # an absent value keeps its fill
        vf, vp = binding.columns[j]
        if vf in touched:
            absent = np.asarray(frames[feature])[:, pos] == when
            touched[vf][absent, vp] = np.asarray(frames[vf])[absent, vp]
    out.update(touched)
    return out


@dataclass
class AugmentResult:
    """What :func:`augment_dataset` wrote."""

    output: Path
    n_episodes: int = 0
    n_augmented: int = 0
    n_frames: int = 0
    dropped_frames: int = 0
    transforms: dict[str, int] = field(default_factory=dict)

    @property
    def summary(self) -> dict[str, Any]:
        """Counts (:class:`~dockrl.pipeline.stages.result.StageResult`)."""
        return {
            "episodes": self.n_episodes,
            "augmented": self.n_augmented,
            "frames": self.n_frames,
            "dropped_frames": self.dropped_frames,
            "transforms": dict(self.transforms),
        }


def _bundle_of(reader: DatasetReader, spec: str | Path | SpecBundle | None) -> SpecBundle:
    if isinstance(spec, SpecBundle):
        return spec
    if spec is not None:
        return load_spec(spec)
    return require_discretized(reader, (), "or pass a spec")


def augment_dataset(
    source: str | Path,
    out: str | Path,
    *,
    spec: str | Path | SpecBundle | None = None,
    mirror: bool = False,
    noise: Noise | None = None,
    copies: int = 1,
    seed: int = 0,
    overwrite: bool = False,
    progress: Progress | None = None,
) -> AugmentResult:
    """The ``dockrl augment`` stage; see the module docstring."""
    src, dst = Path(source), Path(out)
    reader = DatasetReader(src)
    bundle = _bundle_of(reader, spec)
    binding = bind_spec(bundle, reader)
    mirror_spec = parse_mirror(bundle) if mirror else None
    sigma = resolve_noise(bundle, noise)
    if isinstance(copies, bool) or not isinstance(copies, int) or copies < 1:
        msg = f"copies: must be a positive integer, got {copies!r}"
        raise SpecError(msg)
    if mirror_spec is None and not sigma:
        msg = f"{src}: nothing to do: give mirror and/or noise"
        raise SpecError(msg)
    if mirror_spec is not None:
        _action_permutation(binding, mirror_spec)
    check_output(src, dst, overwrite, spec)
    plan = _Augmentation(reader, binding, mirror_spec, sigma, (copies, seed), AugmentResult(dst))
    features = discrete_features(reader.info.features, bundle)
    write_frames_dataset(
        dst, reader, features, plan.produce(progress), lambda: plan.metadata(bundle),
        overwrite=overwrite,
    )  # fmt: skip
    return plan.result


Variant = tuple[Frames, str, dict[str, Any], bool, bool]


class _Augmentation:
    """The source's episodes with their mirrored / noisy copies, one at a time (memory
    flat), counted into ``result`` as the writer pulls them."""

    def __init__(
        self,
        reader: DatasetReader,
        binding: Binding,
        mirror: MirrorSpec | None,
        sigma: dict[str, float],
        copies_seed: tuple[int, int],
        result: AugmentResult,
    ) -> None:
        self.reader = reader
        self.binding = binding
        self.mirror = mirror
        self.sigma = sigma
        self.copies, self.seed = copies_seed
        self.result = result
        self.provenance = reader.sidecar
        self.meta: dict[int, EpisodeProvenance] = {}
        self.pixels = PixelSource(reader)
        self.flip = mirror is not None and mirror.images

    def variants(self, frames: Frames, e: int) -> Iterator[Variant]:
        """(frames, transform, params, augmented, pixels flipped) of source episode ``e``."""
        mirror_spec, sigma, seed = self.mirror, self.sigma, self.seed
        before = self.provenance.provenance(e)
        # the original keeps its own history (an input episode may be augmented already)
        yield frames, before.transform, dict(before.params), before.augmented, False
        sources = [(frames, False)]
        if mirror_spec is not None:
            mirrored = mirror_frames(frames, self.binding, mirror_spec)
            sources.append((mirrored, True))
            yield mirrored, "mirror", mirror_spec.to_dict(), True, self.flip
        for origin, is_mirror in sources if sigma else []:
            for k in range(self.copies):
                rng = np.random.default_rng([seed, e, k, int(is_mirror)])
                params: dict[str, Any] = {"sigma": dict(sigma), "seed": seed, "copy": k}
                if is_mirror and mirror_spec is not None:
                    params["mirror"] = mirror_spec.to_dict()
                name = "mirror+noise" if is_mirror else "noise"
                noisy = noise_frames(origin, self.binding, sigma, rng)
                yield noisy, name, params, True, self.flip and is_mirror

    def produce(
        self, progress: Progress | None
    ) -> Iterator[tuple[Frames, EpisodeTasks, dict[str, Pixels], dict[str, Stats]]]:
        """``write_frames_dataset``'s episodes: every variant's kept frames."""
        reader, result, src = self.reader, self.result, self.reader.root
        for i in range(reader.num_episodes):
            ep = reader.episode(i, decode_video=False, decode_images=False)
            tasks = frame_tasks(ep.frames, reader)
            for frames, transform, params, augmented, flipped in self.variants(ep.frames, ep.index):
                where = f"{src}: episode {ep.index} ({transform})"
                kept, keep = discretize_frames(frames, self.binding, where)
                result.dropped_frames += int(len(keep) - keep.sum())
                if kept is None:
                    continue
                self.meta[result.n_episodes] = self.provenance.provenance(ep.index).derived(
                    ep.index, str(src), transform=transform, params=params, augmented=augmented
                )
                result.n_episodes += 1
                result.n_augmented += int(augmented)
                result.n_frames += int(keep.sum())
                result.transforms[transform] = result.transforms.get(transform, 0) + 1
                copied = unchanged_stats(kept, ep.frames, reader, i)
                px = self.pixels.episode(i, ep.frames, keep, flip=flipped)
                yield kept, kept_tasks(tasks, keep), px, copied
            emit(progress, "augment", unit="episodes", done=ep.index + 1, total=reader.num_episodes)

    def metadata(self, bundle: SpecBundle) -> dict[str, Any]:
        """The output's sidecar, once every episode is written."""
        result, sigma, src = self.result, self.sigma, self.reader.root
        summary = {
            "source": str(src),
            "mirror": self.mirror.to_dict() if self.mirror else None,
            "noise": {"sigma": sigma, "copies": self.copies, "seed": self.seed} if sigma else None,
            "dropped_frames": result.dropped_frames,
            "transforms": result.transforms,
        }
        run = ("augment", summary)
        return output_metadata(self.reader, bundle, src, result.n_episodes, run, self.meta)
