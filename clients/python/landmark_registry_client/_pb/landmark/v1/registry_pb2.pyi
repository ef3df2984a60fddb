from landmark_registry_client._pb.landmark.v1 import spatiogram_pb2 as _spatiogram_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from typing import ClassVar as _ClassVar, Iterable as _Iterable, Mapping as _Mapping, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class Camera(_message.Message):
    __slots__ = ("fx", "fy", "cx", "cy", "baseline_m", "doffs", "width", "height")
    FX_FIELD_NUMBER: _ClassVar[int]
    FY_FIELD_NUMBER: _ClassVar[int]
    CX_FIELD_NUMBER: _ClassVar[int]
    CY_FIELD_NUMBER: _ClassVar[int]
    BASELINE_M_FIELD_NUMBER: _ClassVar[int]
    DOFFS_FIELD_NUMBER: _ClassVar[int]
    WIDTH_FIELD_NUMBER: _ClassVar[int]
    HEIGHT_FIELD_NUMBER: _ClassVar[int]
    fx: float
    fy: float
    cx: float
    cy: float
    baseline_m: float
    doffs: float
    width: int
    height: int
    def __init__(self, fx: _Optional[float] = ..., fy: _Optional[float] = ..., cx: _Optional[float] = ..., cy: _Optional[float] = ..., baseline_m: _Optional[float] = ..., doffs: _Optional[float] = ..., width: _Optional[int] = ..., height: _Optional[int] = ...) -> None: ...

class Window(_message.Message):
    __slots__ = ("x", "y", "w", "h")
    X_FIELD_NUMBER: _ClassVar[int]
    Y_FIELD_NUMBER: _ClassVar[int]
    W_FIELD_NUMBER: _ClassVar[int]
    H_FIELD_NUMBER: _ClassVar[int]
    x: int
    y: int
    w: int
    h: int
    def __init__(self, x: _Optional[int] = ..., y: _Optional[int] = ..., w: _Optional[int] = ..., h: _Optional[int] = ...) -> None: ...

class Quaternion(_message.Message):
    __slots__ = ("w", "x", "y", "z")
    W_FIELD_NUMBER: _ClassVar[int]
    X_FIELD_NUMBER: _ClassVar[int]
    Y_FIELD_NUMBER: _ClassVar[int]
    Z_FIELD_NUMBER: _ClassVar[int]
    w: float
    x: float
    y: float
    z: float
    def __init__(self, w: _Optional[float] = ..., x: _Optional[float] = ..., y: _Optional[float] = ..., z: _Optional[float] = ...) -> None: ...

class Pose(_message.Message):
    __slots__ = ("x", "y", "z", "yaw_deg", "orientation")
    X_FIELD_NUMBER: _ClassVar[int]
    Y_FIELD_NUMBER: _ClassVar[int]
    Z_FIELD_NUMBER: _ClassVar[int]
    YAW_DEG_FIELD_NUMBER: _ClassVar[int]
    ORIENTATION_FIELD_NUMBER: _ClassVar[int]
    x: float
    y: float
    z: float
    yaw_deg: float
    orientation: Quaternion
    def __init__(self, x: _Optional[float] = ..., y: _Optional[float] = ..., z: _Optional[float] = ..., yaw_deg: _Optional[float] = ..., orientation: _Optional[_Union[Quaternion, _Mapping]] = ...) -> None: ...

class PipelineParams(_message.Message):
    __slots__ = ("bins", "m", "z_th", "patch", "statistic", "axis_camera", "recipe", "depth_range_m", "camera_height_m")
    BINS_FIELD_NUMBER: _ClassVar[int]
    M_FIELD_NUMBER: _ClassVar[int]
    Z_TH_FIELD_NUMBER: _ClassVar[int]
    PATCH_FIELD_NUMBER: _ClassVar[int]
    STATISTIC_FIELD_NUMBER: _ClassVar[int]
    AXIS_CAMERA_FIELD_NUMBER: _ClassVar[int]
    RECIPE_FIELD_NUMBER: _ClassVar[int]
    DEPTH_RANGE_M_FIELD_NUMBER: _ClassVar[int]
    CAMERA_HEIGHT_M_FIELD_NUMBER: _ClassVar[int]
    bins: int
    m: int
    z_th: float
    patch: int
    statistic: str
    axis_camera: _containers.RepeatedScalarFieldContainer[float]
    recipe: str
    depth_range_m: _containers.RepeatedScalarFieldContainer[float]
    camera_height_m: float
    def __init__(self, bins: _Optional[int] = ..., m: _Optional[int] = ..., z_th: _Optional[float] = ..., patch: _Optional[int] = ..., statistic: _Optional[str] = ..., axis_camera: _Optional[_Iterable[float]] = ..., recipe: _Optional[str] = ..., depth_range_m: _Optional[_Iterable[float]] = ..., camera_height_m: _Optional[float] = ...) -> None: ...

class Frame(_message.Message):
    __slots__ = ("left", "right", "disparity", "depth", "camera", "window", "pitch_deg", "roll_deg", "params", "sensor_id")
    LEFT_FIELD_NUMBER: _ClassVar[int]
    RIGHT_FIELD_NUMBER: _ClassVar[int]
    DISPARITY_FIELD_NUMBER: _ClassVar[int]
    DEPTH_FIELD_NUMBER: _ClassVar[int]
    CAMERA_FIELD_NUMBER: _ClassVar[int]
    WINDOW_FIELD_NUMBER: _ClassVar[int]
    PITCH_DEG_FIELD_NUMBER: _ClassVar[int]
    ROLL_DEG_FIELD_NUMBER: _ClassVar[int]
    PARAMS_FIELD_NUMBER: _ClassVar[int]
    SENSOR_ID_FIELD_NUMBER: _ClassVar[int]
    left: bytes
    right: bytes
    disparity: bytes
    depth: bytes
    camera: Camera
    window: Window
    pitch_deg: float
    roll_deg: float
    params: PipelineParams
    sensor_id: str
    def __init__(self, left: _Optional[bytes] = ..., right: _Optional[bytes] = ..., disparity: _Optional[bytes] = ..., depth: _Optional[bytes] = ..., camera: _Optional[_Union[Camera, _Mapping]] = ..., window: _Optional[_Union[Window, _Mapping]] = ..., pitch_deg: _Optional[float] = ..., roll_deg: _Optional[float] = ..., params: _Optional[_Union[PipelineParams, _Mapping]] = ..., sensor_id: _Optional[str] = ...) -> None: ...

class Warning(_message.Message):
    __slots__ = ("field", "message")
    FIELD_FIELD_NUMBER: _ClassVar[int]
    MESSAGE_FIELD_NUMBER: _ClassVar[int]
    field: str
    message: str
    def __init__(self, field: _Optional[str] = ..., message: _Optional[str] = ...) -> None: ...

class Provenance(_message.Message):
    __slots__ = ("robot_id", "sensor_id", "pose", "captured_at")
    ROBOT_ID_FIELD_NUMBER: _ClassVar[int]
    SENSOR_ID_FIELD_NUMBER: _ClassVar[int]
    POSE_FIELD_NUMBER: _ClassVar[int]
    CAPTURED_AT_FIELD_NUMBER: _ClassVar[int]
    robot_id: str
    sensor_id: str
    pose: Pose
    captured_at: str
    def __init__(self, robot_id: _Optional[str] = ..., sensor_id: _Optional[str] = ..., pose: _Optional[_Union[Pose, _Mapping]] = ..., captured_at: _Optional[str] = ...) -> None: ...

class Sensor(_message.Message):
    __slots__ = ("sensor_id", "robot_id", "camera", "mount_height_m", "depth_range_m", "registered_at", "updated_at")
    SENSOR_ID_FIELD_NUMBER: _ClassVar[int]
    ROBOT_ID_FIELD_NUMBER: _ClassVar[int]
    CAMERA_FIELD_NUMBER: _ClassVar[int]
    MOUNT_HEIGHT_M_FIELD_NUMBER: _ClassVar[int]
    DEPTH_RANGE_M_FIELD_NUMBER: _ClassVar[int]
    REGISTERED_AT_FIELD_NUMBER: _ClassVar[int]
    UPDATED_AT_FIELD_NUMBER: _ClassVar[int]
    sensor_id: str
    robot_id: str
    camera: Camera
    mount_height_m: float
    depth_range_m: _containers.RepeatedScalarFieldContainer[float]
    registered_at: str
    updated_at: str
    def __init__(self, sensor_id: _Optional[str] = ..., robot_id: _Optional[str] = ..., camera: _Optional[_Union[Camera, _Mapping]] = ..., mount_height_m: _Optional[float] = ..., depth_range_m: _Optional[_Iterable[float]] = ..., registered_at: _Optional[str] = ..., updated_at: _Optional[str] = ...) -> None: ...

class RegisterSensorRequest(_message.Message):
    __slots__ = ("sensor_id", "robot_id", "camera", "mount_height_m", "depth_range_m")
    SENSOR_ID_FIELD_NUMBER: _ClassVar[int]
    ROBOT_ID_FIELD_NUMBER: _ClassVar[int]
    CAMERA_FIELD_NUMBER: _ClassVar[int]
    MOUNT_HEIGHT_M_FIELD_NUMBER: _ClassVar[int]
    DEPTH_RANGE_M_FIELD_NUMBER: _ClassVar[int]
    sensor_id: str
    robot_id: str
    camera: Camera
    mount_height_m: float
    depth_range_m: _containers.RepeatedScalarFieldContainer[float]
    def __init__(self, sensor_id: _Optional[str] = ..., robot_id: _Optional[str] = ..., camera: _Optional[_Union[Camera, _Mapping]] = ..., mount_height_m: _Optional[float] = ..., depth_range_m: _Optional[_Iterable[float]] = ...) -> None: ...

class GetSensorRequest(_message.Message):
    __slots__ = ("sensor_id",)
    SENSOR_ID_FIELD_NUMBER: _ClassVar[int]
    sensor_id: str
    def __init__(self, sensor_id: _Optional[str] = ...) -> None: ...

class ListSensorsRequest(_message.Message):
    __slots__ = ("limit", "cursor")
    LIMIT_FIELD_NUMBER: _ClassVar[int]
    CURSOR_FIELD_NUMBER: _ClassVar[int]
    limit: int
    cursor: str
    def __init__(self, limit: _Optional[int] = ..., cursor: _Optional[str] = ...) -> None: ...

class ListSensorsResponse(_message.Message):
    __slots__ = ("sensors", "next_cursor")
    SENSORS_FIELD_NUMBER: _ClassVar[int]
    NEXT_CURSOR_FIELD_NUMBER: _ClassVar[int]
    sensors: _containers.RepeatedCompositeFieldContainer[Sensor]
    next_cursor: str
    def __init__(self, sensors: _Optional[_Iterable[_Union[Sensor, _Mapping]]] = ..., next_cursor: _Optional[str] = ...) -> None: ...

class BuildSpatiogramRequest(_message.Message):
    __slots__ = ("frame",)
    FRAME_FIELD_NUMBER: _ClassVar[int]
    frame: Frame
    def __init__(self, frame: _Optional[_Union[Frame, _Mapping]] = ...) -> None: ...

class BuildSpatiogramResponse(_message.Message):
    __slots__ = ("spatiogram", "warnings")
    SPATIOGRAM_FIELD_NUMBER: _ClassVar[int]
    WARNINGS_FIELD_NUMBER: _ClassVar[int]
    spatiogram: _spatiogram_pb2.Spatiogram
    warnings: _containers.RepeatedCompositeFieldContainer[Warning]
    def __init__(self, spatiogram: _Optional[_Union[_spatiogram_pb2.Spatiogram, _Mapping]] = ..., warnings: _Optional[_Iterable[_Union[Warning, _Mapping]]] = ...) -> None: ...

class IngestFrameRequest(_message.Message):
    __slots__ = ("frame", "provenance", "mode", "landmark_id", "label", "view_yaw_deg", "observation_id")
    FRAME_FIELD_NUMBER: _ClassVar[int]
    PROVENANCE_FIELD_NUMBER: _ClassVar[int]
    MODE_FIELD_NUMBER: _ClassVar[int]
    LANDMARK_ID_FIELD_NUMBER: _ClassVar[int]
    LABEL_FIELD_NUMBER: _ClassVar[int]
    VIEW_YAW_DEG_FIELD_NUMBER: _ClassVar[int]
    OBSERVATION_ID_FIELD_NUMBER: _ClassVar[int]
    frame: Frame
    provenance: Provenance
    mode: str
    landmark_id: str
    label: str
    view_yaw_deg: float
    observation_id: str
    def __init__(self, frame: _Optional[_Union[Frame, _Mapping]] = ..., provenance: _Optional[_Union[Provenance, _Mapping]] = ..., mode: _Optional[str] = ..., landmark_id: _Optional[str] = ..., label: _Optional[str] = ..., view_yaw_deg: _Optional[float] = ..., observation_id: _Optional[str] = ...) -> None: ...

class IngestFrameResponse(_message.Message):
    __slots__ = ("landmark_id", "aspect_id", "created", "view_yaw_deg", "yaw_source", "similarity", "points", "warnings", "yaw_confidence", "held_out", "decision", "replayed")
    LANDMARK_ID_FIELD_NUMBER: _ClassVar[int]
    ASPECT_ID_FIELD_NUMBER: _ClassVar[int]
    CREATED_FIELD_NUMBER: _ClassVar[int]
    VIEW_YAW_DEG_FIELD_NUMBER: _ClassVar[int]
    YAW_SOURCE_FIELD_NUMBER: _ClassVar[int]
    SIMILARITY_FIELD_NUMBER: _ClassVar[int]
    POINTS_FIELD_NUMBER: _ClassVar[int]
    WARNINGS_FIELD_NUMBER: _ClassVar[int]
    YAW_CONFIDENCE_FIELD_NUMBER: _ClassVar[int]
    HELD_OUT_FIELD_NUMBER: _ClassVar[int]
    DECISION_FIELD_NUMBER: _ClassVar[int]
    REPLAYED_FIELD_NUMBER: _ClassVar[int]
    landmark_id: str
    aspect_id: str
    created: bool
    view_yaw_deg: float
    yaw_source: str
    similarity: float
    points: int
    warnings: _containers.RepeatedCompositeFieldContainer[Warning]
    yaw_confidence: float
    held_out: bool
    decision: AutoDecision
    replayed: bool
    def __init__(self, landmark_id: _Optional[str] = ..., aspect_id: _Optional[str] = ..., created: bool = ..., view_yaw_deg: _Optional[float] = ..., yaw_source: _Optional[str] = ..., similarity: _Optional[float] = ..., points: _Optional[int] = ..., warnings: _Optional[_Iterable[_Union[Warning, _Mapping]]] = ..., yaw_confidence: _Optional[float] = ..., held_out: bool = ..., decision: _Optional[_Union[AutoDecision, _Mapping]] = ..., replayed: bool = ...) -> None: ...

class AutoDecision(_message.Message):
    __slots__ = ("best", "runner_up", "threshold", "margin", "max_distance_m", "joined", "reason")
    BEST_FIELD_NUMBER: _ClassVar[int]
    RUNNER_UP_FIELD_NUMBER: _ClassVar[int]
    THRESHOLD_FIELD_NUMBER: _ClassVar[int]
    MARGIN_FIELD_NUMBER: _ClassVar[int]
    MAX_DISTANCE_M_FIELD_NUMBER: _ClassVar[int]
    JOINED_FIELD_NUMBER: _ClassVar[int]
    REASON_FIELD_NUMBER: _ClassVar[int]
    best: AutoCandidate
    runner_up: AutoCandidate
    threshold: float
    margin: float
    max_distance_m: float
    joined: bool
    reason: str
    def __init__(self, best: _Optional[_Union[AutoCandidate, _Mapping]] = ..., runner_up: _Optional[_Union[AutoCandidate, _Mapping]] = ..., threshold: _Optional[float] = ..., margin: _Optional[float] = ..., max_distance_m: _Optional[float] = ..., joined: bool = ..., reason: _Optional[str] = ...) -> None: ...

class AutoCandidate(_message.Message):
    __slots__ = ("landmark_id", "label", "similarity", "distance_m")
    LANDMARK_ID_FIELD_NUMBER: _ClassVar[int]
    LABEL_FIELD_NUMBER: _ClassVar[int]
    SIMILARITY_FIELD_NUMBER: _ClassVar[int]
    DISTANCE_M_FIELD_NUMBER: _ClassVar[int]
    landmark_id: str
    label: str
    similarity: float
    distance_m: float
    def __init__(self, landmark_id: _Optional[str] = ..., label: _Optional[str] = ..., similarity: _Optional[float] = ..., distance_m: _Optional[float] = ...) -> None: ...

class IngestFramesResponse(_message.Message):
    __slots__ = ("results",)
    RESULTS_FIELD_NUMBER: _ClassVar[int]
    results: _containers.RepeatedCompositeFieldContainer[IngestFrameResult]
    def __init__(self, results: _Optional[_Iterable[_Union[IngestFrameResult, _Mapping]]] = ...) -> None: ...

class IngestFrameResult(_message.Message):
    __slots__ = ("ok", "error")
    OK_FIELD_NUMBER: _ClassVar[int]
    ERROR_FIELD_NUMBER: _ClassVar[int]
    ok: IngestFrameResponse
    error: Error
    def __init__(self, ok: _Optional[_Union[IngestFrameResponse, _Mapping]] = ..., error: _Optional[_Union[Error, _Mapping]] = ...) -> None: ...

class Error(_message.Message):
    __slots__ = ("code", "message", "details")
    class DetailsEntry(_message.Message):
        __slots__ = ("key", "value")
        KEY_FIELD_NUMBER: _ClassVar[int]
        VALUE_FIELD_NUMBER: _ClassVar[int]
        key: str
        value: str
        def __init__(self, key: _Optional[str] = ..., value: _Optional[str] = ...) -> None: ...
    CODE_FIELD_NUMBER: _ClassVar[int]
    MESSAGE_FIELD_NUMBER: _ClassVar[int]
    DETAILS_FIELD_NUMBER: _ClassVar[int]
    code: str
    message: str
    details: _containers.ScalarMap[str, str]
    def __init__(self, code: _Optional[str] = ..., message: _Optional[str] = ..., details: _Optional[_Mapping[str, str]] = ...) -> None: ...

class CreateLandmarkRequest(_message.Message):
    __slots__ = ("label", "spatiogram", "provenance", "view_yaw_deg", "observation_id")
    LABEL_FIELD_NUMBER: _ClassVar[int]
    SPATIOGRAM_FIELD_NUMBER: _ClassVar[int]
    PROVENANCE_FIELD_NUMBER: _ClassVar[int]
    VIEW_YAW_DEG_FIELD_NUMBER: _ClassVar[int]
    OBSERVATION_ID_FIELD_NUMBER: _ClassVar[int]
    label: str
    spatiogram: _spatiogram_pb2.Spatiogram
    provenance: Provenance
    view_yaw_deg: float
    observation_id: str
    def __init__(self, label: _Optional[str] = ..., spatiogram: _Optional[_Union[_spatiogram_pb2.Spatiogram, _Mapping]] = ..., provenance: _Optional[_Union[Provenance, _Mapping]] = ..., view_yaw_deg: _Optional[float] = ..., observation_id: _Optional[str] = ...) -> None: ...

class CreateLandmarkResponse(_message.Message):
    __slots__ = ("landmark_id", "aspect_id", "replayed")
    LANDMARK_ID_FIELD_NUMBER: _ClassVar[int]
    ASPECT_ID_FIELD_NUMBER: _ClassVar[int]
    REPLAYED_FIELD_NUMBER: _ClassVar[int]
    landmark_id: str
    aspect_id: str
    replayed: bool
    def __init__(self, landmark_id: _Optional[str] = ..., aspect_id: _Optional[str] = ..., replayed: bool = ...) -> None: ...

class AddAspectRequest(_message.Message):
    __slots__ = ("landmark_id", "spatiogram", "provenance", "view_yaw_deg", "observation_id")
    LANDMARK_ID_FIELD_NUMBER: _ClassVar[int]
    SPATIOGRAM_FIELD_NUMBER: _ClassVar[int]
    PROVENANCE_FIELD_NUMBER: _ClassVar[int]
    VIEW_YAW_DEG_FIELD_NUMBER: _ClassVar[int]
    OBSERVATION_ID_FIELD_NUMBER: _ClassVar[int]
    landmark_id: str
    spatiogram: _spatiogram_pb2.Spatiogram
    provenance: Provenance
    view_yaw_deg: float
    observation_id: str
    def __init__(self, landmark_id: _Optional[str] = ..., spatiogram: _Optional[_Union[_spatiogram_pb2.Spatiogram, _Mapping]] = ..., provenance: _Optional[_Union[Provenance, _Mapping]] = ..., view_yaw_deg: _Optional[float] = ..., observation_id: _Optional[str] = ...) -> None: ...

class AddAspectResponse(_message.Message):
    __slots__ = ("landmark_id", "aspect_id", "view_yaw_deg", "yaw_source", "similarity", "yaw_confidence", "held_out", "replayed")
    LANDMARK_ID_FIELD_NUMBER: _ClassVar[int]
    ASPECT_ID_FIELD_NUMBER: _ClassVar[int]
    VIEW_YAW_DEG_FIELD_NUMBER: _ClassVar[int]
    YAW_SOURCE_FIELD_NUMBER: _ClassVar[int]
    SIMILARITY_FIELD_NUMBER: _ClassVar[int]
    YAW_CONFIDENCE_FIELD_NUMBER: _ClassVar[int]
    HELD_OUT_FIELD_NUMBER: _ClassVar[int]
    REPLAYED_FIELD_NUMBER: _ClassVar[int]
    landmark_id: str
    aspect_id: str
    view_yaw_deg: float
    yaw_source: str
    similarity: float
    yaw_confidence: float
    held_out: bool
    replayed: bool
    def __init__(self, landmark_id: _Optional[str] = ..., aspect_id: _Optional[str] = ..., view_yaw_deg: _Optional[float] = ..., yaw_source: _Optional[str] = ..., similarity: _Optional[float] = ..., yaw_confidence: _Optional[float] = ..., held_out: bool = ..., replayed: bool = ...) -> None: ...

class QueryFilter(_message.Message):
    __slots__ = ("robot_id", "sensor_id", "label", "since", "until", "region")
    ROBOT_ID_FIELD_NUMBER: _ClassVar[int]
    SENSOR_ID_FIELD_NUMBER: _ClassVar[int]
    LABEL_FIELD_NUMBER: _ClassVar[int]
    SINCE_FIELD_NUMBER: _ClassVar[int]
    UNTIL_FIELD_NUMBER: _ClassVar[int]
    REGION_FIELD_NUMBER: _ClassVar[int]
    robot_id: str
    sensor_id: str
    label: str
    since: str
    until: str
    region: MapRegion
    def __init__(self, robot_id: _Optional[str] = ..., sensor_id: _Optional[str] = ..., label: _Optional[str] = ..., since: _Optional[str] = ..., until: _Optional[str] = ..., region: _Optional[_Union[MapRegion, _Mapping]] = ...) -> None: ...

class MapRegion(_message.Message):
    __slots__ = ("min_x", "min_y", "max_x", "max_y")
    MIN_X_FIELD_NUMBER: _ClassVar[int]
    MIN_Y_FIELD_NUMBER: _ClassVar[int]
    MAX_X_FIELD_NUMBER: _ClassVar[int]
    MAX_Y_FIELD_NUMBER: _ClassVar[int]
    min_x: float
    min_y: float
    max_x: float
    max_y: float
    def __init__(self, min_x: _Optional[float] = ..., min_y: _Optional[float] = ..., max_x: _Optional[float] = ..., max_y: _Optional[float] = ...) -> None: ...

class QueryRequest(_message.Message):
    __slots__ = ("spatiogram", "frame", "k", "estimate_yaw", "measure", "filter", "origin_search", "min_similarity", "exact")
    SPATIOGRAM_FIELD_NUMBER: _ClassVar[int]
    FRAME_FIELD_NUMBER: _ClassVar[int]
    K_FIELD_NUMBER: _ClassVar[int]
    ESTIMATE_YAW_FIELD_NUMBER: _ClassVar[int]
    MEASURE_FIELD_NUMBER: _ClassVar[int]
    FILTER_FIELD_NUMBER: _ClassVar[int]
    ORIGIN_SEARCH_FIELD_NUMBER: _ClassVar[int]
    MIN_SIMILARITY_FIELD_NUMBER: _ClassVar[int]
    EXACT_FIELD_NUMBER: _ClassVar[int]
    spatiogram: _spatiogram_pb2.Spatiogram
    frame: Frame
    k: int
    estimate_yaw: bool
    measure: str
    filter: QueryFilter
    origin_search: bool
    min_similarity: float
    exact: bool
    def __init__(self, spatiogram: _Optional[_Union[_spatiogram_pb2.Spatiogram, _Mapping]] = ..., frame: _Optional[_Union[Frame, _Mapping]] = ..., k: _Optional[int] = ..., estimate_yaw: bool = ..., measure: _Optional[str] = ..., filter: _Optional[_Union[QueryFilter, _Mapping]] = ..., origin_search: bool = ..., min_similarity: _Optional[float] = ..., exact: bool = ...) -> None: ...

class Match(_message.Message):
    __slots__ = ("landmark_id", "label", "similarity", "yaw_deg", "yaw_confidence", "runner_up_yaw_deg", "yaw_ambiguous")
    LANDMARK_ID_FIELD_NUMBER: _ClassVar[int]
    LABEL_FIELD_NUMBER: _ClassVar[int]
    SIMILARITY_FIELD_NUMBER: _ClassVar[int]
    YAW_DEG_FIELD_NUMBER: _ClassVar[int]
    YAW_CONFIDENCE_FIELD_NUMBER: _ClassVar[int]
    RUNNER_UP_YAW_DEG_FIELD_NUMBER: _ClassVar[int]
    YAW_AMBIGUOUS_FIELD_NUMBER: _ClassVar[int]
    landmark_id: str
    label: str
    similarity: float
    yaw_deg: float
    yaw_confidence: float
    runner_up_yaw_deg: float
    yaw_ambiguous: bool
    def __init__(self, landmark_id: _Optional[str] = ..., label: _Optional[str] = ..., similarity: _Optional[float] = ..., yaw_deg: _Optional[float] = ..., yaw_confidence: _Optional[float] = ..., runner_up_yaw_deg: _Optional[float] = ..., yaw_ambiguous: bool = ...) -> None: ...

class QueryResponse(_message.Message):
    __slots__ = ("matches", "measure", "warnings", "exact")
    MATCHES_FIELD_NUMBER: _ClassVar[int]
    MEASURE_FIELD_NUMBER: _ClassVar[int]
    WARNINGS_FIELD_NUMBER: _ClassVar[int]
    EXACT_FIELD_NUMBER: _ClassVar[int]
    matches: _containers.RepeatedCompositeFieldContainer[Match]
    measure: str
    warnings: _containers.RepeatedCompositeFieldContainer[Warning]
    exact: bool
    def __init__(self, matches: _Optional[_Iterable[_Union[Match, _Mapping]]] = ..., measure: _Optional[str] = ..., warnings: _Optional[_Iterable[_Union[Warning, _Mapping]]] = ..., exact: bool = ...) -> None: ...

class SpatiogramRef(_message.Message):
    __slots__ = ("spatiogram", "landmark_id")
    SPATIOGRAM_FIELD_NUMBER: _ClassVar[int]
    LANDMARK_ID_FIELD_NUMBER: _ClassVar[int]
    spatiogram: _spatiogram_pb2.Spatiogram
    landmark_id: str
    def __init__(self, spatiogram: _Optional[_Union[_spatiogram_pb2.Spatiogram, _Mapping]] = ..., landmark_id: _Optional[str] = ...) -> None: ...

class CompareRequest(_message.Message):
    __slots__ = ("a", "b", "estimate_yaw")
    A_FIELD_NUMBER: _ClassVar[int]
    B_FIELD_NUMBER: _ClassVar[int]
    ESTIMATE_YAW_FIELD_NUMBER: _ClassVar[int]
    a: SpatiogramRef
    b: SpatiogramRef
    estimate_yaw: bool
    def __init__(self, a: _Optional[_Union[SpatiogramRef, _Mapping]] = ..., b: _Optional[_Union[SpatiogramRef, _Mapping]] = ..., estimate_yaw: bool = ...) -> None: ...

class CurvePoint(_message.Message):
    __slots__ = ("yaw_deg", "similarity")
    YAW_DEG_FIELD_NUMBER: _ClassVar[int]
    SIMILARITY_FIELD_NUMBER: _ClassVar[int]
    yaw_deg: float
    similarity: float
    def __init__(self, yaw_deg: _Optional[float] = ..., similarity: _Optional[float] = ...) -> None: ...

class CompareResponse(_message.Message):
    __slots__ = ("similarity", "normalized_similarity", "yaw_deg", "curve", "colour_weighted_similarity", "measure")
    SIMILARITY_FIELD_NUMBER: _ClassVar[int]
    NORMALIZED_SIMILARITY_FIELD_NUMBER: _ClassVar[int]
    YAW_DEG_FIELD_NUMBER: _ClassVar[int]
    CURVE_FIELD_NUMBER: _ClassVar[int]
    COLOUR_WEIGHTED_SIMILARITY_FIELD_NUMBER: _ClassVar[int]
    MEASURE_FIELD_NUMBER: _ClassVar[int]
    similarity: float
    normalized_similarity: float
    yaw_deg: float
    curve: _containers.RepeatedCompositeFieldContainer[CurvePoint]
    colour_weighted_similarity: float
    measure: str
    def __init__(self, similarity: _Optional[float] = ..., normalized_similarity: _Optional[float] = ..., yaw_deg: _Optional[float] = ..., curve: _Optional[_Iterable[_Union[CurvePoint, _Mapping]]] = ..., colour_weighted_similarity: _Optional[float] = ..., measure: _Optional[str] = ...) -> None: ...

class GetLandmarkRequest(_message.Message):
    __slots__ = ("landmark_id",)
    LANDMARK_ID_FIELD_NUMBER: _ClassVar[int]
    landmark_id: str
    def __init__(self, landmark_id: _Optional[str] = ...) -> None: ...

class Landmark(_message.Message):
    __slots__ = ("landmark_id", "label", "aspects", "updated_at", "spatiogram", "version", "created_at", "position", "robots", "sensors", "entry_aspects")
    LANDMARK_ID_FIELD_NUMBER: _ClassVar[int]
    LABEL_FIELD_NUMBER: _ClassVar[int]
    ASPECTS_FIELD_NUMBER: _ClassVar[int]
    UPDATED_AT_FIELD_NUMBER: _ClassVar[int]
    SPATIOGRAM_FIELD_NUMBER: _ClassVar[int]
    VERSION_FIELD_NUMBER: _ClassVar[int]
    CREATED_AT_FIELD_NUMBER: _ClassVar[int]
    POSITION_FIELD_NUMBER: _ClassVar[int]
    ROBOTS_FIELD_NUMBER: _ClassVar[int]
    SENSORS_FIELD_NUMBER: _ClassVar[int]
    ENTRY_ASPECTS_FIELD_NUMBER: _ClassVar[int]
    landmark_id: str
    label: str
    aspects: int
    updated_at: str
    spatiogram: _spatiogram_pb2.Spatiogram
    version: int
    created_at: str
    position: _containers.RepeatedScalarFieldContainer[float]
    robots: _containers.RepeatedScalarFieldContainer[str]
    sensors: _containers.RepeatedScalarFieldContainer[str]
    entry_aspects: int
    def __init__(self, landmark_id: _Optional[str] = ..., label: _Optional[str] = ..., aspects: _Optional[int] = ..., updated_at: _Optional[str] = ..., spatiogram: _Optional[_Union[_spatiogram_pb2.Spatiogram, _Mapping]] = ..., version: _Optional[int] = ..., created_at: _Optional[str] = ..., position: _Optional[_Iterable[float]] = ..., robots: _Optional[_Iterable[str]] = ..., sensors: _Optional[_Iterable[str]] = ..., entry_aspects: _Optional[int] = ...) -> None: ...

class LandmarkSummary(_message.Message):
    __slots__ = ("landmark_id", "label", "aspects", "updated_at", "robots", "sensors", "created_at")
    LANDMARK_ID_FIELD_NUMBER: _ClassVar[int]
    LABEL_FIELD_NUMBER: _ClassVar[int]
    ASPECTS_FIELD_NUMBER: _ClassVar[int]
    UPDATED_AT_FIELD_NUMBER: _ClassVar[int]
    ROBOTS_FIELD_NUMBER: _ClassVar[int]
    SENSORS_FIELD_NUMBER: _ClassVar[int]
    CREATED_AT_FIELD_NUMBER: _ClassVar[int]
    landmark_id: str
    label: str
    aspects: int
    updated_at: str
    robots: _containers.RepeatedScalarFieldContainer[str]
    sensors: _containers.RepeatedScalarFieldContainer[str]
    created_at: str
    def __init__(self, landmark_id: _Optional[str] = ..., label: _Optional[str] = ..., aspects: _Optional[int] = ..., updated_at: _Optional[str] = ..., robots: _Optional[_Iterable[str]] = ..., sensors: _Optional[_Iterable[str]] = ..., created_at: _Optional[str] = ...) -> None: ...

class ListLandmarksRequest(_message.Message):
    __slots__ = ("limit", "cursor", "robot_id", "sensor_id", "label", "since", "until", "sort", "order")
    LIMIT_FIELD_NUMBER: _ClassVar[int]
    CURSOR_FIELD_NUMBER: _ClassVar[int]
    ROBOT_ID_FIELD_NUMBER: _ClassVar[int]
    SENSOR_ID_FIELD_NUMBER: _ClassVar[int]
    LABEL_FIELD_NUMBER: _ClassVar[int]
    SINCE_FIELD_NUMBER: _ClassVar[int]
    UNTIL_FIELD_NUMBER: _ClassVar[int]
    SORT_FIELD_NUMBER: _ClassVar[int]
    ORDER_FIELD_NUMBER: _ClassVar[int]
    limit: int
    cursor: str
    robot_id: str
    sensor_id: str
    label: str
    since: str
    until: str
    sort: str
    order: str
    def __init__(self, limit: _Optional[int] = ..., cursor: _Optional[str] = ..., robot_id: _Optional[str] = ..., sensor_id: _Optional[str] = ..., label: _Optional[str] = ..., since: _Optional[str] = ..., until: _Optional[str] = ..., sort: _Optional[str] = ..., order: _Optional[str] = ...) -> None: ...

class ListLandmarksResponse(_message.Message):
    __slots__ = ("landmarks", "next_cursor")
    LANDMARKS_FIELD_NUMBER: _ClassVar[int]
    NEXT_CURSOR_FIELD_NUMBER: _ClassVar[int]
    landmarks: _containers.RepeatedCompositeFieldContainer[LandmarkSummary]
    next_cursor: str
    def __init__(self, landmarks: _Optional[_Iterable[_Union[LandmarkSummary, _Mapping]]] = ..., next_cursor: _Optional[str] = ...) -> None: ...

class Aspect(_message.Message):
    __slots__ = ("aspect_id", "robot_id", "sensor_id", "pose", "view_yaw_deg", "yaw_source", "captured_at", "points", "observation_id", "spatiogram", "held_out", "yaw_confidence", "join_reason")
    ASPECT_ID_FIELD_NUMBER: _ClassVar[int]
    ROBOT_ID_FIELD_NUMBER: _ClassVar[int]
    SENSOR_ID_FIELD_NUMBER: _ClassVar[int]
    POSE_FIELD_NUMBER: _ClassVar[int]
    VIEW_YAW_DEG_FIELD_NUMBER: _ClassVar[int]
    YAW_SOURCE_FIELD_NUMBER: _ClassVar[int]
    CAPTURED_AT_FIELD_NUMBER: _ClassVar[int]
    POINTS_FIELD_NUMBER: _ClassVar[int]
    OBSERVATION_ID_FIELD_NUMBER: _ClassVar[int]
    SPATIOGRAM_FIELD_NUMBER: _ClassVar[int]
    HELD_OUT_FIELD_NUMBER: _ClassVar[int]
    YAW_CONFIDENCE_FIELD_NUMBER: _ClassVar[int]
    JOIN_REASON_FIELD_NUMBER: _ClassVar[int]
    aspect_id: str
    robot_id: str
    sensor_id: str
    pose: Pose
    view_yaw_deg: float
    yaw_source: str
    captured_at: str
    points: int
    observation_id: str
    spatiogram: _spatiogram_pb2.Spatiogram
    held_out: bool
    yaw_confidence: float
    join_reason: str
    def __init__(self, aspect_id: _Optional[str] = ..., robot_id: _Optional[str] = ..., sensor_id: _Optional[str] = ..., pose: _Optional[_Union[Pose, _Mapping]] = ..., view_yaw_deg: _Optional[float] = ..., yaw_source: _Optional[str] = ..., captured_at: _Optional[str] = ..., points: _Optional[int] = ..., observation_id: _Optional[str] = ..., spatiogram: _Optional[_Union[_spatiogram_pb2.Spatiogram, _Mapping]] = ..., held_out: bool = ..., yaw_confidence: _Optional[float] = ..., join_reason: _Optional[str] = ...) -> None: ...

class GetAspectRequest(_message.Message):
    __slots__ = ("landmark_id", "aspect_id")
    LANDMARK_ID_FIELD_NUMBER: _ClassVar[int]
    ASPECT_ID_FIELD_NUMBER: _ClassVar[int]
    landmark_id: str
    aspect_id: str
    def __init__(self, landmark_id: _Optional[str] = ..., aspect_id: _Optional[str] = ...) -> None: ...

class ListAspectsRequest(_message.Message):
    __slots__ = ("landmark_id", "limit", "cursor")
    LANDMARK_ID_FIELD_NUMBER: _ClassVar[int]
    LIMIT_FIELD_NUMBER: _ClassVar[int]
    CURSOR_FIELD_NUMBER: _ClassVar[int]
    landmark_id: str
    limit: int
    cursor: str
    def __init__(self, landmark_id: _Optional[str] = ..., limit: _Optional[int] = ..., cursor: _Optional[str] = ...) -> None: ...

class ListAspectsResponse(_message.Message):
    __slots__ = ("aspects", "next_cursor")
    ASPECTS_FIELD_NUMBER: _ClassVar[int]
    NEXT_CURSOR_FIELD_NUMBER: _ClassVar[int]
    aspects: _containers.RepeatedCompositeFieldContainer[Aspect]
    next_cursor: str
    def __init__(self, aspects: _Optional[_Iterable[_Union[Aspect, _Mapping]]] = ..., next_cursor: _Optional[str] = ...) -> None: ...

class DeleteLandmarkRequest(_message.Message):
    __slots__ = ("landmark_id",)
    LANDMARK_ID_FIELD_NUMBER: _ClassVar[int]
    landmark_id: str
    def __init__(self, landmark_id: _Optional[str] = ...) -> None: ...

class DeleteLandmarkResponse(_message.Message):
    __slots__ = ("landmark_id",)
    LANDMARK_ID_FIELD_NUMBER: _ClassVar[int]
    landmark_id: str
    def __init__(self, landmark_id: _Optional[str] = ...) -> None: ...

class WatchLandmarksRequest(_message.Message):
    __slots__ = ("after",)
    AFTER_FIELD_NUMBER: _ClassVar[int]
    after: int
    def __init__(self, after: _Optional[int] = ...) -> None: ...

class LandmarkEvent(_message.Message):
    __slots__ = ("sequence", "kind", "landmark_id", "aspect_id", "version", "at")
    SEQUENCE_FIELD_NUMBER: _ClassVar[int]
    KIND_FIELD_NUMBER: _ClassVar[int]
    LANDMARK_ID_FIELD_NUMBER: _ClassVar[int]
    ASPECT_ID_FIELD_NUMBER: _ClassVar[int]
    VERSION_FIELD_NUMBER: _ClassVar[int]
    AT_FIELD_NUMBER: _ClassVar[int]
    sequence: int
    kind: str
    landmark_id: str
    aspect_id: str
    version: int
    at: str
    def __init__(self, sequence: _Optional[int] = ..., kind: _Optional[str] = ..., landmark_id: _Optional[str] = ..., aspect_id: _Optional[str] = ..., version: _Optional[int] = ..., at: _Optional[str] = ...) -> None: ...

class DeleteAspectRequest(_message.Message):
    __slots__ = ("landmark_id", "aspect_id")
    LANDMARK_ID_FIELD_NUMBER: _ClassVar[int]
    ASPECT_ID_FIELD_NUMBER: _ClassVar[int]
    landmark_id: str
    aspect_id: str
    def __init__(self, landmark_id: _Optional[str] = ..., aspect_id: _Optional[str] = ...) -> None: ...

class MoveAspectRequest(_message.Message):
    __slots__ = ("landmark_id", "aspect_id", "to_landmark_id", "label")
    LANDMARK_ID_FIELD_NUMBER: _ClassVar[int]
    ASPECT_ID_FIELD_NUMBER: _ClassVar[int]
    TO_LANDMARK_ID_FIELD_NUMBER: _ClassVar[int]
    LABEL_FIELD_NUMBER: _ClassVar[int]
    landmark_id: str
    aspect_id: str
    to_landmark_id: str
    label: str
    def __init__(self, landmark_id: _Optional[str] = ..., aspect_id: _Optional[str] = ..., to_landmark_id: _Optional[str] = ..., label: _Optional[str] = ...) -> None: ...

class MergeLandmarksRequest(_message.Message):
    __slots__ = ("landmark_id", "from_landmark_id")
    LANDMARK_ID_FIELD_NUMBER: _ClassVar[int]
    FROM_LANDMARK_ID_FIELD_NUMBER: _ClassVar[int]
    landmark_id: str
    from_landmark_id: str
    def __init__(self, landmark_id: _Optional[str] = ..., from_landmark_id: _Optional[str] = ...) -> None: ...

class CurationResponse(_message.Message):
    __slots__ = ("landmarks", "deleted_landmark_ids", "yaw_deg", "yaw_confidence")
    LANDMARKS_FIELD_NUMBER: _ClassVar[int]
    DELETED_LANDMARK_IDS_FIELD_NUMBER: _ClassVar[int]
    YAW_DEG_FIELD_NUMBER: _ClassVar[int]
    YAW_CONFIDENCE_FIELD_NUMBER: _ClassVar[int]
    landmarks: _containers.RepeatedCompositeFieldContainer[Landmark]
    deleted_landmark_ids: _containers.RepeatedScalarFieldContainer[str]
    yaw_deg: float
    yaw_confidence: float
    def __init__(self, landmarks: _Optional[_Iterable[_Union[Landmark, _Mapping]]] = ..., deleted_landmark_ids: _Optional[_Iterable[str]] = ..., yaw_deg: _Optional[float] = ..., yaw_confidence: _Optional[float] = ...) -> None: ...

class WhoAmIRequest(_message.Message):
    __slots__ = ()
    def __init__(self) -> None: ...

class WhoAmIResponse(_message.Message):
    __slots__ = ("role", "key_id", "robot_id", "auth_required")
    ROLE_FIELD_NUMBER: _ClassVar[int]
    KEY_ID_FIELD_NUMBER: _ClassVar[int]
    ROBOT_ID_FIELD_NUMBER: _ClassVar[int]
    AUTH_REQUIRED_FIELD_NUMBER: _ClassVar[int]
    role: str
    key_id: str
    robot_id: str
    auth_required: bool
    def __init__(self, role: _Optional[str] = ..., key_id: _Optional[str] = ..., robot_id: _Optional[str] = ..., auth_required: bool = ...) -> None: ...

class ApiKey(_message.Message):
    __slots__ = ("key_id", "name", "role", "robot_id", "created_at", "expires_at", "revoked_at")
    KEY_ID_FIELD_NUMBER: _ClassVar[int]
    NAME_FIELD_NUMBER: _ClassVar[int]
    ROLE_FIELD_NUMBER: _ClassVar[int]
    ROBOT_ID_FIELD_NUMBER: _ClassVar[int]
    CREATED_AT_FIELD_NUMBER: _ClassVar[int]
    EXPIRES_AT_FIELD_NUMBER: _ClassVar[int]
    REVOKED_AT_FIELD_NUMBER: _ClassVar[int]
    key_id: str
    name: str
    role: str
    robot_id: str
    created_at: str
    expires_at: str
    revoked_at: str
    def __init__(self, key_id: _Optional[str] = ..., name: _Optional[str] = ..., role: _Optional[str] = ..., robot_id: _Optional[str] = ..., created_at: _Optional[str] = ..., expires_at: _Optional[str] = ..., revoked_at: _Optional[str] = ...) -> None: ...

class CreateApiKeyRequest(_message.Message):
    __slots__ = ("name", "role", "robot_id", "expires_at")
    NAME_FIELD_NUMBER: _ClassVar[int]
    ROLE_FIELD_NUMBER: _ClassVar[int]
    ROBOT_ID_FIELD_NUMBER: _ClassVar[int]
    EXPIRES_AT_FIELD_NUMBER: _ClassVar[int]
    name: str
    role: str
    robot_id: str
    expires_at: str
    def __init__(self, name: _Optional[str] = ..., role: _Optional[str] = ..., robot_id: _Optional[str] = ..., expires_at: _Optional[str] = ...) -> None: ...

class CreateApiKeyResponse(_message.Message):
    __slots__ = ("key", "secret")
    KEY_FIELD_NUMBER: _ClassVar[int]
    SECRET_FIELD_NUMBER: _ClassVar[int]
    key: ApiKey
    secret: str
    def __init__(self, key: _Optional[_Union[ApiKey, _Mapping]] = ..., secret: _Optional[str] = ...) -> None: ...

class ListApiKeysRequest(_message.Message):
    __slots__ = ()
    def __init__(self) -> None: ...

class ListApiKeysResponse(_message.Message):
    __slots__ = ("keys",)
    KEYS_FIELD_NUMBER: _ClassVar[int]
    keys: _containers.RepeatedCompositeFieldContainer[ApiKey]
    def __init__(self, keys: _Optional[_Iterable[_Union[ApiKey, _Mapping]]] = ...) -> None: ...

class RevokeApiKeyRequest(_message.Message):
    __slots__ = ("key_id",)
    KEY_ID_FIELD_NUMBER: _ClassVar[int]
    key_id: str
    def __init__(self, key_id: _Optional[str] = ...) -> None: ...

class RebuildLandmarkRequest(_message.Message):
    __slots__ = ("landmark_id",)
    LANDMARK_ID_FIELD_NUMBER: _ClassVar[int]
    landmark_id: str
    def __init__(self, landmark_id: _Optional[str] = ...) -> None: ...

class BackupRequest(_message.Message):
    __slots__ = ("name",)
    NAME_FIELD_NUMBER: _ClassVar[int]
    name: str
    def __init__(self, name: _Optional[str] = ...) -> None: ...

class BackupResponse(_message.Message):
    __slots__ = ("path",)
    PATH_FIELD_NUMBER: _ClassVar[int]
    path: str
    def __init__(self, path: _Optional[str] = ...) -> None: ...

class ExportRequest(_message.Message):
    __slots__ = ()
    def __init__(self) -> None: ...

class ExportResponse(_message.Message):
    __slots__ = ("document_json",)
    DOCUMENT_JSON_FIELD_NUMBER: _ClassVar[int]
    document_json: str
    def __init__(self, document_json: _Optional[str] = ...) -> None: ...

class ImportRequest(_message.Message):
    __slots__ = ("document_json",)
    DOCUMENT_JSON_FIELD_NUMBER: _ClassVar[int]
    document_json: str
    def __init__(self, document_json: _Optional[str] = ...) -> None: ...

class ImportResponse(_message.Message):
    __slots__ = ("imported", "skipped_existing")
    IMPORTED_FIELD_NUMBER: _ClassVar[int]
    SKIPPED_EXISTING_FIELD_NUMBER: _ClassVar[int]
    imported: _containers.RepeatedScalarFieldContainer[str]
    skipped_existing: _containers.RepeatedScalarFieldContainer[str]
    def __init__(self, imported: _Optional[_Iterable[str]] = ..., skipped_existing: _Optional[_Iterable[str]] = ...) -> None: ...
