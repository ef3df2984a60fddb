"""Plain results of the helper's calls (the raw messages stay reachable as ``.raw``)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Optional, Tuple


def _opt(msg: Any, name: str) -> Optional[float]:
    """An ``optional`` proto field as None when absent."""
    return getattr(msg, name) if msg.HasField(name) else None


@dataclass(frozen=True)
class FieldWarning:
    """Something the server noticed that did not stop the request, e.g. a landmark
    nearer than the stereo range searched (``field`` "stereo.disparity_range")."""

    field: str
    message: str

    @classmethod
    def all_of(cls, r: Any) -> Tuple["FieldWarning", ...]:
        """The ``warnings`` of a response message."""
        return tuple(cls(w.field, w.message) for w in r.warnings)


@dataclass(frozen=True)
class Match:
    landmark_id: str
    label: str
    similarity: float
    # The estimated yaw of the query's view about the landmark's vertical axis, and
    # how sure (peak separation); the runner-up peak's yaw, e.g. 180° off for
    # near-symmetric landmarks. None when the query asked estimate_yaw=False.
    yaw_deg: Optional[float]
    yaw_confidence: Optional[float]
    runner_up_yaw_deg: Optional[float]
    raw: Any = field(default=None, repr=False, compare=False)

    @classmethod
    def from_proto(cls, m: Any) -> "Match":
        return cls(m.landmark_id, m.label, m.similarity, _opt(m, "yaw_deg"),
                   _opt(m, "yaw_confidence"), _opt(m, "runner_up_yaw_deg"), m)


@dataclass(frozen=True)
class IngestResult:
    landmark_id: str
    aspect_id: str
    created: bool
    view_yaw_deg: float
    # "given" | "pose" | "estimated"
    yaw_source: str
    # similarity to the landmark it was fused into (fuse / auto), else None
    similarity: Optional[float]
    points: int
    warnings: Tuple[FieldWarning, ...] = ()
    # an estimated yaw's confidence, else None
    yaw_confidence: Optional[float] = None
    # the estimated yaw was ambiguous: stored, held out of the fused entry
    held_out: bool = False
    # mode "auto": why it joined or created (AutoDecision), else None
    decision: Optional["AutoDecision"] = None
    # an earlier request with this observation_id did it: its answer again
    replayed: bool = False
    raw: Any = field(default=None, repr=False, compare=False)

    @classmethod
    def from_proto(cls, r: Any) -> "IngestResult":
        decision = AutoDecision.from_proto(r.decision) if r.HasField("decision") else None
        return cls(r.landmark_id, r.aspect_id, r.created, r.view_yaw_deg, r.yaw_source,
                   _opt(r, "similarity"), r.points, FieldWarning.all_of(r),
                   _opt(r, "yaw_confidence"), r.held_out, decision, r.replayed, r)


@dataclass(frozen=True)
class AutoCandidate:
    landmark_id: str
    label: str
    similarity: float
    # metres from the frame's map position, when both have one
    distance_m: Optional[float]

    @classmethod
    def from_proto(cls, c: Any) -> "AutoCandidate":
        return cls(c.landmark_id, c.label, c.similarity, _opt(c, "distance_m"))


@dataclass(frozen=True)
class AutoDecision:
    """Why mode "auto" joined a view to a landmark or started a new one."""

    best: Optional[AutoCandidate]
    runner_up: Optional[AutoCandidate]
    threshold: float
    margin: float
    max_distance_m: Optional[float]
    joined: bool
    reason: str

    @classmethod
    def from_proto(cls, d: Any) -> "AutoDecision":
        def candidate(name: str) -> Optional[AutoCandidate]:
            return AutoCandidate.from_proto(getattr(d, name)) if d.HasField(name) else None

        return cls(candidate("best"), candidate("runner_up"), d.threshold, d.margin,
                   _opt(d, "max_distance_m"), d.joined, d.reason)


@dataclass(frozen=True)
class BuildResult:
    """A frame's spatiogram as the server built it (nothing stored)."""

    # a landmark.v1.Spatiogram (pass it, or this result, to query / compare)
    spatiogram: Any = field(repr=False)
    warnings: Tuple[FieldWarning, ...] = ()
    raw: Any = field(default=None, repr=False, compare=False)


class Matches(list):
    """A query's matches, best first (a list of Match), with what the answer says
    about them: ``measure``, ``exact`` (proven equal to exhaustive search) and the
    probe frame's ``warnings``."""

    def __init__(self, r: Any):
        super().__init__(Match.from_proto(m) for m in r.matches)
        self.measure: str = r.measure
        self.exact: bool = r.exact
        self.warnings: Tuple[FieldWarning, ...] = FieldWarning.all_of(r)
        self.raw = r


@dataclass(frozen=True)
class CreateResult:
    landmark_id: str
    aspect_id: str
    raw: Any = field(default=None, repr=False, compare=False)


@dataclass(frozen=True)
class AspectResult:
    landmark_id: str
    aspect_id: str
    view_yaw_deg: float
    yaw_source: str
    raw: Any = field(default=None, repr=False, compare=False)


@dataclass(frozen=True)
class Comparison:
    similarity: float
    normalized_similarity: float
    yaw_deg: float
    # (yaw_deg, similarity) over the yaw search, in `measure`
    curve: list[tuple[float, float]]
    colour_weighted_similarity: float
    # the server's measure: colour_weighted | normalized | raw
    measure: str
    raw: Any = field(default=None, repr=False, compare=False)


@dataclass(frozen=True)
class LandmarkSummary:
    landmark_id: str
    label: str
    aspects: int
    updated_at: str
    raw: Any = field(default=None, repr=False, compare=False)


@dataclass(frozen=True)
class Landmark:
    landmark_id: str
    label: str
    aspects: int
    updated_at: str
    # the fused landmark.v1.Spatiogram (pass it to query / compare / add_aspect)
    spatiogram: Any = field(repr=False)
    # 1 when created, +1 on every fusion or rebuild
    version: int = 0
    created_at: str = ""
    # (x, y, z) metres in the map frame; None when unknown
    position: Optional[Tuple[float, float, float]] = None
    raw: Any = field(default=None, repr=False, compare=False)


@dataclass(frozen=True)
class Aspect:
    aspect_id: str
    robot_id: str
    sensor_id: str
    view_yaw_deg: float
    yaw_source: str
    captured_at: str
    points: int
    observation_id: str
    pose: Any = field(default=None, repr=False)
    raw: Any = field(default=None, repr=False, compare=False)


@dataclass(frozen=True)
class Event:
    """One change-feed event."""

    sequence: int
    # "created" | "fused" | "deleted"
    kind: str
    landmark_id: str
    aspect_id: str
    version: int
    at: str
    raw: Any = field(default=None, repr=False, compare=False)

    @classmethod
    def from_proto(cls, e: Any) -> "Event":
        return cls(e.sequence, e.kind, e.landmark_id, e.aspect_id, e.version, e.at, e)
