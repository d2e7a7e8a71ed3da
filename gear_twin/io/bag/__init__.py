"""
Recordings as rosbag2 writes them (MCAP), without a ROS graph: write, read, recover, decode.

- ``rostypes``: ROS type introspection (definitions, type hashes, QoS names, message classes).
- ``writer``: ``McapLogWriter``, the recorder's policy (split, flush, metadata.yaml).
- ``reader``: ``LogReader`` / ``read_log``, indexed reading with a recovery scan; ``ReadReport``.
- ``decoding``: ``decode``, ``decode_message``, ``decode_batch`` (mcap_ros2; rosbags for the
  stock batch type; no rclpy).
- ``reindex``: ``reindex``, the repair behind ``gear-twin reindex`` (``ros2 bag reindex``).
"""

from .decoding import decode, decode_batch, decode_message, DecodeError
from .reader import LogReader, LogReadError, RawMessage, read_log, ReadReport
from .rostypes import message_class, message_definition, qos_dict, type_hash
from .writer import DEFAULT_CHUNK_SIZE, DEFAULT_FLUSH_INTERVAL_S, McapLogWriter

__all__ = ['DEFAULT_CHUNK_SIZE', 'DEFAULT_FLUSH_INTERVAL_S', 'DecodeError', 'LogReadError',
           'LogReader', 'McapLogWriter', 'RawMessage', 'ReadReport', 'decode', 'decode_batch',
           'decode_message', 'message_class', 'message_definition', 'qos_dict', 'read_log',
           'type_hash']
