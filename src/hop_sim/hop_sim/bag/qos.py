"""QoS in MCAP channel metadata: rosbag2's `offered_qos_profiles` YAML, as plain dicts.

Each channel records the QoS its publishers offered: a YAML list, one mapping per publisher,
with lower-case policy names (`reliable`, `transient_local`) and durations as `{sec, nsec}`.
rosbag2 before Jazzy wrote the rmw enums' integer values instead of the names; `policy_name`
reads both spellings.
"""

from collections.abc import Iterable, Mapping
from enum import Enum

import yaml

from hop_sim.bag.errors import ReplayError


def offered_qos(profile) -> dict:
    """One rclpy QoSProfile as a rosbag2 `offered_qos_profiles` entry (lower-case policy names).

    Reads the profile's attributes only (policy enums with `.name`, durations with
    `.nanoseconds`), so this module needs no rclpy.
    """
    def duration(value) -> dict:
        return {"sec": value.nanoseconds // 10**9, "nsec": value.nanoseconds % 10**9}

    return {
        "history": profile.history.name.lower(),
        "depth": profile.depth,
        "reliability": profile.reliability.name.lower(),
        "durability": profile.durability.name.lower(),
        "deadline": duration(profile.deadline),
        "lifespan": duration(profile.lifespan),
        "liveliness": profile.liveliness.name.lower(),
        "liveliness_lease_duration": duration(profile.liveliness_lease_duration),
        "avoid_ros_namespace_conventions": bool(profile.avoid_ros_namespace_conventions),
    }


def qos_profiles_yaml(offers: Iterable[Mapping]) -> str:
    """The `offered_qos_profiles` channel metadata: a YAML list, one entry per publisher."""
    return yaml.safe_dump([dict(o) for o in offers], sort_keys=False, default_flow_style=False)


class _NoAliasLoader(yaml.SafeLoader):
    """PyYAML's safe loader without aliases, as for the configuration files: rosbag2 writes
    none, and a few nested aliases in a crafted file expand to gigabytes."""

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            raise yaml.composer.ComposerError(None, None, "aliases (*name) are not allowed",
                                              self.peek_event().start_mark)
        return super().compose_node(parent, index)


def parse_offers(offered_qos_profiles: str, topic: str = "a channel") -> list[dict]:
    """The publisher entries of an `offered_qos_profiles` YAML text ([] for an empty one);
    ReplayError naming `topic` when it is not a YAML list of mappings."""
    try:
        offers = yaml.load(offered_qos_profiles, Loader=_NoAliasLoader)
    except yaml.YAMLError as exc:
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ReplayError(f"{topic}: offered_qos_profiles is not valid YAML ({problem})") from None
    except RecursionError:
        raise ReplayError(f"{topic}: offered_qos_profiles is nested too deeply") from None
    if offers is None:
        return []
    if not isinstance(offers, list) or not all(isinstance(o, dict) for o in offers):
        raise ReplayError(f"{topic}: offered_qos_profiles is not a list of QoS mappings "
                          f"(got {str(offered_qos_profiles)[:60]!r})")
    return offers


def policy_name(enum_type: type[Enum], value) -> str:
    """A QoS policy from offered_qos_profiles as its lower-case name; an integer (rosbag2
    before Jazzy) is looked up in ``enum_type``, the rmw policy enum it was written from."""
    if isinstance(value, int):
        try:
            return enum_type(value).name.lower()
        except ValueError:
            return "unknown"
    return str(value).lower()
