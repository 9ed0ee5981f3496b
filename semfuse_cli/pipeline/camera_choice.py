"""The cameras of each kind a run uses: named, or every image with a calibration
(see :mod:`.cameras` for the grouping rules)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

from semfuse_cli.logs.roles import Role
from semfuse_cli.pipeline.cameras import CameraTopics, camera_root, group_by_info, pair_depths
from semfuse_cli.pipeline.errors import TopicSelectionError
from semfuse_cli.pipeline.ranking import (
    CAMERAS,
    NONE,
    OFF_FLAGS,
    TYPE_NAMES,
    camera_info,
    off_reason,
    pick,
    rank,
)

if TYPE_CHECKING:
    from semfuse_cli.pipeline.topics import TopicConfig


@dataclass(slots=True)
class Pool:
    """What the choice of a log's topics works from and writes to: the topics by role,
    the CameraInfo topics, the topics taken by a role already, the lines saying what is
    not used, and the reason of each choice."""

    by_role: Mapping[Role, list[str]]
    infos: Sequence[str]
    taken: set[str] = field(default_factory=set)
    skipped: list[str] = field(default_factory=list)
    choices: list[tuple[str, str | None, str]] = field(default_factory=list)

    def free(self, role: Role) -> list[str]:
        """The topics of ``role`` no other role took."""
        return [t for t in self.by_role.get(role, []) if t not in self.taken]


def choose_cameras(
    config: TopicConfig, kind: str, pool: Pool, ambiguous: set[str] | None = None
) -> list[CameraTopics]:
    """The cameras of one kind: those named, else every image with a CameraInfo beside
    it (one per CameraInfo; besides the first RGB camera only colour images, not the
    ``ambiguous`` mono ones). The best-known name comes first."""
    info_key = CAMERAS[kind]
    role = Role.RGB if kind == "rgb" else Role.THERMAL
    candidates = pool.free(role)
    skipped, choices, infos = pool.skipped, pool.choices, pool.infos
    named_images, named_infos = config.named(kind), config.named(info_key)
    if config.is_off(kind):
        skipped.append(f"{kind}: turned off")
        choices.append((kind, None, off_reason(kind)))
        choices.append((info_key, None, f"no {kind} camera"))
        return []
    if named_images is not None:
        cams = _named_cameras(kind, named_images, named_infos, infos)
        reason = "named"
        skipped.extend(
            f"{kind}: {t} not used (topics.{kind} names the cameras to use)"
            for t in candidates
            if t not in named_images
        )
    elif named_infos is not None:  # an info named, the image chosen: one camera
        chosen, rest, reason = pick(role, candidates, kind)
        skipped.extend(f"{kind}: {t} not used (topics.{info_key} names one camera)" for t in rest)
        cams = [CameraTopics("", kind, chosen, named_infos[0])] if chosen else []
    else:
        cams, reason = _found_cameras(kind, role, candidates, pool, ambiguous or set())
    if not cams and not named_images:
        skipped.append(f"{kind}: no topic in the log")
    pool.taken.update(c.image for c in cams)
    first = cams[0] if cams else None
    choices.append((kind, first.image if first else None, reason))
    if first is None:
        info_reason = f"no {kind} camera"
    else:
        info_reason = "named" if named_infos else f"beside {first.image}"
    choices.append((info_key, first.info if first else None, info_reason))
    return cams


def _named_cameras(
    kind: str,
    images: tuple[str, ...],
    infos_named: tuple[str, ...] | None,
    infos: Sequence[str],
) -> list[CameraTopics]:
    """The cameras of named images, with the named CameraInfo topics (by position) or the
    one beside each."""
    info_key = CAMERAS[kind]
    if infos_named is not None and len(infos_named) != len(images):
        raise TopicSelectionError(
            f"topics.{info_key} names {len(infos_named)} topic(s) for {len(images)} "
            f"topics.{kind} camera(s); give one CameraInfo per camera, in the same order."
        )
    cams = []
    for i, image in enumerate(images):
        info = infos_named[i] if infos_named is not None else camera_info(image, infos)
        if info is None:
            raise TopicSelectionError(
                f"the {kind} topic {image} has no CameraInfo topic beside it "
                f"(found: {', '.join(infos) or 'none'}); name it with --topic "
                f"{info_key}=TOPIC, or run without that camera with {OFF_FLAGS[kind]}"
            )
        cams.append(CameraTopics("", kind, image, info))
    return cams


def _found_cameras(
    kind: str, role: Role, candidates: list[str], pool: Pool, ambiguous: set[str]
) -> tuple[list[CameraTopics], str]:
    """Every camera of the candidates: one per CameraInfo topic, the best-known first."""
    skipped = pool.skipped
    info_of = {t: camera_info(t, pool.infos) for t in candidates}
    lone = [t for t in candidates if info_of[t] is None]
    skipped.extend(
        f"{kind}: {t} not used: no CameraInfo topic beside it (name one with "
        f"--topic {CAMERAS[kind]}=TOPIC to use it)"
        for t in lone
    )
    usable = [t for t in candidates if info_of[t] is not None]
    bests = []
    for info, group in group_by_info(usable, {t: info_of[t] or "" for t in usable}).items():
        best, rest, _ = pick(role, group, kind)
        assert best is not None
        bests.append(CameraTopics("", kind, best, info))
        skipped.extend(f"{kind}: {t} not used ({best} is the same camera)" for t in rest)
    what = TYPE_NAMES[role]
    if not bests:
        return [], f"no {what} topic in the log"
    bests.sort(key=lambda c: (-rank(c.image, role), c.image))
    mono = [c for c in bests[1:] if c.image in ambiguous]
    skipped.extend(
        f"{kind}: {c.image} not used: a mono image beside a colour camera (name it with "
        f"--topic {kind}=TOPIC to use it)"
        for c in mono
    )
    cams = [c for c in bests if c not in mono]
    if len(usable) == 1:
        return cams, f"the only {what} topic"
    if len(cams) == 1:
        return cams, f"the best-known name of {len(usable)} {what} topics"
    return cams, f"the best-known name of {len(cams)} cameras, all used"


def with_depths(config: TopicConfig, cameras: list[CameraTopics], pool: Pool) -> list[CameraTopics]:
    """The RGB cameras with their aligned depth: named (one per camera, by position),
    else the best-known depth topic for one camera and the depth topic of each camera's
    namespace for several."""
    candidates = pool.free(Role.DEPTH)
    skipped, choices = pool.skipped, pool.choices
    named_depths = config.named("depth")
    if config.is_off("depth"):
        skipped.append("depth: turned off")
        choices.append(("depth", None, off_reason("depth")))
        return cameras
    if not cameras:
        if not candidates:
            skipped.append("depth: no topic in the log")
        choices.append(("depth", None, "no rgb camera"))
        return cameras
    if named_depths is not None:
        if len(named_depths) != len(cameras):
            raise TopicSelectionError(
                f"topics.depth names {len(named_depths)} topic(s) for {len(cameras)} RGB "
                "camera(s); give one per camera, in the order of topics.rgb ('none' for a "
                "camera without depth)."
            )
        out = [
            replace(c, depth=None if d == NONE else d)
            for c, d in zip(cameras, named_depths, strict=True)
        ]
        reason = "named"
    elif len(cameras) == 1:
        # The camera's own namespace first (a rig with one calibrated camera left).
        mine = [t for t in candidates if camera_root(t) == camera_root(cameras[0].info)]
        chosen, rest, reason = pick(Role.DEPTH, mine or candidates, "depth")
        rest += [t for t in candidates if mine and t not in mine]
        skipped.extend(f"depth: {t} not used (one depth stream per camera)" for t in rest)
        out = [replace(cameras[0], depth=chosen)]
    else:
        ranked = sorted(candidates, key=lambda t: (-rank(t, Role.DEPTH), t))
        out = pair_depths(cameras, ranked, skipped)
        reason = "the depth topic in each camera's namespace"
    if not candidates and named_depths is None:
        skipped.append("depth: no topic in the log")
        reason = "no depth image topic in the log"
    pool.taken.update(c.depth for c in out if c.depth)
    choices.append(("depth", out[0].depth, reason))
    return out
