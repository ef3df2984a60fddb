from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from typing import ClassVar as _ClassVar, Iterable as _Iterable, Mapping as _Mapping, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class Component(_message.Message):
    __slots__ = ("weight", "mean", "cov")
    WEIGHT_FIELD_NUMBER: _ClassVar[int]
    MEAN_FIELD_NUMBER: _ClassVar[int]
    COV_FIELD_NUMBER: _ClassVar[int]
    weight: float
    mean: _containers.RepeatedScalarFieldContainer[float]
    cov: _containers.RepeatedScalarFieldContainer[float]
    def __init__(self, weight: _Optional[float] = ..., mean: _Optional[_Iterable[float]] = ..., cov: _Optional[_Iterable[float]] = ...) -> None: ...

class Bin(_message.Message):
    __slots__ = ("index", "n", "components")
    INDEX_FIELD_NUMBER: _ClassVar[int]
    N_FIELD_NUMBER: _ClassVar[int]
    COMPONENTS_FIELD_NUMBER: _ClassVar[int]
    index: int
    n: float
    components: _containers.RepeatedCompositeFieldContainer[Component]
    def __init__(self, index: _Optional[int] = ..., n: _Optional[float] = ..., components: _Optional[_Iterable[_Union[Component, _Mapping]]] = ...) -> None: ...

class Channel(_message.Message):
    __slots__ = ("name", "bins")
    NAME_FIELD_NUMBER: _ClassVar[int]
    BINS_FIELD_NUMBER: _ClassVar[int]
    name: str
    bins: _containers.RepeatedCompositeFieldContainer[Bin]
    def __init__(self, name: _Optional[str] = ..., bins: _Optional[_Iterable[_Union[Bin, _Mapping]]] = ...) -> None: ...

class Spatiogram(_message.Message):
    __slots__ = ("scheme", "points", "channels")
    SCHEME_FIELD_NUMBER: _ClassVar[int]
    POINTS_FIELD_NUMBER: _ClassVar[int]
    CHANNELS_FIELD_NUMBER: _ClassVar[int]
    scheme: str
    points: int
    channels: _containers.RepeatedCompositeFieldContainer[Channel]
    def __init__(self, scheme: _Optional[str] = ..., points: _Optional[int] = ..., channels: _Optional[_Iterable[_Union[Channel, _Mapping]]] = ...) -> None: ...
