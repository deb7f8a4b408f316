"""Typed errors for input the user can fix; the message names what is at fault."""


class FlapError(Exception):
    """A problem with the user's creature or settings, explained for the user."""


class RigError(FlapError):
    """The armature or one of its bones cannot make the creature."""


class MeshError(FlapError):
    """A skinned mesh cannot make the creature."""


class SettingError(FlapError):
    """A setting, or a file of settings or of a run, holds what Flap cannot use."""


class SpecError(FlapError):
    """A creature-spec file cannot be read."""
