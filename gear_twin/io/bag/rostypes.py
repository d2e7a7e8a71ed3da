"""
ROS type introspection for the writer and the decoders: definitions, type hashes, QoS, classes.

``message_definition`` builds the ``ros2msg`` full text rosbag2_storage_mcap stores as a schema
(the type's ``.msg``, then for every dependency a line of 80 ``=``, ``MSG: pkg/Type`` and its
``.msg``, depth first, each once: its ``message_definition_cache`` format) from the ``.msg`` files
under the install prefixes (``prefixes``). Kept here because rosidl has no Python function that
writes this text (the cache is C++ inside rosbag2). rclpy is imported lazily: only ``qos_dict``
on rclpy profiles and ``message_class`` need it.
"""

from __future__ import annotations

import functools
import importlib
import json
import os
import re
import site
import sys
import sysconfig
from typing import Any, Iterable, Optional

import yaml

SEPARATOR = '=' * 80
INFINITE_NS = 2 ** 63 - 1
_PRIMITIVES = frozenset(('bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16',
                         'uint16', 'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'))
_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_TYPE_NAME = re.compile(r'^([a-zA-Z][a-zA-Z0-9_]*)/(?:(msg|srv|action)/)?([a-zA-Z][a-zA-Z0-9_]*)$')


def split_type(type_name: str) -> tuple[str, str, str]:
    """Return (package, 'msg', Type) of ``pkg/msg/Type`` or ``pkg/Type``; ValueError otherwise."""
    m = _TYPE_NAME.match(type_name)
    if m is None:
        raise ValueError(f'not a ROS type name (pkg/msg/Type): {type_name!r}')
    return m.group(1), m.group(2) or 'msg', m.group(3)


def prefixes() -> list[str]:
    """
    Return the install prefixes searched for ``share/<package>``, in order.

    ``AMENT_PREFIX_PATH``'s entries (a sourced workspace), then the Python environment's data
    prefix (``sysconfig``'s ``data`` path, ``sys.prefix`` in a venv: where pip installs the ROS
    wheels' ``share/``), then the user base (``pip install --user``). Hand-written because
    ament_index_python knows only ``AMENT_PREFIX_PATH``.
    """
    out = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    for prefix in (sysconfig.get_path('data'), sys.prefix, site.getuserbase()):
        if prefix and prefix not in out:
            out.append(prefix)
    return out


def share_file(package: str, sub: str, name: str, ext: str) -> Optional[str]:
    """Return the path of ``share/<package>/<sub>/<name><ext>`` under ``prefixes()``, or None."""
    for prefix in prefixes():
        path = os.path.join(prefix, 'share', package, sub, name + ext)
        if os.path.isfile(path):
            return path
    return None


def missing_definitions(type_names: Iterable[str]) -> list[str]:
    """Return the names in ``type_names`` without an installed ``.msg`` definition or type hash."""
    return [t for t in type_names if not message_definition(t) or not type_hash(t)]


def require_definitions(type_names: Iterable[str]) -> None:
    """
    Raise ValueError (one line) naming every type of ``type_names`` whose definition is missing.

    A recording of such a type would store an empty schema and type hash, which readers that
    decode from the stored schema (rosbags, Foxglove) cannot decode.
    """
    missing = missing_definitions(type_names)
    if missing:
        raise ValueError(
            f'message definitions not found for {", ".join(missing)} (searched share/ of '
            f'{os.pathsep.join(prefixes())}): install the ROS message packages into this Python '
            f'environment or source a ROS 2 workspace')


@functools.lru_cache(maxsize=None)
def message_definition(type_name: str) -> str:
    """
    Return the ``ros2msg`` full text of a message type, as rosbag2_storage_mcap writes it.

    ``type_name`` is ``pkg/msg/Type`` (or ``pkg/Type``); the ``.msg`` files are found under
    ``prefixes()`` (``AMENT_PREFIX_PATH``, then this Python's prefix). Returns '' when a
    definition is missing.
    """
    seen = set()

    def text_of(name, depth):
        if depth > 50:
            raise RecursionError(f'definition of {type_name} nests too deeply')
        package, sub, short = split_type(name)
        path = share_file(package, sub, short, '.msg')
        if path is None:
            raise FileNotFoundError(name)
        with open(path, encoding='utf-8') as f:
            text = f.read()
        out = text
        deps = set()
        for dep in _FIELD_TYPE.findall(text):
            if dep in _PRIMITIVES:
                continue
            deps.add(dep if '/' in dep else f'{package}/{dep}')
        for dep in sorted(deps):
            if dep not in seen:
                seen.add(dep)
                out += f'\n{SEPARATOR}\nMSG: {dep}\n' + text_of(dep, depth + 1)
        return out

    try:
        return text_of(type_name, 0)
    except (FileNotFoundError, ValueError, RecursionError, OSError):
        return ''


@functools.lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """Return the RIHS01 type hash from the installed type description (.json), else ''."""
    try:
        package, sub, short = split_type(type_name)
    except ValueError:
        return ''
    path = share_file(package, sub, short, '.json')
    if path is None:
        return ''
    full = f'{package}/{sub}/{short}'
    try:
        with open(path, encoding='utf-8') as f:
            hashes = json.load(f).get('type_hashes', [])
    except (OSError, ValueError):
        return ''
    return next((h['hash_string'] for h in hashes if h.get('type_name') == full), '')


def _time_dict(value):
    ns = getattr(value, 'nanoseconds', value)
    ns = INFINITE_NS if ns is None or ns < 0 else int(ns)
    return {'sec': ns // 1_000_000_000, 'nsec': ns % 1_000_000_000}


def _policy(value, policy):
    """rosbag2's name of a QoS policy value: rclpy's ``short_key`` (rmw_qos_*_policy_to_str)."""
    if isinstance(value, str):
        return value
    if not hasattr(value, 'short_key'):
        from rclpy import qos
        try:
            value = getattr(qos, policy)(int(getattr(value, 'value', value)))
        except ValueError:
            return 'unknown'
    return value.short_key


def qos_dict(profile: Any) -> dict[str, Any]:
    """
    Return one QoS profile as rosbag2 (metadata version 9) writes it.

    ``profile``: an rclpy ``QoSProfile`` (e.g. ``TopicEndpointInfo.qos_profile``) or a dict
    already in that form. Durations become ``{sec, nsec}``; infinite is (9223372036, 854775807).
    """
    if isinstance(profile, dict):
        return dict(profile)
    return {
        'history': _policy(profile.history, 'HistoryPolicy'),
        'depth': int(profile.depth),
        'reliability': _policy(profile.reliability, 'ReliabilityPolicy'),
        'durability': _policy(profile.durability, 'DurabilityPolicy'),
        'deadline': _time_dict(profile.deadline),
        'lifespan': _time_dict(profile.lifespan),
        'liveliness': _policy(profile.liveliness, 'LivelinessPolicy'),
        'liveliness_lease_duration': _time_dict(profile.liveliness_lease_duration),
        'avoid_ros_namespace_conventions': bool(profile.avoid_ros_namespace_conventions),
    }


def qos_yaml(profiles: Iterable[Any]) -> str:
    """Return the ``offered_qos_profiles`` channel metadata string for a list of profiles."""
    dicts = [qos_dict(p) for p in profiles]
    return yaml.safe_dump(dicts, sort_keys=False, default_flow_style=False) if dicts else ''


@functools.lru_cache(maxsize=None)
def message_class(type_name: str) -> type:
    """
    Return the rclpy message class of ``pkg/msg/Type`` (imports ``pkg.msg``; needs ROS).

    ValueError, naming the type, when it is no type name or its package is not installed.
    """
    package, sub, short = split_type(type_name)
    try:
        module = importlib.import_module(f'{package}.{sub}')
    except ImportError:
        raise ValueError(f'{type_name}: package {package} is not installed') from None
    try:
        return getattr(module, short)
    except AttributeError:
        raise ValueError(f'{package}.{sub} has no type {short}') from None
