"""ROS 2's rules for the names of nodes, namespaces and topics, and a topic's full name.

The lowest layer: the configuration checks the names it is given here, and the live ROS 2 topics
(vfc_hil.telemetry.ros2) resolve them here, so the rules are written once. They are rcl's
(rmw_validate_node_name, rmw_validate_namespace, rcl_validate_topic_name), less what this
service does not resolve: private names (`~`) and substitutions (`{node}`).
"""

from __future__ import annotations

import re

_TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")  # a name's part between slashes
MAX_NAME_CHARS = 255  # rmw's limit on a node name and on a namespace


def _token_problem(what: str, name: str, token: str) -> str | None:
    if not token:
        return f"{what} {name!r} has an empty part (a leading, trailing or doubled /)"
    if _TOKEN.fullmatch(token) is None:
        return (
            f"{what} {name!r}: each part is letters, digits and _, not starting with a digit "
            f"(got {token!r})"
        )
    return None


def node_name_problem(name: str) -> str | None:
    """None for a valid ROS 2 node name (one part, no slash); else why not, in one line."""
    if not name:
        return "a ROS 2 node name must not be empty"
    if len(name) > MAX_NAME_CHARS:
        return f"a ROS 2 node name has at most {MAX_NAME_CHARS} characters"
    if "/" in name:
        return f"node name {name!r} is one part, without / (the namespace is apart)"
    return _token_problem("node name", name, name)


def namespace_problem(namespace: str) -> str | None:
    """None for a valid absolute namespace (`/` or `/a/b`); else why not, in one line."""
    if not namespace.startswith("/"):
        return f"namespace {namespace!r} must be absolute (start with /)"
    if len(namespace) > MAX_NAME_CHARS:
        return f"a ROS 2 namespace has at most {MAX_NAME_CHARS} characters"
    if namespace == "/":
        return None
    for token in namespace[1:].split("/"):
        problem = _token_problem("namespace", namespace, token)
        if problem:
            return problem
    return None


def topic_problem(topic: str) -> str | None:
    """None for a topic name this service resolves: absolute (`/diagnostics`) or relative to
    the node's namespace (`joint_states`); else why not, in one line."""
    if not topic:
        return "a ROS 2 topic name must not be empty"
    if topic.startswith("~") or "{" in topic:
        return (
            f"topic {topic!r}: private names (~) and substitutions ({{}}) are not resolved "
            "here; give the name relative to the namespace, or absolute"
        )
    body = topic[1:] if topic.startswith("/") else topic
    for token in body.split("/"):
        problem = _token_problem("topic", topic, token)
        if problem:
            return problem
    return None


def fully_qualified(namespace: str, topic: str) -> str:
    """A valid topic's full name: itself when absolute, else under the namespace."""
    if topic.startswith("/"):
        return topic
    return f"/{topic}" if namespace == "/" else f"{namespace}/{topic}"
