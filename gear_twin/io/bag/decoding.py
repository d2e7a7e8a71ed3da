"""
Decoding recorded CDR without rclpy: mcap_ros2's decoder, driven by the recorded definitions.

A recording carries each type's full ``ros2msg`` definition (its schema), so a message decodes
with mcap_ros2 (``DecoderFactory``) even when the package that defined the type is not installed
(logs from other systems). Without a recorded definition the installed one is used
(``rostypes.message_definition``). Decoded messages are plain objects with the ROS field names
(arrays as lists). Anything that does not decode is a ``DecodeError`` naming the type.

The batch type (``streams.BATCH_TYPE``, most of every recording) decodes with rosbags' CDR
deserialiser instead when its recorded definition is the stock one field by field
(``_batch_store``): mcap_ros2 reads a float64[] element by element, rosbags with one numpy call
(the batches are most of a replay's decoding time). The rows are the same numbers. Any other
definition under the batch's name, and every other type, goes through mcap_ros2.
"""

import functools
import itertools
import struct
from typing import Any, List, NamedTuple, Optional, Tuple, TYPE_CHECKING, Union

from mcap.records import Schema
import numpy as np
from mcap_ros2.decoder import DecoderFactory

from ...core import streams
from ..batch import read_batch
from .rostypes import message_definition

if TYPE_CHECKING:
    from .reader import RawMessage

_FACTORY = DecoderFactory()
_IDS = itertools.count(1)


class DecodeError(ValueError):
    """A message that does not decode as its type (bad bytes, unknown or broken definition)."""


@functools.lru_cache(maxsize=256)
def _decoder(type_name, definition):
    if not definition:
        raise DecodeError(f'{type_name or "(no type)"}: no definition recorded or installed')
    schema = Schema(id=next(_IDS), name=type_name, encoding='ros2msg', data=definition)
    try:
        return _FACTORY.decoder_for('cdr', schema)
    except Exception as exc:   # noqa: B902 - a broken recorded definition, whatever it raises
        raise DecodeError(f'{type_name}: definition does not parse ({exc})') from None


def decode(type_name: str, data: bytes, definition: Optional[Union[bytes, str]] = None) -> Any:
    """
    Return the message of ``type_name`` in CDR ``data``.

    ``definition``: the ``ros2msg`` text (bytes or str) to decode with; default the installed
    type's. DecodeError (a ValueError) when it does not decode.
    """
    if definition is None:
        definition = message_definition(type_name).encode()
    elif isinstance(definition, str):
        definition = definition.encode()
    decoder = _decoder(type_name, bytes(definition))
    try:
        return decoder(bytes(data))
    except Exception as exc:   # noqa: B902 - malformed bytes raise anything in a CDR parser
        raise DecodeError(f'{type_name}: {len(data)} bytes do not decode '
                          f'({exc.__class__.__name__}: {exc})') from None


def _recorded_definition(raw: 'RawMessage') -> Optional[bytes]:
    """Return the ``ros2msg`` definition recorded for a CDR ``RawMessage`` (None: none)."""
    if raw.encoding != 'cdr':
        raise DecodeError(f'{raw.topic}: message encoding {raw.encoding!r}, not cdr')
    schema = raw.schema
    return bytes(schema.data) if schema is not None and schema.encoding == 'ros2msg' \
        and schema.data else None


def decode_message(raw: 'RawMessage') -> Any:
    """Decode a ``RawMessage`` with its recorded definition (installed one if none recorded)."""
    return decode(raw.type_name, raw.data, _recorded_definition(raw))


_BATCH_TYPES = (streams.BATCH_TYPE, 'std_msgs/msg/MultiArrayLayout',
                'std_msgs/msg/MultiArrayDimension')


@functools.lru_cache(maxsize=64)
def _batch_store(definition):
    """
    Return rosbags' jazzy typestore if ``definition`` is the stock batch type, else None.

    ``definition``: the recorded ``ros2msg`` text (bytes), None when none was recorded (the
    installed type is then meant, which is the stock one). It must parse to exactly the
    typestore's fields of the batch type and its two nested types.
    """
    from rosbags.typesys import get_types_from_msg, get_typestore, Stores
    store = get_typestore(Stores.ROS2_JAZZY)
    if definition is None:
        return store
    try:
        types = get_types_from_msg(definition.decode(), streams.BATCH_TYPE)
    except Exception:   # noqa: B902 - any definition rosbags cannot read: not the stock one
        return None
    stock = set(types) == set(_BATCH_TYPES) and all(
        types[name] == store.fielddefs.get(name) for name in _BATCH_TYPES)
    return store if stock else None


class _Dimension(NamedTuple):
    label: str
    size: int
    stride: int


class _Layout(NamedTuple):
    dim: list
    data_offset: int


class _Batch(NamedTuple):
    layout: _Layout
    data: np.ndarray


_U32 = struct.Struct('<I')


def _parse_stock_batch(data):
    """
    Return the stock batch in little-endian CDR ``data`` (fields as rosbags gives them), or None.

    Hand-written for speed (rosbags' generated reader costs several times more per batch). It
    returns a message only where every check of rosbags' reader passes (string lengths and
    terminators, UTF-8 labels, sequence lengths within the data, no more than 3 bytes after
    the message); anything else is None and left to rosbags, which decodes or raises as it
    does.
    """
    if len(data) < 8 or data[0] != 0 or data[1] != 1:
        return None
    raw = memoryview(data)[4:]
    end = len(raw)
    try:
        n_dims, = _U32.unpack_from(raw, 0)
        pos = 4
        dims = []
        for _ in range(n_dims):
            length, = _U32.unpack_from(raw, pos)
            stop = pos + 4 + length
            if length < 1 or stop > end or raw[stop - 1] != 0:
                return None
            label = bytes(raw[pos + 4:stop - 1]).decode()
            pos = (stop + 3) & -4
            size, stride = struct.unpack_from('<II', raw, pos)
            dims.append(_Dimension(label, size, stride))
            pos += 8
        offset, count = struct.unpack_from('<II', raw, pos)
        pos = (pos + 8 + 7) & -8
        if pos + 8 * count > end or pos + 8 * count + 4 + 3 < len(data):
            return None
        values = np.frombuffer(raw, dtype='<f8', count=count, offset=pos)
    except (struct.error, UnicodeDecodeError, ValueError):
        return None
    return _Batch(_Layout(dims, offset), values)


def _decode_stock_batch(store, data):
    msg = _parse_stock_batch(data)
    if msg is not None:
        channels, rows = read_batch(msg)
        return channels, rows.copy()
    try:
        msg = store.deserialize_cdr(bytes(data), streams.BATCH_TYPE)
    except Exception as exc:   # noqa: B902 - malformed bytes raise anything in a CDR parser
        raise DecodeError(f'{streams.BATCH_TYPE}: {len(data)} bytes do not decode '
                          f'({exc.__class__.__name__}: {exc})') from None
    channels, rows = read_batch(msg)
    return channels, rows.copy()                # rosbags' arrays view the read-only bytes


def decode_batch(raw: Union['RawMessage', bytes]) -> Tuple[List[str], np.ndarray]:
    """
    Return (channel names, rows) of a batch ``std_msgs/msg/Float64MultiArray``.

    ``raw``: a ``RawMessage`` (its recorded type must be the batch type) or CDR bytes.
    """
    if isinstance(raw, (bytes, bytearray, memoryview)):
        return _decode_stock_batch(_batch_store(None), raw)
    if raw.type_name != streams.BATCH_TYPE:
        raise DecodeError(f'{raw.topic} is {raw.type_name or "untyped"}, not '
                          f'{streams.BATCH_TYPE}')
    store = _batch_store(_recorded_definition(raw))
    if store is None:                           # another definition under the batch's name
        return read_batch(decode_message(raw))
    return _decode_stock_batch(store, raw.data)
