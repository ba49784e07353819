"""The error classes of the stack: one base class, raised with a message naming the input."""


class HddpgError(Exception):
    """Base class of every error the stack raises on purpose (bad input, bad config, ...)."""


class ConfigError(HddpgError):
    """A configuration file or value is invalid; the message names the key and what is allowed."""


class DecodeError(HddpgError):
    """A payload could not be decoded as the ROS 2 message type it was expected to carry."""
