"""
The batch layout of gear_twin's sample streams: ``std_msgs/Float64MultiArray``, sample x channel.

Batches are ``std_msgs/Float64MultiArray`` with a two-dimensional row-major layout:
``dim[0]`` = ('sample', n, n * c), ``dim[1]`` = (channel names joined by ',', c, c). The first
channel is always the simulation time. No standard message carries a multi-channel time series
with a time per sample (``sensor_msgs`` has none; ``diagnostic_msgs`` is text), and one message
per sample would cost a DDS sample per RK4 record, so the array with a named layout is used.
"""

from __future__ import annotations

import array
from typing import Any, Sequence, TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:
    from std_msgs.msg import Float64MultiArray


def batch_message(channels: Sequence[str], rows: ArrayLike) -> Float64MultiArray:
    """
    Build the Float64MultiArray of ``rows`` with the 2-D layout of ``channels``.

    Parameters
    ----------
    channels : sequence of str, length c
        The channel names (the first the simulation time); none may contain ','.
    rows : array_like, shape (n, c)
        The samples, in the channels' units (``core.streams`` layouts).

    Returns
    -------
    std_msgs.msg.Float64MultiArray
        ``dim[0]`` = ('sample', n, n * c), ``dim[1]`` = (names joined by ',', c, c).

    Raises
    ------
    ValueError
        When the number of columns is not that of the names.

    """
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension  # ROS only when building
    rows = np.ascontiguousarray(rows, dtype=np.float64)
    n, c = rows.shape
    if c != len(channels):
        raise ValueError(f'{c} columns for {len(channels)} channel names')
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label='sample', size=n, stride=n * c),
                      MultiArrayDimension(label=','.join(channels), size=c, stride=c)]
    msg.layout.data_offset = 0
    msg.data = array.array('d', rows.tobytes())
    return msg


def read_batch(msg: Any) -> tuple[list[str], NDArray[np.float64]]:
    """
    Return the channel names and rows of a batch.

    Parameters
    ----------
    msg : std_msgs.msg.Float64MultiArray or alike
        A batch, or any object with its ``layout`` and ``data`` (e.g. a decoded bag message).

    Returns
    -------
    channels : list of str, length c
        The channel names.
    rows : ndarray of float64, shape (n, c)
        The samples (a view of the message's data where it has a buffer).

    Raises
    ------
    ValueError
        When the layout is not the 2-D sample x channel layout or does not fit the data.

    """
    dims = msg.layout.dim
    if len(dims) != 2 or dims[0].label != 'sample':
        raise ValueError('expected a 2-D (sample x channel) layout')
    n, c = dims[0].size, dims[1].size
    data = np.frombuffer(msg.data, dtype=np.float64) if hasattr(msg.data, 'tobytes') \
        else np.asarray(msg.data, dtype=np.float64)
    off = msg.layout.data_offset
    if data.size < off + n * c:
        raise ValueError(f'layout says {n} x {c} values, message holds {data.size - off}')
    channels = dims[1].label.split(',')
    if len(channels) != c:
        raise ValueError('channel label does not name every channel')
    return channels, data[off:off + n * c].reshape(n, c)
